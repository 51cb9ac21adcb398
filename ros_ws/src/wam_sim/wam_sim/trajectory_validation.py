"""What the simulator accepts as an arm trajectory, and the limits it checks (ROS-free).

A goal's points arrive in the goal's joint order with optional velocities; `validate_trajectory`
reorders them to the arm's model order and rejects, with a `SimError` naming the point and the
joint, anything the kinematic simulator could not follow exactly: wrong joint names, sizes,
non-finite values, times that do not increase, positions and velocities over the limits
(waypoints and the average over every segment), or a first point away from the current state.
Units: rad, rad/s, s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from wam_description.error_codes import ErrorCode
from wam_description.joint_names import duplicated_names

FloatArray = NDArray[np.float64]

DEFAULT_START_TOLERANCE_RAD = 0.05
# A goal may widen the start tolerance up to this (rad): beyond it "start where the arm is"
# means nothing; a farther start must be reached by a timed first point, not tolerated.
MAX_START_TOLERANCE_RAD = 0.2
VELOCITY_SLACK = 1.01           # allow 1 % over v_max: time parameterizers round
POSITION_EPS_RAD = 1e-9         # float round-off on limits is not a violation
# 400 s at the planners' 50 Hz sampling; a goal over it is refused before it is converted, so a
# hostile 1 000 000-point goal costs neither memory nor the simulator's tick.
MAX_TRAJECTORY_POINTS = 20_000


class SimError(Exception):
    """A goal the simulator cannot execute: ``code`` (ErrorCode) and a ``message`` in words."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = ErrorCode(code)
        self.message = message


@dataclass(frozen=True)
class RawPoint:
    """One trajectory point as received (goal joint order; s, rad, rad/s; velocities may be [])."""

    time_s: float
    positions: Sequence[float]
    velocities: Sequence[float] = ()


@dataclass(frozen=True)
class Trajectory:
    """A validated arm trajectory in arm-joint order, starting at t = 0 (s).

    ``positions``/``velocities`` are (N, 7); ``has_velocity[i]`` says whether point i came with
    velocities. A segment whose both ends have velocities is a cubic Hermite, else linear.
    """

    times_s: FloatArray
    positions: FloatArray
    velocities: FloatArray
    has_velocity: NDArray[np.bool_]

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def sample(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """Position (rad) and velocity (rad/s) at time ``t_s`` after the start.

        Exactly the waypoint at each waypoint time; the last point (at rest) after the end.
        """
        ts = self.times_s
        if t_s >= ts[-1]:
            return self.positions[-1].copy(), np.zeros(self.positions.shape[1])
        t_s = max(t_s, 0.0)
        # side="right": at t == ts[i] we land in segment i at s = 0, which returns p_i exactly
        i = int(np.searchsorted(ts, t_s, side="right")) - 1
        h = ts[i + 1] - ts[i]
        s = (t_s - ts[i]) / h
        p0, p1 = self.positions[i], self.positions[i + 1]
        if not (self.has_velocity[i] and self.has_velocity[i + 1]):
            return p0 + s * (p1 - p0), (p1 - p0) / h
        m0, m1 = self.velocities[i] * h, self.velocities[i + 1] * h
        s2, s3 = s * s, s * s * s
        q = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0
             + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1)
        qd = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0
              + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h
        return q, qd


@dataclass(frozen=True)
class ArmLimits:
    """Arm joint names (in model order) and their limits: rad, rad, rad/s, each (7,)."""

    joint_names: tuple[str, ...]
    q_lower: FloatArray
    q_upper: FloatArray
    v_max: FloatArray


def _reorder(names: Sequence[str], limits: ArmLimits) -> list[int]:
    """For each arm joint (model order) its index in ``names``; INVALID_JOINTS if not a match."""
    arm, names = limits.joint_names, list(names)
    problems = {"duplicated": duplicated_names(names),
                "unknown": [n for n in names if n not in arm],
                "missing": [n for n in arm if n not in names]}
    if any(problems.values()) or len(names) != len(arm):
        raise SimError(ErrorCode.INVALID_JOINTS,
                       f"trajectory joint_names must be exactly the {len(arm)} arm joints "
                       f"{list(arm)} in any order: got {len(names)} names {names}"
                       + "".join(f"; {k} {v}" for k, v in problems.items() if v))
    return [names.index(n) for n in arm]


