"""CBiRRT on the upright set of a held object (Berenson et al., ICRA 2009), paper Section III-C.

A bidirectional RRT whose extensions are sequences of short joint steps, each projected onto
the set (:meth:`.upright_constraint.UprightConstraint.project`, damped Gauss-Newton on the tilt
excess) and validity-checked: :class:`ConstrainedSteer` (the extension), :func:`cbirrt` (the
trees), :func:`shortcut` (constrained shortcuts), and :func:`verified_path`, which densifies and
checks a result and repairs grazes locally.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from pregrasp_planner.collision.dense_check import REFINE, segment_clear, segment_samples
from pregrasp_planner.planners.transport.upright_constraint import UprightConstraint, Valid

__all__ = ["ConstrainedSteer", "cbirrt", "shortcut", "verified_path"]

FloatArray = NDArray[np.float64]
Stop = Callable[[], bool]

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


def _densify(path: np.ndarray, upright: UprightConstraint, valid: Valid, max_step: float,
             check_step: float, near: Callable[[], bool], lift_rows: int = 1,
             lift_valid: Valid | None = None
             ) -> tuple[FloatArray, float, int | None, int] | None:
    """Output points <= max_step apart (inserted points projected), then every check_step
    sample of every segment checked, and ``REFINE`` times finer next to samples where
    ``near()`` (:func:`.dense_check.segment_clear`): within tol and valid, by ``lift_valid``
    on the segments between the first ``lift_rows`` rows of ``path`` (the lift), by ``valid``
    after. Returns (points, max tilt, index i of the first failing segment points[i] ->
    points[i + 1] or None, rows of points that are the lift), or None if an inserted point
    cannot be projected."""
    out = [path[0]]
    lift_points = 1
    for row, (a, b) in enumerate(zip(path[:-1], path[1:]), start=1):
        n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / max_step - 1e-9)))
        for k in range(1, n + 1):
            q = b if k == n else upright.project(a + (b - a) * (k / n))
            if q is None:
                return None
            out.append(q)
        if row < lift_rows:
            lift_points = len(out)
    points, worst = np.array(out), upright.tilt(path[0])
    for i, (a, b) in enumerate(zip(points[:-1], points[1:])):
        span = float(np.max(np.abs(b - a)))
        if span > max_step + 1e-9:
            return points, worst, i, lift_points
        tilts: list[float] = []
        rule = lift_valid if lift_valid is not None and i + 1 < lift_points else valid

        def valid_at(s: float, a: np.ndarray = a, d: np.ndarray = b - a,
                     rule: Valid = rule) -> bool:
            q = a + d * s
            tilts.append(upright.tilt(q))
            return tilts[-1] <= upright.tolerance_rad and rule(q)

        if not segment_clear(valid_at, near, segment_samples(span, check_step)):
            return points, worst, i, lift_points
        worst = max(worst, *tilts)
    return points, worst, None, lift_points


def verified_path(path: np.ndarray, upright: UprightConstraint, valid: Valid, max_step: float,
                  check_step: float, rng: np.random.Generator, stop: Stop, max_repairs: int = 5,
                  repair_time_s: float = 2.0, near: Callable[[], bool] = lambda: False,
                  lift_rows: int = 1, lift_valid: Valid | None = None
                  ) -> tuple[FloatArray, float, int, int] | None:
    """The path densified to steps <= max_step [rad] (inserted points projected) with every
    check_step sample of every segment valid and within tol, and the samples next to those
    where ``near()`` (called right after the validity test: e.g. the arm close to furniture)
    checked ``REFINE`` times finer. The segments between the first ``lift_rows`` rows (the
    lift off the support) are checked by ``lift_valid`` (None: ``valid``), the rest by
    ``valid``. A failing segment (a graze between the planner's step checks) is repaired by a
    local CBiRRT checked every check_step / REFINE, between the points two before and after
    it, sampling within 0.3 rad of them (at most ``max_repairs`` times, ``repair_time_s``
    each); the window stays on the failing segment's side of the lift's top, and is checked by
    that side's rule, so a repair never hands lift rows to the stricter rule nor carry rows to
    the laxer one. Returns (points, max tilt [rad], repairs, rows that are the lift), or None.
    """
    lift_rule = valid if lift_valid is None else lift_valid
    fine = ConstrainedSteer(upright, valid, max_step, check_step / REFINE)
    fine_lift = ConstrainedSteer(upright, lift_rule, max_step, check_step / REFINE)
    for repairs in range(max_repairs + 1):
        checked = _densify(path, upright, valid, max_step, check_step, near, lift_rows,
                           lift_rule)
        if checked is None:
            return None
        points, worst, bad, lift_rows = checked
        if bad is None:
            return points, worst, repairs, lift_rows
        top = lift_rows - 1  # the lift's top: the first carried point
        if bad < top:
            i, j, steer = max(0, bad - 2), min(top, bad + 3), fine_lift
        else:
            i, j, steer = max(top, bad - 2), min(len(points) - 1, bad + 3), fine
        lo = np.minimum(points[i], points[j]) - 0.3
        hi = np.maximum(points[i], points[j]) + 0.3
        deadline = time.perf_counter() + repair_time_s
        local = cbirrt(steer, points[i], points[j][None], rng,
                       lambda: stop() or time.perf_counter() > deadline,
                       sample=lambda r: upright.project(r.uniform(lo, hi)))
        if local is None:
            return None
        path = np.vstack([points[:i], local, points[j + 1:]])
        if bad < top:
            lift_rows += len(local) - (j - i + 1)
    return None
