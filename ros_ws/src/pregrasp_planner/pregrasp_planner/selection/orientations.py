"""Selection's evaluation of many orientations at once, with the context's cache.

The same computation as :func:`.transition.evaluate_orientation`, one orientation after the
other in sampling order, reorganised for speed (profile of issue 15: the per-orientation IK
calls, the grasp-frame grids and the destination's J1-travel loop cost as much as the
collision checks):

- the grasp frames' displacement grids are built once per object and grasp count and moved to
  each orientation with the same matrix products :meth:`TaskSpaceRegion.grid` does, so the poses
  are bit-identical;
- the collision-free grasps of consecutive orientations are solved in one IK batch of at least
  :data:`BATCH_POSES` poses (the solver vectorises 32 poses per chunk; its solutions of a pose do
  not depend on the batch it is in);
- what one orientation yields before the destination and the percentile enter (the
  collision-free configurations, their grasps, their costs once computed) is kept in
  ``ctx.selection_cache`` (:mod:`.cache`, which lists what the key holds), so an orientation
  asked for again is not evaluated again.

Infeasible orientations, counts, cancel checks and progress reports are those of the
one-at-a-time loop, except that ``counts`` says the work done: a cached orientation adds to
``cached_orientations`` instead of the IK and collision counts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Hashable, Iterable

import numpy as np

from wam_description.scene.geometry import displacement_pose, tsr_grid_displacements

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import PlanningCanceled
from pregrasp_planner.selection.carry_travel import (DestinationSolutions, destination_solutions,
                                                     j1_travel_rad)
from pregrasp_planner.selection.candidate import STAGE, Candidate, SelectionConfig, infeasible

__all__ = ["BATCH_POSES", "OrientationEvaluation", "cached_destination_solutions",
           "closable_solutions", "evaluate_orientations", "free_grasps", "grasp_poses_fast",
           "no_configuration_reason", "world_key"]

#: Collision-free grasp poses gathered over consecutive orientations before one IK batch: two
#: of the solver's 32-pose chunks (fewer leave chunks part-empty; more delay the progress
#: reports for nothing).
BATCH_POSES = 64
#: The destination grid and IK step of :func:`.carry_travel.destination_solutions` (its
#: defaults, named here because they are part of the cache key).
DESTINATION_SAMPLES_PER_AXIS = 3
DESTINATION_IK_STEP_RAD = 0.2


@dataclass(frozen=True, eq=False)
class OrientationEvaluation:
    """One orientation's outcome before the J1-travel filter and the percentile (cached).

    Attributes:
        theta_rad: object yaw [rad].
        reason: why no configuration is collision-free ('' if some are).
        ik_solutions: IK solutions before collision filtering.
        configurations: (n, 7) collision-free IK solutions in grasp order [rad], read-only.
        grasp_indices: (n,) sampled grasp of each, read-only.
        costs: (n,) c(q) [1/N], valid where ``costed`` (filled on first use: the J1-travel
            filter decides which rows are costed).
        costed: (n,) which costs are computed.
    """

    theta_rad: float
    reason: str
    ik_solutions: int
    configurations: np.ndarray
    grasp_indices: np.ndarray
    costs: np.ndarray
    costed: np.ndarray

    @property
    def nbytes(self) -> int:
        """Memory held [bytes] (the cache's budget counts it)."""
        return int(self.configurations.nbytes + self.grasp_indices.nbytes + self.costs.nbytes
                   + self.costed.nbytes) + 1000  # + the objects, the key, the LRU node

    @classmethod
    def empty(cls, theta_rad: float, reason: str, ik_solutions: int = 0
              ) -> "OrientationEvaluation":
        return cls.of(theta_rad, np.zeros((0, 7)), np.zeros(0, dtype=int), reason, ik_solutions)

    @classmethod
    def of(cls, theta_rad: float, Q: np.ndarray, grasp_of: np.ndarray, reason: str,
           ik_solutions: int) -> "OrientationEvaluation":
        Q, grasp_of = np.array(Q, dtype=float), np.array(grasp_of, dtype=int)
        Q.setflags(write=False)
        grasp_of.setflags(write=False)
        return cls(theta_rad, reason, ik_solutions, Q, grasp_of, np.zeros(len(Q)),
                   np.zeros(len(Q), dtype=bool))


def world_key(ctx: PlanningContext, object_name: str) -> Hashable:
    """The mutable state an orientation's evaluation reads besides the orientation: the
    checker's hand preshape, the other objects' poses in the checker (the selected object is
    moved to every orientation), the IK tolerances and the payload configuration."""
    checker = ctx.checker
    shape = checker.hand_preshape
    shape_key = shape if isinstance(shape, str) else tuple(sorted(shape.items()))
    # CollisionChecker has no public getter of the object poses; _object_poses is where
    # set_object_pose records them (tests/unit/pregrasp_planner/test_selection_cache.py
    # moves an object and checks that the cache misses).
    others = tuple((name, np.asarray(T, dtype=float).tobytes())
                   for name, T in sorted(checker._object_poses.items()) if name != object_name)
    ik = ctx.ik
    return (shape_key, others, (ik.tol_pos_m, ik.tol_rot_rad, ik.newton_iters),
            repr(ctx.payload.config))  # repr: the bits of its floats, as for theta


def _grasp_frames(ctx: PlanningContext, object_name: str, grasps_per_region: int
                  ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]:
    """Per grasp region, (T_object_w, T(d) (k, 4, 4), Tw_e): the region's frames and its
    displacement grid, which do not depend on the orientation (cached)."""
    obj = ctx.object(object_name, STAGE)

    def make() -> tuple[tuple, int]:
        counts = (1, 1, 1, grasps_per_region, 1, 1)
        frames = tuple((r.T0_w, displacement_pose(tsr_grid_displacements(r.bounds, counts)),
                        r.Tw_e) for r in obj.grasp_regions)
        return frames, sum(D.nbytes for _, D, _ in frames)

    return ctx.selection_cache.get_or_make(("grasp_frames", object_name, grasps_per_region), make)


def grasp_poses_fast(ctx: PlanningContext, object_name: str, theta_rad: float,
                     grasps_per_region: int) -> np.ndarray:
    """:func:`.transition.grasp_poses` (k, 4, 4) from the cached displacement grids: the
    products of ``grasp_regions_world(theta)[r].grid(...)`` in the same order
    ((T_world_object @ T_object_w) @ T(d)) @ Tw_e, so the same bits."""
    T = ctx.object(object_name, STAGE).T_world_object(theta_rad)
    return np.concatenate([(T @ T0_w) @ D @ Tw_e
                           for T0_w, D, Tw_e in _grasp_frames(ctx, object_name, grasps_per_region)],
                          axis=0)


def cached_destination_solutions(ctx: PlanningContext, object_name: str, destination: str,
                                 grasps_per_region: int, poll: Callable[[], None]
                                 ) -> DestinationSolutions:
    """:func:`.carry_travel.destination_solutions` of the grasp set (computed at theta = 0:
    grasps are fixed in the object frame), made once per object, destination and grasp count."""
    dest = ctx.destination(destination, STAGE)
    ik = ctx.ik
    key = ("destination", object_name, dest.name, grasps_per_region,
           (ik.tol_pos_m, ik.tol_rot_rad, ik.newton_iters))

    def make() -> tuple[DestinationSolutions, int]:
        grasps = grasp_poses_fast(ctx, object_name, 0.0, grasps_per_region)
        sols = destination_solutions(
            ctx, object_name, destination, grasps, 0.0,
            samples_per_axis=DESTINATION_SAMPLES_PER_AXIS,
            ik_free_step_rad=DESTINATION_IK_STEP_RAD, poll=poll)
        return sols, sum(Q.nbytes for Q in sols.configurations)

    return ctx.selection_cache.get_or_make(key, make)


@dataclass
class _Pending:
    """An orientation whose collision-free grasps wait for the block's IK batch."""

    theta_rad: float
    key: Hashable
    poses: np.ndarray       # (k, 4, 4) the collision-free grasp poses
    grasp_indices: list[int]
    evaluation: OrientationEvaluation | None = None  # set by _solve_and_check


def evaluate_orientations(ctx: PlanningContext, object_name: str, thetas: np.ndarray,
                          config: SelectionConfig, counts: dict[str, int],
                          carry: DestinationSolutions | None, poll: Callable[[], None],
                          should_stop: Callable[[], bool] | None = None,
                          progress: Callable[[float, str], None] | None = None
                          ) -> list[Candidate]:
    """The candidates of ``thetas`` [rad], in order, as ``evaluate_orientation`` gives them
    one by one. ``should_stop`` is called before every orientation and before every progress
    report (True raises `PlanningCanceled`); ``poll`` per grasp, IK chunk and IK solution;
    ``progress(fraction, text)`` after every orientation."""
    obj = ctx.object(object_name, STAGE)
    checker, cache = ctx.checker, ctx.selection_cache
    world = world_key(ctx, object_name)
    candidates: list[Candidate] = []
    block: list[_Pending | OrientationEvaluation] = []

    def flush() -> None:
        _solve_and_check(ctx, object_name, [p for p in block if isinstance(p, _Pending)],
                         config, counts, poll)
        for item in block:
            ev = item.evaluation if isinstance(item, _Pending) else item
            _stop(should_stop)
            candidates.append(_candidate(ctx, ev, config, counts, carry))
            if progress is not None:
                c = candidates[-1]
                progress(len(candidates) / len(thetas),
                         f"theta {math.degrees(c.theta_rad):7.1f} deg: N = {c.num_configurations}")
        block.clear()

    pending_poses = 0
    for theta in (float(t) for t in thetas):
        _stop(should_stop)  # every orientation, unthrottled, as the one-at-a-time loop
        # theta by its bits: -0.0 == 0.0 as floats, but atan2 in the IK tells them apart.
        key = ("orientation", object_name, theta.hex(), config.grasps_per_region,
               config.ik_free_step_rad, world)
        ev = cache.get(key)
        if ev is not None:
            counts["cached_orientations"] = counts.get("cached_orientations", 0) + 1
            block.append(ev)
        elif checker.object_collides(object_name, obj.T_world_object(theta)):
            ev = OrientationEvaluation.empty(
                theta, "object collides with the world at this orientation")
            block.append(cache.put(key, ev, ev.nbytes))
        else:
            poses = grasp_poses_fast(ctx, object_name, theta, config.grasps_per_region)
            free = free_grasps(ctx, poses, poll)
            if not free:
                ev = OrientationEvaluation.empty(
                    theta, f"the hand collides with the world at all {len(poses)} grasps")
                block.append(cache.put(key, ev, ev.nbytes))
            else:
                block.append(_Pending(theta, key, poses[free], free))
                pending_poses += len(free)
        if pending_poses >= BATCH_POSES or not any(isinstance(b, _Pending) for b in block):
            flush()
            pending_poses = 0
    if block:
        flush()
    return candidates


def _stop(should_stop: Callable[[], bool] | None) -> None:
    if should_stop is not None and should_stop():
        raise PlanningCanceled(STAGE)


def no_configuration_reason(n_ik: int, blocked: list[str]) -> str:
    """Why an orientation with ``n_ik`` IK solutions kept none: the closing hand (``blocked``:
    what each grasp whose solutions were free would hit) or collisions."""
    if blocked:
        return (f"the hand cannot close without touching the world at the {len(blocked)} "
                f"grasp(s) with collision-free solutions ({blocked[0]})")
    return f"all {n_ik} IK solutions collide"


def closable_solutions(ctx: PlanningContext, object_name: str, T_world_object: np.ndarray,
                       grasps: Iterable[tuple[int, np.ndarray, np.ndarray]],
                       poll: Callable[[], None]) -> tuple[list[np.ndarray], list[int], list[str]]:
    """Of ``grasps`` (grasp index, grasp pose 4x4, its IK solutions (k, 7)), the collision-free
    solutions (the checker's object already at ``T_world_object``) of the grasps where the
    fingers can close on the object without touching the world (issue 13 item 2), their grasp
    index, in grasp order, and what the closing hand hit at the grasps with free solutions
    that it could not close at. Both selection paths (batched and one orientation at a time)."""
    kept: list[np.ndarray] = []
    grasp_of: list[int] = []
    blocked: list[str] = []
    for grasp_index, T_grasp, grasp_sols in grasps:
        free = []
        for q in grasp_sols:
            poll()
            if ctx.checker.is_valid(q):
                free.append(q)
        why = ctx.finger_closure.close(T_grasp, object_name, T_world_object).blocked_by \
            if free else ""
        if why:
            blocked.append(why)
            continue
        kept += free
        grasp_of += [grasp_index] * len(free)
    return kept, grasp_of, blocked


def free_grasps(ctx: PlanningContext, poses: np.ndarray, poll: Callable[[], None]) -> list[int]:
    """Indices of the grasp poses (k, 4, 4) where the hand alone is collision-free (the object
    too: the caller placed it at this orientation)."""
    free = []
    for i, T in enumerate(poses):
        poll()
        if not ctx.checker.hand_collides(T):
            free.append(i)
    return free


def _solve_and_check(ctx: PlanningContext, object_name: str, pending: list[_Pending],
                     config: SelectionConfig, counts: dict[str, int],
                     poll: Callable[[], None]) -> None:
    """IK of every pending orientation's grasps in one batch, then, with the object at each
    orientation, the collision check of every solution; the evaluations go onto the items and
    into the cache."""
    if not pending:
        return
    obj = ctx.object(object_name, STAGE)
    solutions = ctx.ik.solve_batch(np.concatenate([p.poses for p in pending]),
                                   free_step_rad=config.ik_free_step_rad, poll=poll)
    start = 0
    for p in pending:
        sols, start = solutions[start:start + len(p.grasp_indices)], start + len(p.grasp_indices)
        counts["ik_calls"] = counts.get("ik_calls", 0) + len(p.grasp_indices)
        n_ik = sum(len(s) for s in sols)
        counts["ik_solutions"] = counts.get("ik_solutions", 0) + n_ik
        if n_ik == 0:
            ev = OrientationEvaluation.empty(p.theta_rad, f"no IK solution for any of "
                                             f"{len(p.grasp_indices)} collision-free grasps")
        else:
            T_world_object = obj.T_world_object(p.theta_rad)
            ctx.checker.set_object_pose(object_name, T_world_object)
            kept, grasp_of, blocked = closable_solutions(
                ctx, object_name, T_world_object, zip(p.grasp_indices, p.poses, sols), poll)
            counts["collision_checks"] = counts.get("collision_checks", 0) + n_ik
            counts["hand_cannot_close"] = counts.get("hand_cannot_close", 0) + len(blocked)
            ev = (OrientationEvaluation.of(p.theta_rad, kept, grasp_of, "", n_ik) if kept else
                  OrientationEvaluation.empty(p.theta_rad, no_configuration_reason(n_ik, blocked),
                                              n_ik))
        p.evaluation = ev
        ctx.selection_cache.put(p.key, ev, ev.nbytes)


def _candidate(ctx: PlanningContext, ev: OrientationEvaluation, config: SelectionConfig,
               counts: dict[str, int], carry: DestinationSolutions | None) -> Candidate:
    """The candidate of one evaluated orientation: the J1-travel filter (with ``carry``), the
    costs of the kept configurations (computed once, then cached on ``ev``), the percentile
    and the score, as ``evaluate_orientation`` computes them."""
    if ev.reason:
        return infeasible(ev.theta_rad, ev.reason, ev.ik_solutions)
    rows = np.arange(len(ev.configurations))
    dropped = 0
    if carry is not None and math.isfinite(config.carry_travel_slack_rad):
        travel = j1_travel_rad(ev.configurations, ev.grasp_indices, carry)
        if np.isfinite(travel).any():  # else nothing to compare with: keep them all
            near = travel <= travel.min() + config.carry_travel_slack_rad
            dropped = int(np.sum(~near))
            rows = rows[near]
    counts["dropped_for_carry"] = counts.get("dropped_for_carry", 0) + dropped
    missing = rows[~ev.costed[rows]]
    if len(missing):
        ev.costs[missing] = ctx.payload.costs(ev.configurations[missing])
        ev.costed[missing] = True
    counts["cost_evaluations"] = counts.get("cost_evaluations", 0) + len(missing)
    Q, grasp_of, costs = ev.configurations[rows], ev.grasp_indices[rows], ev.costs[rows]
    finite = np.isfinite(costs)
    percentile_cost = float(np.percentile(costs[finite], config.percentile)) if finite.any() \
        else math.inf
    score = percentile_cost / len(Q)
    order = np.argsort(costs, kind="stable")
    return Candidate(ev.theta_rad, Q[order], costs[order], grasp_of[order], percentile_cost,
                     score, "", ev.ik_solutions, dropped)