def validate_trajectory(joint_names: Sequence[str], points: Sequence[RawPoint],
                        q_current: FloatArray, qd_current: FloatArray, limits: ArmLimits,
                        start_tolerance_rad: float = DEFAULT_START_TOLERANCE_RAD) -> Trajectory:
    """Check a non-empty trajectory and return it reordered to arm-joint order.

    If the first point's time is > 0 the current state is prepended at t = 0, as
    joint_trajectory_controller does, so the arm moves there smoothly. Raises ``SimError``:
    INVALID_JOINTS (names), INVALID_TRAJECTORY (empty, sizes, non-finite, times),
    LIMIT_VIOLATION (positions, waypoint velocities, average segment velocities; the cubic's
    speed between waypoints is not checked), TRAJECTORY_START_MISMATCH.
    """
    order = _reorder(joint_names, limits)
    if not points:
        raise SimError(ErrorCode.INVALID_TRAJECTORY, "trajectory has no points")
    check_point_count(len(points))
    T, P, V, has_vel = _parse_points(points, order, limits.joint_names)
    _check_waypoint_limits(P, V, limits)
    q_now = np.asarray(q_current, dtype=float)
    _check_start(float(T[0]), P[0], q_now, limits.joint_names, start_tolerance_rad)
    shift = int(T[0] > 0.0)   # index shift from the prepended start point
    if shift:
        T = np.concatenate([[0.0], T])
        P = np.vstack([q_now, P])
        V = np.vstack([np.asarray(qd_current, dtype=float), V])
        has_vel = np.concatenate([has_vel[:1], has_vel])
    _check_segment_speeds(T, P, shift, limits)
    return Trajectory(T, P, V, has_vel)


def check_point_count(n_points: int) -> None:
    """INVALID_TRAJECTORY for more than ``MAX_TRAJECTORY_POINTS`` points (check it before
    converting a message's points: the conversion alone is the cost the bound avoids)."""
    if n_points > MAX_TRAJECTORY_POINTS:
        raise SimError(ErrorCode.INVALID_TRAJECTORY,
                       f"trajectory has {n_points} points, over MAX_TRAJECTORY_POINTS = "
                       f"{MAX_TRAJECTORY_POINTS}; sample it more coarsely (the simulator "
                       "interpolates between points)")


