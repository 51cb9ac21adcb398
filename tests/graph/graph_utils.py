"""Helpers for tests that start ROS 2 nodes in separate processes.

Every process gets the test run's ROS_DOMAIN_ID and localhost-only discovery (set by
scripts/test, or here when pytest is run directly), and is killed with its process group when
the test ends, so no test leaves a process behind.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from pregrasp_runtime.child_process import terminate_with_parent

if TYPE_CHECKING:
    from pregrasp_planner.nodes.supervisor import Graph

REPO_ROOT = Path(__file__).resolve().parents[2]
#: The workspace's plain-Python packages (every folder with a setup.py), imported from source.
PYTHON_PACKAGE_DIRS = sorted(p.parent for p in (REPO_ROOT / "ros_ws" / "src").glob("*/setup.py"))


def ros_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for a child node process: this run's domain, localhost discovery."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = os.pathsep.join(
        [str(p) for p in PYTHON_PACKAGE_DIRS] + [env.get("PYTHONPATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


class NodeProcess:
    """A node started as `python -m MODULE ARGS...` in its own process group.

    Use as a context manager; `stop()` sends SIGINT, then SIGKILL after `grace_s`.
    Output goes to `log_path` so a failing test can show it.
    """

    def __init__(self, module: str, args: Sequence[str] = (), *, log_dir: Path,
                 env: dict[str, str] | None = None, name: str | None = None) -> None:
        self.name = name or module.rsplit(".", 1)[-1]
        self.log_path = Path(log_dir) / f"{self.name}.log"
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=self._log, stderr=subprocess.STDOUT, env=env or ros_env(),
            cwd=REPO_ROOT, start_new_session=True, preexec_fn=terminate_with_parent,
        )

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            os.killpg(self.proc.pid, sig)

    def stop(self, grace_s: float = 5.0) -> int | None:
        """Stop the process group: SIGINT, wait, then SIGKILL. Returns the exit code."""
        if self.alive():
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
                self.proc.wait(timeout=grace_s)
            except (subprocess.TimeoutExpired, ProcessLookupError):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=grace_s)
        self._log.close()
        return self.proc.returncode

    def output(self) -> str:
        """Everything the process printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")


def wait_until(predicate: Callable[[], bool], timeout_s: float, *, period_s: float = 0.05,
               what: str = "condition") -> None:
    """Poll `predicate` until it is true; raise AssertionError naming `what` on timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(period_s)
    raise AssertionError(f"timed out after {timeout_s:.1f} s waiting for {what}")


def start_graph(scene: str, tmp: Path, domain_id: int | None = None) -> "Graph":
    """The whole graph (supervisor.Graph) on `scene`, logs and recordings under `tmp`, in this
    run's domain or `domain_id`; returned once every node is ready (stopped if it is not)."""
    from pregrasp_planner.nodes.supervisor import Graph

    env = ros_env() if domain_id is None else ros_env({"ROS_DOMAIN_ID": str(domain_id)})
    graph = Graph(scene, tmp / "logs", env=env,
                  extra_args={"recorder": ["-p", f"output_dir:={tmp / 'runs'}"]})
    graph.start()
    try:
        graph.wait_ready(timeout_s=90.0)
    except BaseException:
        graph.stop()
        raise
    return graph
