"""Joint-space paths: resampling, the path cost integral of Section V-A, time parameterization.

Paths are (n, 7) float arrays of joint angles [rad]; the distance between two configurations is
the Euclidean norm in the 7-DoF joint space [rad], as in the paper's Fig. 6.

Path cost (Section V-A): "the paths are first re-sampled by linear interpolation in the 7-DoF
c-space. The total path cost is the integral of the safety margin cost metric over the path
length, which we approximated by the sum of the costs over all the re-sampled nodes weighted by
the inter-node path distances": ``cost = sum_{k>=1} c(q_k) |q_k - q_{k-1}|`` [rad/N].

Timing: a cubic spline through the resampled waypoints, parameterized by ``toppra`` (TOPP-RA,
time-optimal under joint velocity and acceleration limits), from rest to rest. If toppra fails
(it returns no trajectory, or its samples break the velocity limits at all or the acceleration
limits by more than 1 %, at 98 % and then 90 % of the limits), the documented
fallback is a conservative rest-to-rest trapezoidal profile on every straight segment of the
polyline (it stops at every vertex, so it follows the planned polyline exactly); a warning is
logged and ``TimedPath.method`` says which one was used.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pregrasp_planner.errors import ErrorCode, PlanningError

__all__ = ["PathEvaluation", "TimedPath", "CostModel", "resample", "path_length_rad",
           "evaluate_path", "time_parameterize", "dedupe", "STAGE"]

FloatArray = NDArray[np.float64]
STAGE = "timing"
_LOG = logging.getLogger(__name__)
#: Consecutive waypoints closer than this [rad] are one point.
_DUPLICATE_RAD = 1e-9
#: Sampled accelerations may exceed the limits by this fraction (discretization). Velocities
#: may not exceed theirs at all, neither the sampled ones nor the finite differences of the
#: sampled positions (what a controller and an outside check of /joint_states see): a referee
#: found 0.1-0.16 % overshoots when 1 % was allowed for both (issue 13).
LIMIT_TOLERANCE = 0.01
#: TOPP-RA plans at these fractions of the limits, in turn, until the samples hold them: it
#: enforces the limits at its grid points only, and between them the spline can overshoot.
_PLANNING_SCALES = (0.98, 0.9)


class CostModel(Protocol):
    """What :func:`evaluate_path` needs: ``PayloadModel.costs`` or any stub with it."""

    def costs(self, Q: FloatArray) -> FloatArray:
        """Payload cost c(q) [1/N] of each row of Q (m, 7)."""


@dataclass(frozen=True, eq=False)
class PathEvaluation:
    """Cost of a path under the payload metric (Section V-A, Fig. 6).

    Attributes:
        cost: sum_k c(q_k) |q_k - q_{k-1}| over the resampled path [rad/N]; inf if a
            configuration with p = 0 lies on a segment of positive length.
        length_rad: Euclidean joint-space length [rad].
        min_payload_n: smallest supportable payload p = 1/c along the path [N].
        costs_along: (m,) c(q_k) at the resampled nodes [1/N].
        arc_length_rad: (m,) cumulative joint-space distance of each node [rad].
    """

    cost: float
    length_rad: float
    min_payload_n: float
    costs_along: FloatArray
    arc_length_rad: FloatArray


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A rest-to-rest joint trajectory sampled in time.

    Attributes:
        times_s: (m,) strictly increasing sample times from 0 [s].
        positions: (m, 7) [rad]; first and last rows equal the path's ends exactly.
        velocities: (m, 7) [rad/s]; first and last rows are 0.
        accelerations: (m, 7) [rad/s^2].
        method: 'toppra', 'trapezoidal' (the fallback) or 'static' (a one-point path).
    """

    times_s: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    method: str = "toppra"

    @property
    def duration_s(self) -> float:
        """Time of the last sample [s]."""
        return float(self.times_s[-1])


def _as_path(path: ArrayLike, name: str = "path") -> FloatArray:
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[0] < 1 or P.shape[1] < 1:
        raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY,
                            f"{name} must be an (n, dof) array with n >= 1, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY, f"{name} has non-finite values")
    return P


