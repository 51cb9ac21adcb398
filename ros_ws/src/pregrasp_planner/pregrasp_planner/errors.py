"""Typed planning failures.

Every planner raises `PlanningError` (never returns a bare None): it names the stage that failed,
a machine-readable `ErrorCode` and a human-readable reason, so an action server can put all three
into its result. The numeric codes equal the constants of `pregrasp_msgs/msg/ErrorCode`
(a test checks that the two lists agree), so this module needs no ROS import.
"""
from __future__ import annotations

from enum import IntEnum


class ErrorCode(IntEnum):
    """Mirror of `pregrasp_msgs/msg/ErrorCode.msg` (same names, same values)."""

    SUCCESS = 0
    INVALID_GOAL = 1
    UNKNOWN_OBJECT = 2
    UNKNOWN_DESTINATION = 3
    CANCELED = 4
    TIMEOUT = 5
    START_IN_COLLISION = 10
    START_OUT_OF_LIMITS = 11
    INVALID_JOINTS = 12
    NO_FEASIBLE_ORIENTATION = 20
    NO_IK_SOLUTION = 21
    ALL_IK_IN_COLLISION = 22
    NOT_CAGEABLE = 30
    EXPANSIONS_EXHAUSTED = 31
    PLANNING_FAILED = 40
    GOAL_UNREACHABLE = 41
    GOAL_IN_COLLISION = 42
    EXECUTION_FAILED = 50
    INVALID_TRAJECTORY = 51
    TRAJECTORY_START_MISMATCH = 52
    LIMIT_VIOLATION = 53
    BUSY = 60
    NODE_UNAVAILABLE = 61
    INTERNAL_ERROR = 99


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


#: Reach failures after which the reach to q_t is retried to the whole grasp region (the few
#: cheapest goals can all be hard to reach; see pipeline.plan_fetch and the orchestrator).
REACH_RETRY_CODES = (ErrorCode.PLANNING_FAILED, ErrorCode.TIMEOUT, ErrorCode.GOAL_IN_COLLISION)
#: Time limit [s] of that first reach to q_t when the retry is possible (the retry gets the
#: reach's full limit). In the seed-0 experiments the slowest of 110 successful reaches to q_t
#: took 4.6 s, while each of the 13 that failed used its whole 60 s before the retry.
TARGET_REACH_TIME_LIMIT_S = 10.0
