"""A node process started with `terminate_with_parent` does not outlive a parent killed with
SIGKILL (the way a killed pytest or supervisor used to leave whole graphs running)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

# The parent: starts a sleeping child in its own session (as the supervisor does), prints its
# pid, then waits to be killed.
PARENT = """
import subprocess, sys, time
from pregrasp_runtime.child_process import terminate_with_parent
kwargs = {"preexec_fn": terminate_with_parent} if sys.argv[1] == "guarded" else {}
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                         start_new_session=True, **kwargs)
print(child.pid, flush=True)
time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A killed child stays a zombie until init reaps it: that is not running.
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


def _orphan_survives(mode: str) -> bool:
    parent = subprocess.Popen([sys.executable, "-c", PARENT, mode], stdout=subprocess.PIPE,
                              text=True)
    child_pid = int(parent.stdout.readline())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and _alive(child_pid):
        time.sleep(0.05)
    survived = _alive(child_pid)
    if survived:
        os.kill(child_pid, signal.SIGKILL)
    return survived


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_child_ends_when_its_parent_is_killed() -> None:
    assert not _orphan_survives("guarded")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_without_it_the_child_is_orphaned() -> None:
    # The control: the same parent without the guard leaves its child running.
    assert _orphan_survives("unguarded")
