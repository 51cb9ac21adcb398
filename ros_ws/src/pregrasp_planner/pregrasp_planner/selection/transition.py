"""Transition-state selection (paper Section IV-B/C).

Sample the object orientation theta at even intervals; drop orientations where the object
collides with the world; at each remaining theta, sample grasps from every grasp region, solve
IK for each, keep the collision-free solutions and cost them with the payload metric c(q). The
summary score of an orientation is s(theta) = percentile(c(theta), t) / N(theta) (Eq. 4); the
target is theta_t = argmin s (Eq. 5) and the goal configurations q_t are those with cost at or
below that percentile.

Our addition (only when a destination is given): a configuration whose base joint must turn
more than ``carry_travel_slack_rad`` further than the orientation's best to reach the
destination (see :mod:`.carry_travel`) is not counted as feasible: it is grasp-able but the
transport from it is a long swing the upright planner rarely finds in time.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np

from wam_description.scene.geometry import wrap_angle

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.polling import StopPoll
from pregrasp_planner.selection.carry_travel import (DestinationSolutions, destination_solutions,
                                                     j1_travel_rad)

STAGE = "selection"
#: Least orientation step [deg] (3600 orientations): the step sizes the work, and 1e-9 asked
#: for terabytes.
MIN_THETA_STEP_DEG = 0.1
#: Least IK free-joint step [rad], as the rotation planner's.
MIN_IK_FREE_STEP_RAD = 0.01


@dataclass(frozen=True)
class SelectionConfig:
    """Settings of transition selection; defaults are the paper's (Section V-A).

    Attributes:
        theta_step_deg: orientation sampling step [deg]; 10 gives 36 orientations, the least
            allowed (0.1) 3600.
        grasps_per_region: grasps per grasp region, spread evenly over the rotation about the
            handle axis (the region's roll bounds), as in Section V-A; at most 1000.
        percentile: threshold percentile t in (0, 100].
        method: "pregrasp" samples every theta; "direct" evaluates only theta_i.
        ik_free_step_rad: step of the IK solver's free-joint (J3) sweep [rad], at least 0.01
            (~630 J3 values per pose; a smaller step only multiplies the work).
        carry_travel_slack_rad: with a destination, keep the configurations whose J1 travel
            to the destination is at most the orientation's least travel plus this [rad]
            (inf keeps all, the paper's selection).
    """

    theta_step_deg: float = 10.0
    grasps_per_region: int = 3
    percentile: float = 10.0
    method: Literal["pregrasp", "direct"] = "pregrasp"
    ik_free_step_rad: float = 0.1
    carry_travel_slack_rad: float = 1.0

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("theta_step_deg", in_range(self.theta_step_deg, MIN_THETA_STEP_DEG, 360.0),
             f"in [{MIN_THETA_STEP_DEG}, 360]"),
            ("grasps_per_region", is_int_in(self.grasps_per_region, 1, 1000),
             "an integer in [1, 1000]"),
            ("percentile", in_range(self.percentile, 0.0, 100.0, lo_open=True), "in (0, 100]"),
            ("method", self.method in ("pregrasp", "direct"), "'pregrasp' or 'direct'"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, MIN_IK_FREE_STEP_RAD, 1.0),
             f"in [{MIN_IK_FREE_STEP_RAD}, 1]"),
            ("carry_travel_slack_rad",
             in_range(self.carry_travel_slack_rad, 0.0, math.inf, allow_inf=True),
             ">= 0 (inf allowed)"),
        ])


@dataclass(frozen=True, eq=False)
class Candidate:
    """One sampled orientation.

    Attributes:
        theta_rad: object yaw about its pivot [rad].
        configurations: (N, 7) collision-free IK solutions over all grasps [rad].
        costs: (N,) payload cost c(q) of each [1/N].
        grasp_indices: (N,) which sampled grasp each configuration realises.
        percentile_cost: percentile(c, t) [1/N]; inf when N = 0.
        score: s = percentile_cost / N; inf when N = 0.
        infeasible_reason: why N = 0 ('' when feasible).
        ik_solutions: IK solutions found before collision filtering.
        dropped_for_carry: collision-free configurations left out for their J1 travel to the
            destination (0 without a destination).
    """

    theta_rad: float
    configurations: np.ndarray
    costs: np.ndarray
    grasp_indices: np.ndarray
    percentile_cost: float
    score: float
    infeasible_reason: str = ""
    ik_solutions: int = 0
    dropped_for_carry: int = 0

    @property
    def num_configurations(self) -> int:
        return int(self.configurations.shape[0])


@dataclass(frozen=True, eq=False)
class SelectionResult:
    """Outcome of a selection.

    Attributes:
        theta_initial_rad, theta_target_rad: presented and selected orientation [rad].
        target_configurations: q_t(theta_t), (m, 7) [rad], sorted by cost.
        target_costs: (m,) [1/N].
        candidates: every sampled orientation, in sampling order.
        planning_time_s: wall clock [s].
        counts: work done ('ik_calls', 'ik_solutions', 'collision_checks', 'cost_evaluations').
    """

    theta_initial_rad: float
    theta_target_rad: float
    target_configurations: np.ndarray
    target_costs: np.ndarray
    candidates: tuple[Candidate, ...]
    planning_time_s: float
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def target(self) -> Candidate:
        return min(self.candidates, key=lambda c: c.score)


def sample_thetas(theta_initial_rad: float, step_deg: float) -> np.ndarray:
    """Orientations [rad] at even intervals over a full turn, starting at theta_initial (so
    the presented orientation is always one of the candidates, which the direct fallback
    relies on)."""
    n = max(1, int(round(360.0 / step_deg)))
    thetas = theta_initial_rad + np.deg2rad(step_deg) * np.arange(n)
    thetas[1:] = wrap_angle(thetas[1:])  # [-pi, pi), theta_i kept exact
    return thetas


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
    empty = np.zeros((0, 7))

    def infeasible(reason: str, ik_solutions: int = 0) -> Candidate:
        return Candidate(theta_rad, empty, np.zeros(0), np.zeros(0, dtype=int), math.inf,
                         math.inf, reason, ik_solutions)

    if checker.object_collides(object_name, obj.T_world_object(theta_rad)):
        return infeasible("object collides with the world at this orientation")
    poses = grasp_poses(ctx, object_name, theta_rad, config.grasps_per_region)
    free_poses = _free_grasps(ctx, object_name, poses, poll)
    if not free_poses:
        return infeasible(f"the hand collides with the world at all {len(poses)} grasps")
    solutions = ctx.ik.solve_batch(poses[free_poses], free_step_rad=config.ik_free_step_rad,
                                   poll=poll)
    counts["ik_calls"] = counts.get("ik_calls", 0) + len(free_poses)
    n_ik = sum(len(s) for s in solutions)
    counts["ik_solutions"] = counts.get("ik_solutions", 0) + n_ik
    if n_ik == 0:
        return infeasible(f"no IK solution for any of {len(free_poses)} collision-free grasps")
    kept, grasp_of = _collision_free(ctx, object_name, free_poses, solutions, poll)
    counts["collision_checks"] = counts.get("collision_checks", 0) + n_ik
    if not kept:
        return infeasible(f"all {n_ik} IK solutions collide", n_ik)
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


def _free_grasps(ctx: PlanningContext, object_name: str, poses: np.ndarray,
                 poll: Callable[[], None]) -> list[int]:
    """Indices of the grasp poses (k, 4, 4) where the hand alone is collision-free (the
    object too: the caller placed it at this orientation)."""
    free = []
    for i, T in enumerate(poses):
        poll()
        if not ctx.checker.hand_collides(T):
            free.append(i)
    return free


def _collision_free(ctx: PlanningContext, object_name: str, grasp_indices: list[int],
                    solutions: list[np.ndarray], poll: Callable[[], None]
                    ) -> tuple[list[np.ndarray], list[int]]:
    """The collision-free IK solutions (the open hand clear of the object too: these are the
    reach's goals, see planners.reach.planner) and their grasp index, in grasp order."""
    kept, grasp_of = [], []
    for grasp_index, sols in zip(grasp_indices, solutions):
        for q in sols:
            poll()
            if ctx.checker.is_valid(q):
                kept.append(q)
                grasp_of.append(grasp_index)
    return kept, grasp_of


def select_transition(ctx: PlanningContext, object_name: str, theta_initial_rad: float,
                      config: SelectionConfig | None = None, *,
                      destination: str | None = None,
                      progress: Callable[[float, str], None] | None = None,
                      should_stop: Callable[[], bool] | None = None) -> SelectionResult:
    """Choose theta_t and q_t(theta_t) for grasping `object_name` (Section IV).

    Args:
        theta_initial_rad: the presented orientation theta_i [rad].
        destination: where the object will be carried ('' = the scene's default); enables
            the J1-travel filter (module docstring). None: the paper's selection.
        progress: called with (fraction 0..1, status text) after every orientation.
        should_stop: polled before every orientation, and every <= 50 ms between grasps and
            IK solutions; True raises `PlanningCanceled`.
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
    candidates = []
    carry = None
    poll = StopPoll(STAGE, should_stop)
    if destination is not None:
        ctx.destination(destination, STAGE)  # an unknown name fails before any work
        carry = destination_solutions(ctx, object_name, destination,
                                      grasp_poses(ctx, object_name, 0.0, config.grasps_per_region),
                                      0.0, poll=poll)
    try:
        for i, theta in enumerate(thetas):
            if should_stop is not None and should_stop():  # every orientation, unthrottled
                raise PlanningCanceled(STAGE)
            candidates.append(evaluate_orientation(ctx, object_name, float(theta), config, counts,
                                                   carry, poll))
            if progress is not None:
                c = candidates[-1]
                progress((i + 1) / len(thetas),
                         f"theta {math.degrees(theta):7.1f} deg: N = {c.num_configurations}")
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
