"""Keep-upright constraint on a held object (paper Section III-C) and CBiRRT on it.

The object is fixtured in the hand: ``T_world_object(q) = T_world_grasp(q) @ T_grasp_object``.
Its tilt is the angle between the object's z axis and world z (roll and pitch combined; yaw is
free)::

    z_o(q)   = R_world_grasp(q) @ R_grasp_object @ e_z
    tilt(q)  = acos(z_o . e_z)                                       [rad]

The constraint in Berenson's TSR-distance style is zero on the whole allowed set and grows
outside it, so that a projection only moves configurations that are outside (CBiRRT)::

    f(q) = max(0, tilt(q) - tol_inner),   tol_inner = tol * (1 - margin)

Jacobian: the object turns with the grasp frame's world angular velocity w = J_w(q) dq (the
angular rows of the LOCAL_WORLD_ALIGNED frame Jacobian), dz_o = w x z_o, hence
``d(z_o . e_z) = w . (z_o x e_z)`` and ``d tilt = -(z_o x e_z)/|z_o x e_z| . w``: the gradient is
the unit tilt axis times J_w, well defined wherever tilt > 0 (in particular wherever f > 0).
The margin keeps projected configurations strictly inside ``tol``, so that short straight
joint-space segments between them stay within ``tol`` too.

The planner (:func:`cbirrt`, :func:`shortcut`, :class:`ConstrainedSteer`) is Berenson et al.'s
CBiRRT (ICRA 2009): a bidirectional RRT whose extensions are sequences of short joint steps,
each projected onto the set by damped Gauss-Newton on f and validity-checked. Projection leaves
out joints that would cross a limit, because the grasp configurations the payload metric picks
often sit at a wrist limit. :func:`verified_path` densifies and checks a result and repairs
grazes locally; :func:`vertical_lift` is the straight lift (orientation held) at either end.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Iterator

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from wam_description.models import WamModel

from pregrasp_planner.collision.dense_check import REFINE, segment_clear, segment_samples

__all__ = ["UprightConstraint", "tilt_of_pose", "ConstrainedSteer", "cbirrt", "shortcut",
           "verified_path", "vertical_lift"]

FloatArray = NDArray[np.float64]
Valid = Callable[[np.ndarray], bool]
Stop = Callable[[], bool]


def tilt_of_pose(T_world_object: np.ndarray) -> float:
    """Angle [rad] between the z axis of a pose (4x4 or 3x3 rotation) and world z."""
    R = np.asarray(T_world_object, dtype=float)[:3, :3]
    return float(math.acos(min(1.0, max(-1.0, R[2, 2]))))


class UprightConstraint:
    """Tilt of a held object, its excess over the tolerance, Jacobians and projection.

    Not thread-safe (keeps a pinocchio Data); make one per thread.

    Args:
        wam: robot model (its 7-DoF ``model`` and grasp frame are used).
        T_grasp_object: 4x4 pose of the object in the grasp frame (only the rotation matters).
        tolerance_rad: allowed tilt tol, in (0, pi/2).
        margin: fraction of tol kept free by projection (tol_inner = tol (1 - margin)), [0, 1).
    """

    def __init__(self, wam: WamModel, T_grasp_object: np.ndarray, tolerance_rad: float,
                 margin: float = 0.15) -> None:
        if not 0.0 < tolerance_rad < 0.5 * math.pi:
            raise ValueError(f"tolerance_rad must be in (0, pi/2), got {tolerance_rad}")
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        self.wam = wam
        self.model = wam.model
        self.data = self.model.createData()
        self.frame_id = self.model.getFrameId(WamModel.GRASP_FRAME)
        self.R_grasp_object = np.array(T_grasp_object, dtype=float)[:3, :3]
        self.tolerance_rad = float(tolerance_rad)
        self.tolerance_inner_rad = float(tolerance_rad) * (1.0 - margin)
        self.q_lower = np.asarray(wam.q_lower, dtype=float)
        self.q_upper = np.asarray(wam.q_upper, dtype=float)

    # -------------------------------------------------------------- kinematics
    def object_z(self, q: np.ndarray) -> FloatArray:
        """World direction (3,) of the object's z axis at configuration q (7,) [rad]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.frame_id].rotation @ self.R_grasp_object[:, 2]

    def tilt(self, q: np.ndarray) -> float:
        """Tilt [rad] of the held object at q."""
        z = self.object_z(q)
        return float(math.acos(min(1.0, max(-1.0, z[2]))))

    def tilt_and_gradient(self, q: np.ndarray) -> tuple[float, FloatArray]:
        """(tilt [rad], d tilt / dq (7,) [rad/rad]); the gradient is 0 at tilt = 0, where the
        tilt is not differentiable (it is a cone apex), which only matters for f's interior."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        z = self.data.oMf[self.frame_id].rotation @ self.R_grasp_object[:, 2]
        tilt = math.acos(min(1.0, max(-1.0, z[2])))
        axis = np.array([z[1], -z[0], 0.0])  # z x e_z
        s = float(np.linalg.norm(axis))
        if s < 1e-12:
            return tilt, np.zeros(self.model.nv)
        J = pin.getFrameJacobian(self.model, self.data, self.frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return tilt, -(axis / s) @ J[3:6]

    # -------------------------------------------------------------- constraint
    def excess(self, q: np.ndarray) -> float:
        """f(q) = max(0, tilt - tol_inner) [rad]: zero inside the (inner) tolerance."""
        return max(0.0, self.tilt(q) - self.tolerance_inner_rad)

    def excess_and_jacobian(self, q: np.ndarray) -> tuple[float, FloatArray]:
        """(f(q), df/dq (7,)): the Jacobian is zero where f = 0."""
        tilt, grad = self.tilt_and_gradient(q)
        f = tilt - self.tolerance_inner_rad
        if f <= 0.0:
            return 0.0, np.zeros_like(grad)
        return f, grad

    def satisfied(self, q: np.ndarray) -> bool:
        """Whether the object tilt at q is within the full tolerance tol."""
        return self.tilt(q) <= self.tolerance_rad

    def project(self, q: np.ndarray, max_iterations: int = 20, damping: float = 1e-6,
                max_step_rad: float = 0.2) -> FloatArray | None:
        """Move q onto the set tilt <= tol_inner (+1e-9) by damped Gauss-Newton steps
        ``dq = -J^T f / (J J^T + damping)`` (minimum-norm for a 1-row J), each capped at
        ``max_step_rad`` (max-norm) and clamped to the joint limits. Returns a new array, or
        None if it did not converge. A q already inside is returned unchanged (copied)."""
        q = np.clip(np.array(q, dtype=float), self.q_lower, self.q_upper)
        for _ in range(max_iterations):
            f, J = self.excess_and_jacobian(q)
            if f <= 1e-9:
                return q
            # A joint whose step would cross its limit is left out and the step recomputed:
            # the grasp configurations the payload metric picks often sit at a wrist limit,
            # where a plain (clipped) Gauss-Newton step would stall.
            for _ in range(3):
                dq = -J * (f / (float(J @ J) + damping))
                out = (J != 0.0) & ((q + dq < self.q_lower) | (q + dq > self.q_upper))
                if not out.any():
                    break
                J = np.where(out, 0.0, J)
            peak = float(np.max(np.abs(dq)))
            if peak > max_step_rad:
                dq *= max_step_rad / peak
            q = np.clip(q + dq, self.q_lower, self.q_upper)
        return q if self.excess(q) <= 1e-9 else None


# ============================================================== CBiRRT on the upright set
class ConstrainedSteer:
    """CBiRRT's constrained extension: straight joint-space steps of at most ``step_rad``
    (max-norm) toward a target, each projected onto the upright set and validity-checked, the
    edge from the previous point also at every ``edge_check_rad``.

    Args:
        upright: the constraint (projection, limits).
        is_valid: collision test of one configuration (7,) -> bool.
    """

    def __init__(self, upright: UprightConstraint, is_valid: Valid, step_rad: float,
                 edge_check_rad: float) -> None:
        self.upright, self.is_valid = upright, is_valid
        self.step_rad, self.edge_check_rad = float(step_rad), float(edge_check_rad)
        self.steps = 0  # projected steps taken (benchmarks read it)

    def edge_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """b and the samples strictly between a and b (every edge_check_rad) are valid."""
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / self.edge_check_rad - 1e-9)))
        return all(self.is_valid(a + (b - a) * (k / n)) for k in range(n, 0, -1))

    def walk(self, q_from: np.ndarray, q_to: np.ndarray, max_steps: int) -> Iterator[FloatArray]:
        """Yield the points of a constrained walk from q_from toward q_to (q_from excluded),
        stopping when a projection fails, jumps, makes no progress or hits a collision.
        Reaching q_to is yielding a point equal to it (q_to must then lie in the set)."""
        q = np.array(q_from, dtype=float)
        dist = float(np.linalg.norm(q_to - q))
        for _ in range(max_steps):
            diff = q_to - q
            peak = float(np.max(np.abs(diff)))
            if peak <= 1e-12:
                return
            q_new = q + diff * min(1.0, self.step_rad / peak)
            q_new = self.upright.project(q_new)
            self.steps += 1
            if q_new is None or float(np.max(np.abs(q_new - q))) > 2.0 * self.step_rad:
                return
            new_dist = float(np.linalg.norm(q_to - q_new))
            # No progress: the projection undoes the step (the target lies "behind" the set).
            if new_dist >= dist - 1e-12 or not self.edge_valid(q, q_new):
                return
            q, dist = q_new, new_dist
            yield q
            if dist <= 1e-9:
                return

    def connect(self, q_from: np.ndarray, q_to: np.ndarray, max_steps: int) -> FloatArray | None:
        """Points (k, 7) of a constrained walk that reaches q_to exactly (q_from excluded,
        q_to last), or None."""
        pts = list(self.walk(q_from, q_to, max_steps))
        if not pts or float(np.max(np.abs(pts[-1] - q_to))) > 1e-9:
            return None
        pts[-1] = np.array(q_to, dtype=float)
        return np.array(pts)


class _Tree:
    """Configurations with parent links; several roots allowed (the goal tree)."""

    def __init__(self, roots: np.ndarray) -> None:
        roots = np.atleast_2d(np.asarray(roots, dtype=float))
        self.n = len(roots)
        self.Q = np.empty((max(1024, 2 * self.n), roots.shape[1]))
        self.Q[:self.n] = roots
        self.parent = np.full(len(self.Q), -1, dtype=int)

    def add(self, q: np.ndarray, parent: int) -> int:
        if self.n == len(self.Q):
            self.Q = np.concatenate([self.Q, np.empty_like(self.Q)])
            self.parent = np.concatenate([self.parent, np.full(len(self.parent), -1)])
        self.Q[self.n], self.parent[self.n] = q, parent
        self.n += 1
        return self.n - 1

    def nearest(self, q: np.ndarray) -> int:
        return int(np.argmin(np.sum((self.Q[:self.n] - q) ** 2, axis=1)))

    def branch(self, i: int) -> FloatArray:
        """Configurations from the root of node i to node i."""
        idx = []
        while i >= 0:
            idx.append(i)
            i = int(self.parent[i])
        return self.Q[idx[::-1]].copy()


def cbirrt(steer: ConstrainedSteer, q_start: np.ndarray, goals: np.ndarray,
           rng: np.random.Generator, stop: Stop, max_extend_steps: int = 400,
           sample: Callable[[np.random.Generator], np.ndarray | None] | None = None,
           start_path: np.ndarray | None = None,
           on_iteration: Callable[[int, int, int], None] | None = None) -> FloatArray | None:
    """Bidirectional RRT on the upright set (Berenson et al. 2009, CBiRRT).

    Each iteration samples a configuration in the joint limits, projects it onto the set, walks
    tree A toward it (keeping every point reached), then walks tree B toward A's newest point;
    the trees swap roles. The start tree has one root, the goal tree one root per goal.

    Args:
        stop: polled every iteration; True ends the search (None returned).
        sample: optional sampler ``sample(rng) -> (7,) or None`` of configurations in the set
            (e.g. task-space biased); None or a None draw falls back to a uniform joint sample,
            projected.
        start_path: (k, 7) walk from q_start (row 0) added to the start tree as a branch (e.g.
            a partial greedy plan), so the search continues from its end too.
        on_iteration: called with (iteration, start-tree size, goal-tree size).
    Returns:
        (n, 7) path from q_start to one of the goals (both rows exact), or None.
    """
    up = steer.upright
    start_tree, goal_tree = _Tree(q_start), _Tree(goals)
    if start_path is not None:
        parent = 0
        for q in np.asarray(start_path, dtype=float)[1:]:
            parent = start_tree.add(q, parent)
    # Trivial case first: a goal reachable in one constrained walk.
    nearest = goal_tree.nearest(q_start)
    direct = steer.connect(q_start, goals[nearest], max_extend_steps)
    if direct is not None:
        return np.vstack([q_start, direct])
    a, b = start_tree, goal_tree
    iteration = 0
    while not stop():
        iteration += 1
        if on_iteration is not None:
            on_iteration(iteration, start_tree.n, goal_tree.n)
        target = sample(rng) if sample is not None else None
        if target is None:
            target = up.project(rng.uniform(up.q_lower, up.q_upper), max_iterations=30)
        if target is None:
            continue
        i = a.nearest(target)
        for q in steer.walk(a.Q[i], target, max_extend_steps):
            i = a.add(q, i)
        q_a = a.Q[i].copy()
        j = b.nearest(q_a)
        for q in steer.walk(b.Q[j], q_a, max_extend_steps):
            j = b.add(q, j)
        if float(np.max(np.abs(b.Q[j] - q_a))) <= 1e-9:
            branch_a, branch_b = a.branch(i), b.branch(j)[::-1]
            path = np.vstack([branch_a, branch_b[1:]])
            return path if a is start_tree else path[::-1].copy()
        a, b = b, a
    return None


def shortcut(steer: ConstrainedSteer, path: np.ndarray, rng: np.random.Generator,
             iterations: int, stop: Stop, max_extend_steps: int = 400) -> FloatArray:
    """Random constrained shortcuts: replace path[i..j] by a constrained walk from path[i] to
    path[j] when that walk exists and is shorter (joint-space length). Ends unchanged."""
    path = np.array(path, dtype=float)
    for _ in range(iterations):
        if stop() or len(path) < 3:
            break
        i, j = sorted(int(k) for k in rng.choice(len(path), 2, replace=False))
        if j - i < 2:
            continue
        old = float(np.sum(np.linalg.norm(np.diff(path[i:j + 1], axis=0), axis=1)))
        # A walk cannot be shorter than the straight line; skip hopeless ones cheaply.
        if float(np.linalg.norm(path[j] - path[i])) >= old - 1e-6:
            continue
        seg = steer.connect(path[i], path[j], max_extend_steps)
        if seg is None:
            continue
        new = float(np.sum(np.linalg.norm(np.diff(np.vstack([path[i], seg]), axis=0), axis=1)))
        if new < old - 1e-6:
            path = np.vstack([path[:i + 1], seg, path[j + 1:]])
    return path


# ================================================== motions that keep the grasp upright
def _track(model: pin.Model, data: pin.Data, fid: int, q: np.ndarray, target: pin.SE3,
           lo: np.ndarray, hi: np.ndarray) -> FloatArray | None:
    """Damped least-squares IK from q to the grasp-frame pose ``target``; a joint whose step
    would leave its limits is frozen and the step recomputed (the redundancy works around it).
    None if it does not converge to 1e-7."""
    q = q.copy()
    for _ in range(20):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        err = pin.log6(data.oMf[fid].actInv(target)).vector  # in the grasp frame
        if np.linalg.norm(err) < 1e-7:
            return q
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
        free = np.ones(len(q), dtype=bool)
        for _ in range(3):
            Jf = J * free
            dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + 1e-8 * np.eye(6), err)
            out = free & ((q + dq < lo) | (q + dq > hi))
            if not out.any():
                break
            free &= ~out
        q = np.clip(q + dq, lo, hi)
    return None


def vertical_lift(wam: WamModel, q: np.ndarray, height_m: float, step_m: float,
                  is_valid: Valid, max_step_rad: float) -> FloatArray:
    """Joint path (k, 7) from q raising the grasp frame straight up by up to ``height_m``,
    orientation held (Cartesian steps <= ``step_m``, halved where a joint would move more than
    ``max_step_rad``). Stops early (possibly k = 1) where the IK fails, the step falls below
    0.5 mm (e.g. a wrist limit), or a point is invalid."""
    model, data = wam.model, wam.model.createData()
    fid = model.getFrameId(WamModel.GRASP_FRAME)
    lo, hi = np.asarray(wam.q_lower), np.asarray(wam.q_upper)
    q = np.array(q, dtype=float)
    pin.framesForwardKinematics(model, data, q)
    T0 = data.oMf[fid].homogeneous.copy()
    path, z, dz = [q.copy()], 0.0, step_m
    while z < height_m - 1e-9 and dz >= 5e-4:
        dz = min(dz, height_m - z)
        target = pin.SE3(T0[:3, :3], T0[:3, 3] + np.array([0.0, 0.0, z + dz]))
        qk = _track(model, data, fid, q, target, lo, hi)
        if qk is None or float(np.max(np.abs(qk - q))) > max_step_rad:
            dz *= 0.5
            continue
        if not is_valid(qk):
            break
        q, z, dz = qk, z + dz, min(step_m, 2.0 * dz)
        path.append(q.copy())
    return np.array(path)


def _densify(path: np.ndarray, upright: UprightConstraint, valid: Valid, max_step: float,
             check_step: float, near: Callable[[], bool]
             ) -> tuple[FloatArray, float, int | None] | None:
    """Output points <= max_step apart (inserted points projected), then every check_step
    sample of every segment checked, and ``REFINE`` times finer next to samples where
    ``near()`` (:func:`.dense_check.segment_clear`): valid and within tol. Returns (points,
    max tilt, index i of the first failing segment points[i] -> points[i + 1] or None), or
    None if an inserted point cannot be projected."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / max_step - 1e-9)))
        for k in range(1, n + 1):
            q = b if k == n else upright.project(a + (b - a) * (k / n))
            if q is None:
                return None
            out.append(q)
    points, worst = np.array(out), upright.tilt(path[0])
    for i, (a, b) in enumerate(zip(points[:-1], points[1:])):
        span = float(np.max(np.abs(b - a)))
        if span > max_step + 1e-9:
            return points, worst, i
        tilts: list[float] = []

        def valid_at(s: float, a: np.ndarray = a, d: np.ndarray = b - a) -> bool:
            q = a + d * s
            tilts.append(upright.tilt(q))
            return tilts[-1] <= upright.tolerance_rad and valid(q)

        if not segment_clear(valid_at, near, segment_samples(span, check_step)):
            return points, worst, i
        worst = max(worst, *tilts)
    return points, worst, None


