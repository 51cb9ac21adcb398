"""Typed planning failures.

Every planner raises `PlanningError` (never returns a bare None): it names the stage that failed,
a machine-readable `ErrorCode` and a human-readable reason, so an action server can put all three
into its result. `ErrorCode` is the one plain-Python mirror of `pregrasp_msgs/msg/ErrorCode`,
defined in `wam_description.error_codes` (the simulator uses it too) and re-exported here as
part of the library's failure vocabulary, so this module needs no ROS import.
"""
from __future__ import annotations

from wam_description.error_codes import ErrorCode

__all__ = ["ErrorCode", "PlanningCanceled", "PlanningError"]


class PlanningError(Exception):
    """A planner could not produce a result.

    Attributes:
        stage: which stage failed: "selection", "rotation", "reach", "transport", ...
        code: what kind of failure (an `ErrorCode`).
        reason: why, in words a user can act on.
        details: optional per-item reasons (e.g. one line per sampled orientation).
    """

    def __init__(self, stage: str, code: ErrorCode, reason: str,
                 details: tuple[str, ...] = ()) -> None:
        super().__init__(f"{stage}: {reason}")
        self.stage = stage
        self.code = ErrorCode(code)
        self.reason = reason
        self.details = tuple(details)

    def __reduce__(self):  # picklable across multiprocessing workers
        return (type(self), (self.stage, self.code, self.reason, self.details))


class PlanningCanceled(PlanningError):
    """The caller asked the planner to stop (a `should_stop()` callback returned True)."""

    def __init__(self, stage: str, reason: str = "canceled by the caller") -> None:
        super().__init__(stage, ErrorCode.CANCELED, reason)

    def __reduce__(self):
        return (type(self), (self.stage, self.reason))
