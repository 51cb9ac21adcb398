"""Test configuration: keep ROS traffic of this run on localhost in its own domain.

The workspace packages are imported from the source tree through PYTHONPATH, which
scripts/_env.sh sets (scripts/test sources it); run the tests with scripts/test."""
from __future__ import annotations

import os
import signal

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

# A test suite started in the background by a non-interactive shell (`scripts/test &`, nohup)
# inherits SIGINT ignored, and so would every process it starts: Python installs no
# KeyboardInterrupt handler then, and the tests of Ctrl-C (replay, ros2 CLI, experiments) wait
# for an exit that never comes (4 failures in such a run). A handler here is reset to the
# default across exec, so the children start with Ctrl-C working, as from a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _graphs_in(values) -> list:
    """The supervisor Graphs among a test's fixture values (bare, or first of a tuple)."""
    from pregrasp_planner.nodes.supervisor import Graph

    found = []
    for value in values:
        for candidate in (value if isinstance(value, tuple) else (value,)):
            if isinstance(candidate, Graph):
                found.append(candidate)
    return found


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failed test that used a node graph reports which nodes have died and every node's
    last log lines: CI shows the test output, not the logs under pytest's tmp dir."""
    outcome = yield
    report = outcome.get_result()
    if not report.failed:
        return
    for graph in _graphs_in(getattr(item, "funcargs", {}).values()):
        died = dict(graph.dead())  # node -> exit code
        lines = [f"dead nodes: {died or 'none'}"]
        for name in graph.procs:
            tail = graph.log_tail(name, lines=12 if name in died else 3)
            lines.append(f"--- {name} (log tail)\n{tail}")
        report.sections.append(("node graph", "\n".join(lines)))