def dedupe(path: ArrayLike, tol_rad: float = _DUPLICATE_RAD) -> FloatArray:
    """The path without consecutive points closer than ``tol_rad`` [rad] (the first is kept;
    the last point of the path is always the last point of the result)."""
    P = _as_path(path)
    keep = [0]
    for i in range(1, len(P)):
        if np.linalg.norm(P[i] - P[keep[-1]]) > tol_rad:
            keep.append(i)
    if len(keep) > 1:
        keep[-1] = len(P) - 1  # a near-duplicate end point replaces the kept one: ends stay exact
    return P[keep].copy()


def path_length_rad(path: ArrayLike) -> float:
    """Euclidean joint-space length [rad] of the polyline."""
    P = _as_path(path)
    return float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


def resample(path: ArrayLike, step_rad: float) -> FloatArray:
    """Linear interpolation in joint space so that consecutive points are at most ``step_rad``
    apart (Euclidean, rad). All original vertices are kept (duplicates included); each segment
    is split into equal parts."""
    P = _as_path(path)
    if not (math.isfinite(step_rad) and step_rad > 0.0):
        raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY,
                            f"step_rad must be positive and finite, got {step_rad}")
    if len(P) == 1:
        return P.copy()
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    # The small relative slack keeps a segment of exactly k steps at k parts despite rounding.
    parts = np.maximum(1, np.ceil(seg / step_rad - 1e-9).astype(int))
    chunks = [P[:1]]
    for a, b, n in zip(P[:-1], P[1:], parts):
        t = np.arange(1, n + 1)[:, None] / n
        chunk = a + t * (b - a)
        chunk[-1] = b  # the vertex itself, not a rounded copy
        chunks.append(chunk)
    return np.concatenate(chunks, axis=0)


def evaluate_path(path: ArrayLike, payload_model: CostModel, step_rad: float = 0.01) -> PathEvaluation:
    """Path cost of Section V-A on the path resampled at ``step_rad`` [rad].

    inf costs (p = 0) stay inf without warnings; zero-length segments contribute nothing.
    """
    Q = resample(path, step_rad)
    costs = np.asarray(payload_model.costs(Q), dtype=float).reshape(len(Q))
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    moving = seg > 0.0  # inf * 0 would be nan: a duplicate point adds no length, so no cost
    total = float(np.sum(costs[1:][moving] * seg[moving])) if np.any(moving) else 0.0
    c_max = float(np.max(costs))
    with np.errstate(divide="ignore"):
        min_payload = float(np.divide(1.0, c_max)) if c_max > 0.0 else math.inf
    costs.setflags(write=False)
    arc.setflags(write=False)
    return PathEvaluation(total, float(arc[-1]), min_payload, costs, arc)


def _limits(v: ArrayLike, name: str, dof: int) -> FloatArray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (dof,) or not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY,
                            f"{name} must be {dof} positive finite values, got {a.tolist()}")
    return a


def _within_limits(timed: TimedPath, v_max: FloatArray, a_max: FloatArray) -> bool:
    dt = np.diff(timed.times_s)[:, None]
    v_between = np.abs(np.diff(timed.positions, axis=0)) / np.where(dt > 0.0, dt, np.inf)
    return bool(np.all(np.abs(timed.velocities) <= v_max)
                and np.all(v_between <= v_max)
                and np.all(np.abs(timed.accelerations) <= (1.0 + LIMIT_TOLERANCE) * a_max))


