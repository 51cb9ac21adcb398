"""Message <-> numpy conversions shared by the planner nodes (validation included)."""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from pregrasp_msgs.msg import JointConfiguration
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pregrasp_planner.config_checks import finite_vector
from pregrasp_planner.errors import ErrorCode, PlanningError
from wam_description.joint_names import duplicated_names


def check_joint_state(msg: JointState, stage: str) -> None:
    """INVALID_JOINTS (PlanningError) unless every name of a JointState is unique and has one
    position: a repeated name or a short position array has no one value per joint."""
    if len(msg.name) != len(msg.position):
        raise PlanningError(stage, ErrorCode.INVALID_JOINTS,
                            f"JointState has {len(msg.name)} names but {len(msg.position)} "
                            "positions; the arrays must have equal lengths")
    repeated = duplicated_names(list(msg.name))
    if repeated:
        raise PlanningError(stage, ErrorCode.INVALID_JOINTS,
                            f"JointState names joints {repeated} more than once; each joint "
                            "must appear once")


def joint_state_to_q(msg: JointState, joint_names: Sequence[str], stage: str) -> np.ndarray:
    """Arm configuration [rad] in `joint_names` order from a JointState (any order, extra joints
    such as the fingers ignored). Raises a typed error naming missing joints or bad values."""
    check_joint_state(msg, stage)
    by_name = dict(zip(msg.name, msg.position))
    missing = [n for n in joint_names if n not in by_name]
    if missing:
        raise PlanningError(stage, ErrorCode.INVALID_JOINTS,
                            f"JointState lacks joints {missing}; expected {list(joint_names)}")
    q = np.array([by_name[n] for n in joint_names], dtype=float)
    bad = [f"{n}={v}" for n, v in zip(joint_names, q) if not math.isfinite(v)]
    if bad:
        raise PlanningError(stage, ErrorCode.INVALID_GOAL, f"non-finite joint positions: {bad}")
    return q


def configurations_to_msgs(Q: np.ndarray) -> list[JointConfiguration]:
    """(k, 7) configurations [rad] to JointConfiguration messages."""
    return [JointConfiguration(positions=[float(v) for v in q]) for q in np.asarray(Q)]


def msgs_to_configurations(msgs: Iterable[JointConfiguration], dof: int, stage: str,
                           label: str = "goal configuration") -> np.ndarray:
    """JointConfiguration messages to (k, dof) [rad], validating length and finiteness
    (an error names the field by ``label`` and the row)."""
    rows = [finite_vector(m.positions, f"{label} {i}", dof, stage)
            for i, m in enumerate(msgs)]
    return np.array(rows).reshape(-1, dof)


def duration(t_s: float) -> Duration:
    """builtin_interfaces/Duration from seconds."""
    sec = int(math.floor(t_s))
    return Duration(sec=sec, nanosec=int(round((t_s - sec) * 1e9)) % 1_000_000_000)


def trajectory_msg(joint_names: Sequence[str], times_s: np.ndarray, positions: np.ndarray,
                   velocities: np.ndarray | None = None) -> JointTrajectory:
    """JointTrajectory (header stamp zero = start on receipt) from sampled times [s],
    positions [rad] and optional velocities [rad/s]."""
    msg = JointTrajectory(joint_names=list(joint_names))
    for k, t in enumerate(times_s):
        point = JointTrajectoryPoint(positions=[float(v) for v in positions[k]],
                                     time_from_start=duration(float(t)))
        if velocities is not None:
            point.velocities = [float(v) for v in velocities[k]]
        msg.points.append(point)
    return msg


def trajectory_positions(msg: JointTrajectory, joint_names: Sequence[str],
                         stage: str) -> np.ndarray:
    """Positions (n, 7) [rad] of a JointTrajectory, reordered to `joint_names`."""
    # sorted lists differ for a repeated name too (it stands in for a missing one)
    if sorted(msg.joint_names) != sorted(joint_names):
        raise PlanningError(stage, ErrorCode.INVALID_JOINTS,
                            f"trajectory joints {list(msg.joint_names)}; expected {list(joint_names)}")
    order = [list(msg.joint_names).index(n) for n in joint_names]
    return np.array([[p.positions[i] for i in order] for p in msg.points]).reshape(-1, len(order))


def timed_trajectory(path: np.ndarray, wam, joint_names: Sequence[str]) -> tuple[JointTrajectory, np.ndarray]:
    """Time-parameterize a joint path within the WAM's velocity/acceleration limits and
    return (JointTrajectory, sample positions (m, 7))."""
    from pregrasp_planner.trajectory import time_parameterize  # toppra import is slow; only planner nodes need it

    timed = time_parameterize(path, wam.v_max_rad_s, wam.a_max_rad_s2,
                              q_lower=wam.q_lower, q_upper=wam.q_upper)
    return (trajectory_msg(joint_names, timed.times_s, timed.positions, timed.velocities),
            timed.positions)


def values_along(path: np.ndarray, values: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Interpolate per-waypoint `values` (e.g. object angles) of `path` at trajectory
    `samples` by normalized joint-space arc length (the timed samples follow the path)."""
    def arc(P: np.ndarray) -> np.ndarray:
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        return s / s[-1] if s[-1] > 0 else np.zeros(len(P))
    return np.interp(arc(samples), arc(path), values)
