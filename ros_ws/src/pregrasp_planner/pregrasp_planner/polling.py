"""Cancel and deadline checks for the library's long loops (no ROS import).

Every loop that can run for seconds (goal filtering, IK over many poses, the caging-set
computation) calls a :class:`StopPoll` once per item, so a cancel or an exhausted time limit
ends the query within a poll interval instead of after the loop. ``should_stop`` may be costly
(an action server's cancel check), so it is called at most every ``interval_s``; the deadline
is compared on every call (a clock read). Polling draws no random numbers and changes no order:
a query that is neither canceled nor out of time computes exactly what it computed before.
"""
from __future__ import annotations

import time
from typing import Callable

from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError

__all__ = ["POLL_INTERVAL_S", "StopPoll"]

#: Longest time between two ``should_stop`` calls of a busy loop [s] (well inside the 0.5 s a
#: cancel must take).
POLL_INTERVAL_S = 0.05


class StopPoll:
    """``poll()`` raises ``PlanningCanceled`` once ``should_stop()`` is True, or
    ``PlanningError(TIMEOUT)`` once ``time.perf_counter()`` passes ``deadline``.

    Args:
        stage: the stage named in the errors.
        should_stop: the caller's cancel flag (None: never canceled).
        deadline: ``time.perf_counter()`` value at which the query is out of time [s]
            (None: no deadline).
        what: what runs out of time, for the TIMEOUT message (e.g. "goal sampling").
    """

    def __init__(self, stage: str, should_stop: Callable[[], bool] | None = None,
                 deadline: float | None = None, what: str = "planning",
                 interval_s: float = POLL_INTERVAL_S) -> None:
        self.stage, self.should_stop, self.deadline, self.what = stage, should_stop, deadline, what
        self.interval_s = interval_s
        self._next_poll = 0.0  # the first call always asks should_stop

    def __call__(self) -> None:
        now = time.perf_counter()
        if self.should_stop is not None and now >= self._next_poll:
            self._next_poll = now + self.interval_s
            if self.should_stop():
                raise PlanningCanceled(self.stage)
        if self.deadline is not None and now > self.deadline:
            raise PlanningError(self.stage, ErrorCode.TIMEOUT,
                                f"the time limit ran out during {self.what}")