def time_parameterize(path: ArrayLike, v_max: ArrayLike, a_max: ArrayLike, *,
                      sample_period_s: float = 0.02, waypoint_step_rad: float = 0.05,
                      grid_step_rad: float = 0.002, q_lower: ArrayLike | None = None,
                      q_upper: ArrayLike | None = None) -> TimedPath:
    """Time-optimal rest-to-rest timing of a joint path under velocity and acceleration limits.

    Args:
        path: (n, dof) waypoints [rad].
        v_max: (dof,) joint speed limits [rad/s]; a_max: (dof,) acceleration limits [rad/s^2].
        sample_period_s: output sampling period [s] (50 Hz default); the last sample is at the
            end time exactly, so the last interval may be shorter.
        waypoint_step_rad: the polyline is resampled at this step before fitting the spline; a
            fine step keeps the spline within a few mrad of the polyline at its corners.
        grid_step_rad: TOPP-RA grid spacing along the path [rad] (the limits hold at grid
            points; a fine grid keeps the samples in between within them).
        q_lower / q_upper: (dof,) joint position limits [rad]: samples are clipped onto them.
            The spline through a path that runs along a limit overshoots it by up to a mrad
            (seen: J6 at 1.6006 rad for a 1.6 rad limit, which the simulator rejects).
    Returns:
        A :class:`TimedPath`; a one-point, t = 0 path if the path has no length.
    Raises:
        PlanningError(stage='timing', INVALID_TRAJECTORY): malformed input.
    """
    P = _as_path(path)
    dof = P.shape[1]
    v_max, a_max = _limits(v_max, "v_max", dof), _limits(a_max, "a_max", dof)
    for name, value in (("sample_period_s", sample_period_s), ("waypoint_step_rad", waypoint_step_rad),
                        ("grid_step_rad", grid_step_rad)):
        if not (math.isfinite(value) and value > 0.0):
            raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY,
                                f"{name} must be positive and finite, got {value}")
    P = dedupe(P)
    if len(P) == 1:
        z = np.zeros((1, dof))
        return TimedPath(np.zeros(1), P.copy(), z, z.copy(), "static")
    lo = np.full(dof, -np.inf) if q_lower is None else _as_bound(q_lower, "q_lower", dof)
    hi = np.full(dof, np.inf) if q_upper is None else _as_bound(q_upper, "q_upper", dof)
    timed = _timed(P, v_max, a_max, sample_period_s, waypoint_step_rad, grid_step_rad)
    # The spline through waypoints that run along a position limit bulges past it (by up to a
    # few mrad). Pull the inner waypoints of an offending joint in by 1.5 x the overshoot and
    # time again, so the timing stays consistent; a clip is only the last resort.
    fit = P.copy()
    for _ in range(3):
        over_hi = np.max(timed.positions - hi, axis=0)
        over_lo = np.max(lo - timed.positions, axis=0)
        if np.all(over_hi <= 0.0) and np.all(over_lo <= 0.0):
            return timed
        inner_lo = lo + 1.5 * np.maximum(over_lo, 0.0)
        inner_hi = hi - 1.5 * np.maximum(over_hi, 0.0)
        fit[1:-1] = np.clip(fit[1:-1], inner_lo, inner_hi)  # the ends stay exact
        timed = _timed(fit, v_max, a_max, sample_period_s, waypoint_step_rad, grid_step_rad)
    return dataclasses.replace(timed, positions=np.clip(timed.positions, lo, hi))


def _timed(P: FloatArray, v_max: FloatArray, a_max: FloatArray, period: float,
           waypoint_step: float, grid_step: float) -> TimedPath:
    """TOPP-RA timing of P, or the trapezoidal fallback (logged) when it fails."""
    timed, reason = None, ""
    for scale in _PLANNING_SCALES:
        try:
            timed = _toppra(P, scale * v_max, scale * a_max, period, waypoint_step, grid_step)
            reason = "" if timed is not None else "toppra found no parameterization"
        except Exception as exc:  # toppra raises assorted numerical errors; the fallback is safe
            timed, reason = None, f"toppra raised {type(exc).__name__}: {exc}"
        if timed is not None and not _within_limits(timed, v_max, a_max):
            timed, reason = None, ("toppra's samples exceed the velocity limits or the "
                                   "acceleration limits by more than 1 %")
        if timed is not None:
            return timed
    _LOG.warning("time_parameterize: %s; falling back to per-segment trapezoidal timing "
                 "(stops at each of the %d vertices)", reason, len(P))
    return _trapezoidal(P, v_max, a_max, period)


def _as_bound(values: ArrayLike, name: str, dof: int) -> FloatArray:
    b = np.asarray(values, dtype=float).reshape(-1)
    if b.shape != (dof,) or np.any(np.isnan(b)):
        raise PlanningError(STAGE, ErrorCode.INVALID_TRAJECTORY,
                            f"{name} must be {dof} numbers, got {np.asarray(values).tolist()}")
    return b


