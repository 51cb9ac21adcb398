"""A 3D view of a fetch in the browser: the robot from /robot_description, the scene and the
objects, every stage's planned path, the rotation's object path, the transport coloured by
its payload cost c(q), and the selection's s(theta) as a polar plot.

    scripts/view                          live: follows the running graph (scripts/start)
    scripts/view runs/RUN.mcap            a recording, on a timeline (slider, Play)
    scripts/view runs/RUN.mcap --screenshot docs/view.png --at end
                                          one headless Chromium screenshot, then exit

Open the printed URL in a browser. The web server listens on 127.0.0.1 (this machine only)
unless --host says otherwise (e.g. --host 0.0.0.0 for every interface: anyone who can reach
the port sees the view; there is no login).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

EXIT_USAGE = 2


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="scripts/view", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording", nargs="?", type=Path,
                   help="an MCAP recording (runs/*.mcap); none: live from the graph")
    p.add_argument("--host", default="127.0.0.1",
                   help="address the web server binds to (default 127.0.0.1: localhost "
                        "only; 0.0.0.0 serves every interface, without a login)")
    p.add_argument("--port", type=int, default=8080, help="web server port (default 8080)")
    p.add_argument("--screenshot", type=Path, metavar="OUT.png",
                   help="with a recording: save what headless Chromium shows, then exit")
    p.add_argument("--at", default="end", metavar="SECONDS|end|STAGE",
                   help="with --screenshot: the timeline's time in seconds, its end "
                        "(default), or the middle of a stage (e.g. transport)")
    p.add_argument("--size", default="1280x800", metavar="WxH",
                   help="with --screenshot: the browser window in pixels (default 1280x800)")
    args = p.parse_args(argv)
    if args.screenshot is not None and args.recording is None:
        p.error("--screenshot needs a recording")
    if args.recording is not None and not args.recording.is_file():
        p.error(f"no such recording: {args.recording}")
    try:
        args.width, args.height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        p.error(f"--size must be WxH, e.g. 1280x800, not {args.size!r}")
    try:
        args.at = float(args.at)
    except ValueError:
        pass
    return args


def _time_of(replay, at: float | str) -> float:
    """--at as seconds on the replay's timeline (ValueError for an unknown stage)."""
    if isinstance(at, float):
        return at
    if at == "end":
        return float(replay.slider.max)
    # A stage's middle: halfway from its StageResult (its plan is drawn from then on) to the
    # next stage /fetch_object/feedback names (its execution ends), else the recording's end.
    timeline = replay.timeline
    starts = timeline.stage_starts_s()
    results = [timeline.time_of(t) for t, r in replay.recording.stage_results if r.stage == at]
    t0 = results[0] if results else next((t for s, t in starts if s == at), None)
    if t0 is not None:
        t1 = next((t for s, t in starts if t > t0 and s != at), timeline.duration_s)
        return 0.5 * (t0 + t1)
    raise ValueError(f"--at {at}: the recording has no stage {at!r} "
                     f"(it has {', '.join(s for s, _ in starts) or 'none'})")


def _replay(args: argparse.Namespace) -> int:
    from pregrasp_viewer.fetch_view import FetchView
    from pregrasp_viewer.recording import read_recording
    from pregrasp_viewer.replay import Replay

    try:
        recording = read_recording(args.recording)
    except ValueError as exc:
        print(f"view: {exc}", file=sys.stderr)
        return 1
    port = 0 if args.screenshot else args.port      # 0: any free port
    host = "127.0.0.1" if args.screenshot else args.host
    view = FetchView(host=host, port=port, title=recording.path.name)
    try:
        replay = Replay(view, recording)
        if args.screenshot:
            return _screenshot(view, replay, args, f"http://127.0.0.1:{view.port}/")
        replay.start_scores()
        print(f"view: {recording.path} on http://{host}:{view.port}/ (Ctrl-C to stop)",
              file=sys.stderr)
        _wait()
        return 0
    finally:
        view.stop()


def _screenshot(view, replay, args: argparse.Namespace, url: str) -> int:
    from pregrasp_viewer.browser import ChromiumMissing, ViewBrowser

    try:
        replay.slider.value = _time_of(replay, args.at)
    except ValueError as exc:
        print(f"view: {exc}", file=sys.stderr)
        return EXIT_USAGE
    replay.start_scores(wait=True)
    try:
        with ViewBrowser(url, args.width, args.height, status_text=view.title) as browser:
            browser.hide_notifications()
            image = browser.settled()
            args.screenshot.parent.mkdir(parents=True, exist_ok=True)
            browser.save(args.screenshot, image)
    except (ChromiumMissing, TimeoutError) as exc:   # no browser; the page never connected
        print(f"view: {exc}", file=sys.stderr)
        return 1
    print(f"view: wrote {args.screenshot} ({args.screenshot.stat().st_size // 1024} kB)",
          file=sys.stderr)
    return 0


def _live(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from pregrasp_viewer.fetch_view import FetchView
    from pregrasp_viewer.live import LiveView

    view = FetchView(host=args.host, port=args.port, title="live")
    rclpy.init()
    node = LiveView(view)
    print(f"view: live on http://{args.host}:{view.port}/ (Ctrl-C to stop)", file=sys.stderr)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        view.stop()
    return 0


def _wait() -> None:
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def main(argv: list[str] | None = None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    return _replay(args) if args.recording is not None else _live(args)


if __name__ == "__main__":
    sys.exit(main())
