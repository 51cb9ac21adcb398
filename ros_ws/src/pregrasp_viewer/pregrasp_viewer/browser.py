"""Headless Chromium (Debian's /usr/bin/chromium, driven by playwright) looking at a view.

WebGL in headless Chromium has no GPU here; SwiftShader (a software Vulkan) renders through
ANGLE. The flags that work on this machine (Chromium 156, Debian 12):
  --headless=new --no-sandbox (root in a container) --use-gl=angle --use-angle=swiftshader
  --enable-unsafe-swiftshader (WebGL on SwiftShader is refused without it since Chromium 137)
  --disable-quic --no-first-run --disable-background-networking --disable-component-update
  --disable-sync (nothing leaves the machine)
playwright gets a fresh user-data directory per launch. No browser is downloaded: playwright
drives the system binary (`executable_path`).
"""
from __future__ import annotations

import io
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["CHROMIUM", "CHROMIUM_ARGS", "require_chromium", "ViewBrowser", "ChromiumMissing"]

CHROMIUM = os.environ.get("PREGRASP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ("--headless=new", "--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync")
SETTLE_POLL_S = 0.5     # between two screenshots compared for "the page stopped changing"
SETTLE_LIMIT_S = 120.0  # give up waiting for a still page this long after the first shot
#                         (SwiftShader takes ~15 s over the first frame: shader compiles)
# s for the page to connect to the viser server: a bound, not a wait. 30 s ran out for 2 of
# 4 screenshots while a benchmark loaded the machine (load 2.5): SwiftShader's first frame and
# the page's scripts then share two cores with everything else.
CONNECT_LIMIT_S = 120.0
CONSOLE_TAIL = 12       # console lines quoted when the page does not connect


class ChromiumMissing(RuntimeError):
    """Chromium is not installed where the project's setup puts it."""


def require_chromium() -> str:
    """The Chromium binary, or ChromiumMissing telling how to install it."""
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        raise ChromiumMissing(f"no Chromium at {CHROMIUM}: run scripts/setup (it installs "
                              "Debian's chromium package) or set PREGRASP_CHROMIUM")
    return CHROMIUM


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


class ViewBrowser:
    """One headless Chromium page on a view's URL. Use as a context manager.

    `status_text` is what the page's connection status says once it is connected and has the
    server's first messages: viser writes the server's label there (FetchView's title), and
    "Connected" only when the server has no label. Waiting for "Connected" on a labelled
    server was a race: the word shows only between the connection and the label's message,
    and when both land in one render (a loaded machine, or a reconnect after the first
    socket's 5 s timeout) it is never drawn; the page connected, the wait ran out."""

    def __init__(self, url: str, width: int = 1280, height: int = 800,
                 status_text: str = "Connected") -> None:
        self.url, self.width, self.height = url, width, height
        self.status_text = status_text
        self.console: list[str] = []
        self._pw: Any = None
        self._browser: Any = None
        self.page: Any = None

    def __enter__(self) -> "ViewBrowser":
        from playwright.sync_api import sync_playwright
        executable = require_chromium()
        self._pw = sync_playwright().start()
        self._browser = self._pw.chromium.launch(executable_path=executable,
                                                 args=list(CHROMIUM_ARGS), headless=True)
        self.page = self._browser.new_page(viewport={"width": self.width,
                                                     "height": self.height})
        self.page.on("console", lambda m: self.console.append(m.text))
        self.page.goto(self.url)
        try:
            self.page.get_by_text(self.status_text, exact=True).first.wait_for(
                timeout=CONNECT_LIMIT_S * 1000)
        except Exception as exc:
            self.__exit__()
            tail = "\n  ".join(self.console[-CONSOLE_TAIL:])
            raise TimeoutError(f"{self.url} did not show {self.status_text!r} within "
                               f"{CONNECT_LIMIT_S} s; the page's console ended:\n  {tail}"
                               ) from exc
        return self

    def __exit__(self, *exc: object) -> None:
        if self._browser is not None:
            self._browser.close()
        if self._pw is not None:
            self._pw.stop()

    def webgl_renderer(self) -> str:
        """The console line viser logs about WebGL ('' if none yet)."""
        return next((line for line in self.console if "WebGL support" in line), "")

    def dismiss_notifications(self, wait_s: float = 0.0) -> None:
        """Close viser's toasts (e.g. 'Software WebGL rendering detected', shown once the
        first frame is drawn in software), waiting up to `wait_s` for the first one."""
        buttons = self.page.locator(".mantine-Notification-closeButton")
        if wait_s > 0:
            try:
                buttons.first.wait_for(timeout=wait_s * 1000)
            except Exception:   # none came (a GPU machine)
                return
        for button in buttons.all():
            try:
                button.click(timeout=2_000)
            except Exception:   # already gone
                pass

    def hide_notifications(self) -> None:
        """Hide viser's toasts for good (a style rule: they may come at any time after the
        first frame, and are not part of the view)."""
        self.page.add_style_tag(content=".mantine-Notifications-root{display:none!important}")

    def settled(self, condition: Callable[[np.ndarray], bool] | None = None) -> np.ndarray:
        """A screenshot (H, W, 3 uint8) once two taken SETTLE_POLL_S apart are equal (and
        `condition(image)` holds); raises TimeoutError after SETTLE_LIMIT_S."""
        deadline = None
        last = None
        while True:
            image = _rgb(self.page.screenshot())
            deadline = deadline or time.monotonic() + SETTLE_LIMIT_S
            if (last is not None and np.array_equal(image, last)
                    and (condition is None or condition(image))):
                return image
            if time.monotonic() > deadline:
                raise TimeoutError(f"the page did not settle within {SETTLE_LIMIT_S} s")
            last = image
            time.sleep(SETTLE_POLL_S)

    def save(self, path: str | Path, image: np.ndarray) -> None:
        """Write `image` as a PNG (palette-quantized: small files for docs/)."""
        from PIL import Image
        Image.fromarray(image).quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                        dither=Image.Dither.NONE).save(path, optimize=True)