def _toppra(P: FloatArray, v_max: FloatArray, a_max: FloatArray, period: float,
            waypoint_step: float, grid_step: float) -> TimedPath | None:
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    Q = dedupe(resample(P, waypoint_step))
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    spline = toppra.SplineInterpolator(ss, Q)
    # Grid: every knot plus uniform points in between, so each spline piece is resolved.
    n_grid = int(np.ceil(ss[-1] / grid_step))
    grid = np.sort(np.concatenate([ss, np.linspace(0.0, ss[-1], max(n_grid, 2) + 1)]))
    grid = grid[np.concatenate([[True], np.diff(grid) > 0.1 * grid_step])]  # no sliver stages
    grid[0], grid[-1] = 0.0, ss[-1]
    limits = [constraint.JointVelocityConstraint(np.column_stack([-v_max, v_max])),
              constraint.JointAccelerationConstraint(np.column_stack([-a_max, a_max]))]
    instance = algo.TOPPRA(limits, spline, gridpoints=grid, solver_wrapper="seidel",
                           parametrizer="ParametrizeConstAccel")
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        return None
    duration = float(traj.duration)
    if not (math.isfinite(duration) and duration > 0.0):
        return None
    times = np.linspace(0.0, duration, int(np.ceil(duration / period - 1e-9)) + 1)
    pos = np.asarray(traj(times), dtype=float)
    vel = np.asarray(traj(times, 1), dtype=float)
    acc = np.asarray(traj(times, 2), dtype=float)
    pos[0], pos[-1] = P[0], P[-1]
    vel[0], vel[-1] = 0.0, 0.0
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(acc))):
        return None
    return TimedPath(times, pos, vel, acc, "toppra")


def _segment_profile(length: float, v: float, a: float) -> tuple[float, float]:
    """(accelerating time, total time) of a rest-to-rest trapezoid (or triangle) over length."""
    if length <= v * v / a:  # never reaches v: triangle
        t_acc = math.sqrt(length / a)
        return t_acc, 2.0 * t_acc
    t_acc = v / a
    return t_acc, length / v + t_acc


def _trapezoidal(P: FloatArray, v_max: FloatArray, a_max: FloatArray, period: float) -> TimedPath:
    """Fallback: stop at every vertex; on each segment the joints move in sync along the
    straight line, s in [0, |dq|] with a trapezoidal speed profile limited by the slowest joint."""
    times, pos, vel, acc = [np.zeros(1)], [P[:1]], [np.zeros((1, P.shape[1]))], \
        [np.zeros((1, P.shape[1]))]
    t0 = 0.0
    for a_pt, b_pt in zip(P[:-1], P[1:]):
        d = b_pt - a_pt
        length = float(np.linalg.norm(d))
        u = d / length  # unit direction; joint j moves u_j ds
        with np.errstate(divide="ignore"):
            v_s = float(np.min(v_max / np.abs(u)))
            a_s = float(np.min(a_max / np.abs(u)))
        t_acc, t_total = _segment_profile(length, v_s, a_s)
        v_peak = a_s * t_acc
        t = np.linspace(0.0, t_total, int(np.ceil(t_total / period - 1e-9)) + 1)[1:]
        s = np.where(t < t_acc, 0.5 * a_s * t**2,
                     np.where(t <= t_total - t_acc, 0.5 * a_s * t_acc**2 + v_peak * (t - t_acc),
                              length - 0.5 * a_s * (t_total - t) ** 2))
        sd = np.where(t < t_acc, a_s * t, np.where(t <= t_total - t_acc, v_peak, a_s * (t_total - t)))
        sdd = np.where(t < t_acc, a_s, np.where(t <= t_total - t_acc, 0.0, -a_s))
        seg_pos = a_pt + s[:, None] * u
        seg_pos[-1] = b_pt
        sd[-1] = 0.0
        times.append(t0 + t)
        pos.append(seg_pos)
        vel.append(sd[:, None] * u)
        acc.append(sdd[:, None] * u)
        t0 += t_total
    return TimedPath(np.concatenate(times), np.concatenate(pos), np.concatenate(vel),
                     np.concatenate(acc), "trapezoidal")