def _parse_points(points: Sequence[RawPoint], order: list[int], names: tuple[str, ...]
                  ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Times (s, strictly increasing), positions and velocities (N, 7; zeros where a point has
    none) in arm order, and which points came with velocities.

    Checked as arrays (a long trajectory must not cost a Python loop per value); the error names
    the first bad point, with the checks of one point in the order: sizes, positions,
    velocities, time, time increasing.
    """
    n, n_all = len(order), len(points)
    n_pos = np.fromiter((len(p.positions) for p in points), dtype=np.int64, count=n_all)
    n_vel = np.fromiter((len(p.velocities) for p in points), dtype=np.int64, count=n_all)
    m = _first(np.flatnonzero((n_pos != n) | ((n_vel != 0) & (n_vel != n))), n_all)
    good = points[:m]           # points before the first wrongly sized one parse as arrays
    P = np.array([p.positions for p in good], dtype=float).reshape(m, n)[:, order]
    has_vel = n_vel[:m] == n
    V = np.zeros((m, n))
    with_vel = np.flatnonzero(has_vel)
    V[with_vel] = np.array([good[i].velocities for i in with_vel],
                           dtype=float).reshape(-1, n)[:, order]
    T = np.array([float(p.time_s) for p in good], dtype=float)
    bad_p, bad_v = ~np.isfinite(P), ~np.isfinite(V)
    bad_t = ~np.isfinite(T) | (T < 0.0)
    not_after = np.concatenate([[False], T[1:] <= T[:-1]])
    checks = (bad_p.any(axis=1), bad_v.any(axis=1), bad_t, not_after)
    k = min([m] + [_first(np.flatnonzero(c), m) for c in checks])
    if k < n_all:
        _raise_point_error(k, points[k], n, P, V, T, (bad_p, bad_v), checks, names)
    return T, P, V, has_vel


def _first(indices: NDArray[np.int64], default: int) -> int:
    return int(indices[0]) if len(indices) else default


def _raise_point_error(k: int, p: RawPoint, n: int, P: FloatArray, V: FloatArray,
                       T: FloatArray, bad_values: tuple[NDArray[np.bool_], NDArray[np.bool_]],
                       checks: tuple[NDArray[np.bool_], ...], names: tuple[str, ...]) -> None:
    """INVALID_TRAJECTORY naming point k's first failed check (see `_parse_points`)."""
    if k >= len(T):
        raise SimError(ErrorCode.INVALID_TRAJECTORY,
                       f"point {k}: {len(p.positions)} positions and {len(p.velocities)} "
                       f"velocities for {n} joints (velocities: none or one per joint)")
    for what, arr, bad in (("position", P, bad_values[0]), ("velocity", V, bad_values[1])):
        if bad[k].any():
            j = int(np.flatnonzero(bad[k])[0])
            raise SimError(ErrorCode.INVALID_TRAJECTORY,
                           f"point {k}: {names[j]} {what} is {arr[k, j]} (not finite)")
    if checks[2][k]:
        raise SimError(ErrorCode.INVALID_TRAJECTORY,
                       f"point {k}: time_from_start {T[k]} s must be finite and >= 0")
    raise SimError(ErrorCode.INVALID_TRAJECTORY,
                   f"point {k}: time_from_start {T[k]:.6f} s is not after point {k - 1} "
                   f"({T[k - 1]:.6f} s); times must be strictly increasing")


def _check_waypoint_limits(P: FloatArray, V: FloatArray, limits: ArmLimits) -> None:
    """LIMIT_VIOLATION for the first waypoint position or velocity over its limit."""
    names, lo, hi, vmax = limits.joint_names, limits.q_lower, limits.q_upper, limits.v_max
    bad = np.argwhere((P < lo - POSITION_EPS_RAD) | (P > hi + POSITION_EPS_RAD))
    if len(bad):
        k, j = bad[0]
        raise SimError(ErrorCode.LIMIT_VIOLATION,
                       f"point {k}: {names[j]} position {P[k, j]:.4f} rad is outside "
                       f"[{lo[j]:.4f}, {hi[j]:.4f}] rad")
    bad = np.argwhere(np.abs(V) > VELOCITY_SLACK * vmax)
    if len(bad):
        k, j = bad[0]
        raise SimError(ErrorCode.LIMIT_VIOLATION,
                       f"point {k}: {names[j]} velocity {V[k, j]:.4f} rad/s exceeds the limit "
                       f"{vmax[j]:.4f} rad/s")


def _check_start(t_first_s: float, q_first: FloatArray, q_now: FloatArray,
                 names: tuple[str, ...], start_tolerance_rad: float) -> None:
    """TRAJECTORY_START_MISMATCH if the first point is farther than the tolerance (rad) from
    the arm's current configuration in any joint, or away from it at t = 0 s (an instant jump;
    a later first point is reached at the velocity limits, see `_check_segment_speeds`)."""
    err = np.abs(q_first - q_now)
    j = int(np.argmax(err))
    if err[j] > start_tolerance_rad:
        raise SimError(ErrorCode.TRAJECTORY_START_MISMATCH,
                       f"point 0: {names[j]} starts at {q_first[j]:.4f} rad but the arm is at "
                       f"{q_now[j]:.4f} rad (|diff| {err[j]:.4f} > tolerance "
                       f"{start_tolerance_rad:.4f} rad)")
    if t_first_s == 0.0 and err[j] > POSITION_EPS_RAD:
        raise SimError(ErrorCode.TRAJECTORY_START_MISMATCH,
                       f"point 0 at t = 0 s: {names[j]} is {err[j]:.4g} rad from the arm "
                       f"({q_now[j]:.4f} rad), an instant jump; give point 0 a time_from_start "
                       "the joint velocity limits can reach it in, or start at the current state")


def _check_segment_speeds(T: FloatArray, P: FloatArray, shift: int, limits: ArmLimits) -> None:
    """Waypoints alone can hide a jump: LIMIT_VIOLATION if the average speed over a segment
    exceeds the limit. `shift` is 1 when the current state was prepended as point -1."""
    names, vmax = limits.joint_names, limits.v_max
    seg_v = np.abs(np.diff(P, axis=0)) / np.diff(T)[:, None]
    bad = np.argwhere(seg_v > VELOCITY_SLACK * vmax)
    if len(bad):
        s, j = bad[0]
        a = "current state" if s < shift else f"point {s - shift}"
        raise SimError(ErrorCode.LIMIT_VIOLATION,
                       f"{a} -> point {s + 1 - shift}: {names[j]} moves "
                       f"{abs(P[s + 1, j] - P[s, j]):.4f} rad in {T[s + 1] - T[s]:.4f} s = "
                       f"{seg_v[s, j]:.4f} rad/s, over the limit {vmax[j]:.4f} rad/s")


def arm_limits(wam: Any) -> ArmLimits:
    """``ArmLimits`` of a ``wam_description.models.WamModel``."""
    return ArmLimits(tuple(wam.arm_joint_names), np.asarray(wam.q_lower, dtype=float),
                     np.asarray(wam.q_upper, dtype=float), np.asarray(wam.v_max_rad_s, dtype=float))


def check_configuration(q: Sequence[float], limits: ArmLimits) -> FloatArray:
    """``q`` as an array if it is 7 finite values within limits, else ValueError saying why."""
    n = len(limits.joint_names)
    if len(q) != n:
        raise ValueError(f"needs {n} values ({', '.join(limits.joint_names)}), got {len(q)}")
    arr = np.asarray(q, dtype=float)
    for j, name in enumerate(limits.joint_names):
        if not math.isfinite(arr[j]):
            raise ValueError(f"{name} is {arr[j]} (not finite)")
        if not limits.q_lower[j] <= arr[j] <= limits.q_upper[j]:
            raise ValueError(f"{name} = {arr[j]:.4f} rad is outside "
                             f"[{limits.q_lower[j]:.4f}, {limits.q_upper[j]:.4f}] rad")
    return arr
