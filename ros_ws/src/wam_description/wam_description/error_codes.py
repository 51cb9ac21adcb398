"""The error codes every result of the graph carries, as plain Python.

`ErrorCode` mirrors the constants of `pregrasp_msgs/msg/ErrorCode.msg` (same names, same
values; tests/unit/wam_sim/test_sim_state.py compares them), so that the ROS-free planning
library and the simulator's ROS-free core name failures without importing generated messages.
It lives here because both `pregrasp_planner` and `wam_sim` depend on this package and may not
depend on each other. Ranges: 1-9 the goal, 10-19 the start state, 20-29 transition selection,
30-39 rotation, 40-49 reach/transport planning, 50-59 execution, 60-69 the graph.
"""
from __future__ import annotations

from enum import IntEnum

__all__ = ["ErrorCode"]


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
