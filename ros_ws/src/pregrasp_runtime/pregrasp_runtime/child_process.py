"""Node processes that cannot outlive whoever started them.

A graph started by `scripts/start`, `scripts/demo` or a graph test runs each node in its own
process group, so that a Ctrl-C in the terminal reaches the supervisor alone and the supervisor
stops the nodes in order. The price: if the supervisor itself dies without its clean-up (SIGKILL,
a killed pytest), the nodes are reparented to init and keep running (and publishing) for ever.
Linux's parent-death signal closes that hole: each child asks the kernel for SIGTERM when its
parent exits, which the node runtime answers with its normal shutdown.
"""
from __future__ import annotations

import ctypes
import signal
import sys

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def terminate_with_parent() -> None:
    """`subprocess.Popen(preexec_fn=...)`: SIGTERM this child when its parent exits.

    The signal follows the parent *thread* that forked, so start node processes from a
    long-lived thread (the main thread of a supervisor or a test). A no-op off Linux.
    """
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