def verified_path(path: np.ndarray, upright: UprightConstraint, valid: Valid, max_step: float,
                  check_step: float, rng: np.random.Generator, stop: Stop, max_repairs: int = 5,
                  repair_time_s: float = 2.0, near: Callable[[], bool] = lambda: False
                  ) -> tuple[FloatArray, float, int] | None:
    """The path densified to steps <= max_step [rad] (inserted points projected) with every
    check_step sample of every segment valid and within tol, and the samples next to those
    where ``near()`` (called right after ``valid``: e.g. the arm close to furniture) checked
    ``REFINE`` times finer. A failing segment (a graze between the planner's step checks) is
    repaired by a local CBiRRT checked every check_step / REFINE, between the points two
    before and after it, sampling within 0.3 rad of them (at most ``max_repairs`` times,
    ``repair_time_s`` each). Returns (points, max tilt [rad], repairs), or None."""
    fine = ConstrainedSteer(upright, valid, max_step, check_step / REFINE)
    for repairs in range(max_repairs + 1):
        checked = _densify(path, upright, valid, max_step, check_step, near)
        if checked is None:
            return None
        points, worst, bad = checked
        if bad is None:
            return points, worst, repairs
        i, j = max(0, bad - 2), min(len(points) - 1, bad + 3)
        lo = np.minimum(points[i], points[j]) - 0.3
        hi = np.maximum(points[i], points[j]) + 0.3
        deadline = time.perf_counter() + repair_time_s
        local = cbirrt(fine, points[i], points[j][None], rng,
                       lambda: stop() or time.perf_counter() > deadline,
                       sample=lambda r: upright.project(r.uniform(lo, hi)))
        if local is None:
            return None
        path = np.vstack([points[:i], local, points[j + 1:]])
    return None
