"""Transition-state selection (paper Section IV-B/C).

Sample the object orientation theta at even intervals (a fixed grid, and the presented
orientation: `sample_thetas`); drop orientations where the object
collides with the world; at each remaining theta, sample grasps from every grasp region, solve
IK for each, keep the collision-free solutions and cost them with the payload metric c(q). The
summary score of an orientation is s(theta) = percentile(c(theta), t) / N(theta) (Eq. 4); the
target is theta_t = argmin s (Eq. 5) and the goal configurations q_t are those with cost at or
below that percentile.

Our addition (only when a destination is given): a configuration whose base joint must turn
more than ``carry_travel_slack_rad`` further than the orientation's best to reach the
destination (see :mod:`.carry_travel`) is not counted as feasible: it is grasp-able but the
transport from it is a long swing the upright planner rarely finds in time.

`select_transition` evaluates the orientations in batches and keeps what they yield on the
context (:mod:`.orientations`, :mod:`.cache`); `evaluate_orientation` is the same computation
for one orientation from scratch (``use_cache=False`` runs it at every orientation: the
reference of the tests and the benchmark's baseline). Config and result types are in
:mod:`.candidate`.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from wam_description.scene.geometry import same_angle, wrap_angle

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.polling import StopPoll
from pregrasp_planner.selection.candidate import (MIN_IK_FREE_STEP_RAD, MIN_THETA_STEP_DEG, STAGE,
                                                  Candidate, SelectionConfig, SelectionResult,
                                                  infeasible)
from pregrasp_planner.selection.carry_travel import (DestinationSolutions, destination_solutions,
                                                     j1_travel_rad)
from pregrasp_planner.selection.orientations import (cached_destination_solutions,
                                                     closable_solutions, evaluate_orientations,
                                                     free_grasps, no_configuration_reason)

__all__ = ["STAGE", "MIN_THETA_STEP_DEG", "MIN_IK_FREE_STEP_RAD", "SelectionConfig", "Candidate",
           "SelectionResult", "sample_thetas", "grasp_poses", "evaluate_orientation",
           "select_transition", "warm_selection_cache"]


def sample_thetas(theta_initial_rad: float, step_deg: float) -> np.ndarray:
    """Candidate orientations [rad]: theta_initial first (the presented orientation is always
    a candidate, which the direct fallback relies on), then a fixed grid, every ``step_deg``
    from 0 (wrapped into [-pi, pi)), in turning order from theta_initial, without a grid
    orientation at theta_initial itself (``same_angle``): 360 / step_deg candidates when
    theta_initial is on the grid, one more when it is not.

    The grid does not move with theta_initial, so every fetch shares its orientations and
    finds them evaluated in the selection cache (:mod:`.orientations`): a presentation costs
    its own orientation only. A grid anchored at theta_initial (as before) shared none between
    two presentations off each other's grid, and every such selection was cold (0.5-0.8 s).
    """
    n = max(1, int(round(360.0 / step_deg)))
    grid = wrap_angle(np.deg2rad(step_deg) * np.arange(n))
    grid = grid[np.argsort(np.mod(grid - theta_initial_rad, 2.0 * math.pi), kind="stable")]
    grid = grid[[not same_angle(float(g), theta_initial_rad) for g in grid]]
    return np.concatenate([[float(theta_initial_rad)], grid])


def grasp_poses(ctx: PlanningContext, object_name: str, theta_rad: float,
                grasps_per_region: int) -> np.ndarray:
    """World poses (k, 4, 4) of the grasp frame for every sampled grasp at orientation theta:
    per region, `grasps_per_region` poses spread over the roll about the handle axis."""
    obj = ctx.object(object_name, STAGE)
    poses = [region.grid((1, 1, 1, grasps_per_region, 1, 1))
             for region in obj.grasp_regions_world(theta_rad)]
    return np.concatenate(poses, axis=0)


def evaluate_orientation(ctx: PlanningContext, object_name: str, theta_rad: float,
                         config: SelectionConfig, counts: dict[str, int],
                         carry: DestinationSolutions | None = None,
                         poll: Callable[[], None] = lambda: None) -> Candidate:
    """Sample grasps, IK, collision filter and cost at one orientation (Section IV-B); with
    ``carry`` (per-grasp destination solutions) also the J1-travel filter. ``poll`` is called
    per grasp and per IK solution (a cancel check that raises: 1000 grasps per region take
    seconds per orientation)."""
    obj = ctx.object(object_name, STAGE)
    checker = ctx.checker
    if checker.object_collides(object_name, obj.T_world_object(theta_rad)):
        return infeasible(theta_rad, "object collides with the world at this orientation")
    poses = grasp_poses(ctx, object_name, theta_rad, config.grasps_per_region)
    free_poses = free_grasps(ctx, poses, poll)
    if not free_poses:
        return infeasible(theta_rad,
                          f"the hand collides with the world at all {len(poses)} grasps")
    solutions = ctx.ik.solve_batch(poses[free_poses], free_step_rad=config.ik_free_step_rad,
                                   poll=poll)
    counts["ik_calls"] = counts.get("ik_calls", 0) + len(free_poses)
    n_ik = sum(len(s) for s in solutions)
    counts["ik_solutions"] = counts.get("ik_solutions", 0) + n_ik
    if n_ik == 0:
        return infeasible(theta_rad,
                          f"no IK solution for any of {len(free_poses)} collision-free grasps")
    # The open hand clear of the object too: these are the reach's goals (planners.reach).
    kept, grasp_of, blocked = closable_solutions(
        ctx, object_name, obj.T_world_object(theta_rad),
        ((i, poses[i], sols) for i, sols in zip(free_poses, solutions)), poll)
    counts["collision_checks"] = counts.get("collision_checks", 0) + n_ik
    counts["hand_cannot_close"] = counts.get("hand_cannot_close", 0) + len(blocked)
    if not kept:
        return infeasible(theta_rad, no_configuration_reason(n_ik, blocked), n_ik)
    Q, grasp_of = np.array(kept), np.array(grasp_of)
    dropped = 0
    if carry is not None and math.isfinite(config.carry_travel_slack_rad):
        travel = j1_travel_rad(Q, grasp_of, carry)
        if np.isfinite(travel).any():  # else nothing to compare with: keep them all
            near = travel <= travel.min() + config.carry_travel_slack_rad
            dropped = int(np.sum(~near))
            Q, grasp_of = Q[near], grasp_of[near]
    counts["dropped_for_carry"] = counts.get("dropped_for_carry", 0) + dropped
    costs = ctx.payload.costs(Q)
    counts["cost_evaluations"] = counts.get("cost_evaluations", 0) + len(Q)
    finite = np.isfinite(costs)
    percentile_cost = float(np.percentile(costs[finite], config.percentile)) if finite.any() \
        else math.inf
    score = percentile_cost / len(Q)
    order = np.argsort(costs, kind="stable")
    return Candidate(theta_rad, Q[order], costs[order], grasp_of[order],
                     percentile_cost, score, "", n_ik, dropped)


def select_transition(ctx: PlanningContext, object_name: str, theta_initial_rad: float,
                      config: SelectionConfig | None = None, *,
                      destination: str | None = None,
                      progress: Callable[[float, str], None] | None = None,
                      should_stop: Callable[[], bool] | None = None,
                      use_cache: bool = True) -> SelectionResult:
    """Choose theta_t and q_t(theta_t) for grasping `object_name` (Section IV).

    Args:
        theta_initial_rad: the presented orientation theta_i [rad].
        destination: where the object will be carried ('' = the scene's default); enables
            the J1-travel filter (module docstring). None: the paper's selection.
        progress: called with (fraction 0..1, status text) after every orientation.
        should_stop: polled before every orientation, and every <= 50 ms between grasps and
            IK solutions; True raises `PlanningCanceled`.
        use_cache: evaluate the orientations in batches and keep what they yield in
            ``ctx.selection_cache`` (:mod:`.orientations`); False evaluates every orientation
            from scratch, one after the other, with `evaluate_orientation` (the reference the
            tests compare with and the benchmark's baseline). The result is the same.
    Raises:
        PlanningError: invalid input, or no orientation has a feasible configuration (the
            message lists the reason per orientation).
    """
    config = config or SelectionConfig()
    if not math.isfinite(theta_initial_rad):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"theta_initial_rad must be finite, got {theta_initial_rad}")
    obj = ctx.object(object_name, STAGE)
    start = time.perf_counter()
    thetas = (np.array([theta_initial_rad]) if config.method == "direct"
              else sample_thetas(theta_initial_rad, config.theta_step_deg))
    counts: dict[str, int] = {}
    carry = None
    poll = StopPoll(STAGE, should_stop)
    if destination is not None:
        ctx.destination(destination, STAGE)  # an unknown name fails before any work
        # Grasps are fixed in the object frame: their destination solutions hold for every theta.
        carry = (cached_destination_solutions(ctx, object_name, destination,
                                              config.grasps_per_region, poll) if use_cache else
                 destination_solutions(ctx, object_name, destination,
                                       grasp_poses(ctx, object_name, 0.0, config.grasps_per_region),
                                       0.0, poll=poll))
    try:
        if use_cache:
            candidates = evaluate_orientations(ctx, object_name, thetas, config, counts, carry,
                                               poll, should_stop, progress)
        else:
            candidates = _evaluate_one_by_one(ctx, object_name, thetas, config, counts, carry,
                                              poll, should_stop, progress)
    finally:
        # Leave the checker's world as the scene presents it.
        ctx.checker.set_object_pose(object_name, obj.T_world_object(theta_initial_rad))
    elapsed = time.perf_counter() - start
    feasible = [c for c in candidates if c.num_configurations > 0 and math.isfinite(c.score)]
    if not feasible:
        raise PlanningError(STAGE, _failure_code(candidates),
                            f"no feasible grasp configuration for {object_name!r} at any of "
                            f"{len(candidates)} orientations", _per_theta(candidates))
    best = min(feasible, key=lambda c: (c.score,
                                        abs(float(wrap_angle(c.theta_rad - theta_initial_rad)))))
    keep = best.costs <= best.percentile_cost
    return SelectionResult(theta_initial_rad, best.theta_rad, best.configurations[keep],
                           best.costs[keep], tuple(candidates), elapsed, counts)


def warm_selection_cache(ctx: PlanningContext, object_name: str,
                         config: SelectionConfig | None = None,
                         destination: str | None = None) -> SelectionResult:
    """Select once at ``object_name``'s presented orientation, so that the fixed orientation
    grid of ``config`` (and, with ``destination``, its IK solutions) is in
    ``ctx.selection_cache``: a later selection with the same config evaluates its own
    orientation only (5-30 ms instead of 0.5-0.8 s cold). Raises as `select_transition`."""
    return select_transition(ctx, object_name, ctx.object(object_name, STAGE).theta_initial_rad,
                             config, destination=destination)


def _evaluate_one_by_one(ctx: PlanningContext, object_name: str, thetas: np.ndarray,
                         config: SelectionConfig, counts: dict[str, int],
                         carry: DestinationSolutions | None, poll: Callable[[], None],
                         should_stop: Callable[[], bool] | None,
                         progress: Callable[[float, str], None] | None) -> list[Candidate]:
    """`evaluate_orientation` at every theta in order, from scratch (``use_cache=False``)."""
    candidates = []
    for i, theta in enumerate(thetas):
        if should_stop is not None and should_stop():  # every orientation, unthrottled
            raise PlanningCanceled(STAGE)
        candidates.append(evaluate_orientation(ctx, object_name, float(theta), config, counts,
                                               carry, poll))
        if progress is not None:
            c = candidates[-1]
            progress((i + 1) / len(thetas),
                     f"theta {math.degrees(theta):7.1f} deg: N = {c.num_configurations}")
    return candidates


def _per_theta(candidates: list[Candidate]) -> tuple[str, ...]:
    return tuple(f"theta {math.degrees(c.theta_rad):.1f} deg: {c.infeasible_reason or 'ok'}"
                 for c in candidates)


def _failure_code(candidates: list[Candidate]) -> ErrorCode:
    reasons = [c.infeasible_reason for c in candidates]
    if all(r.startswith("object collides") for r in reasons):
        return ErrorCode.NO_FEASIBLE_ORIENTATION
    if any("IK solutions collide" in r for r in reasons):
        return ErrorCode.ALL_IK_IN_COLLISION
    return ErrorCode.NO_IK_SOLUTION
