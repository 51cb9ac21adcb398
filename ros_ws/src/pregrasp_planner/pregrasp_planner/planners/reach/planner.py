"""Grasp acquisition: the free-space reach to a grasp (paper Section III-B).

A bidirectional RRT (OMPL ``RRTConnect``) from the current joints to MANY goal configurations
at once (``ob.GoalStates``): the planner grows a tree from the start and one from the goals and
stops as soon as the trees meet at any goal. Two kinds of goals:

- configuration goals: the q_t(theta_t) of transition selection (Section IV-C), given by the
  caller; the result names which one was reached;
- a grasp region (the direct-grasp baseline of Section V-A: no pre-planning, no cost
  filtering): grasp poses are sampled in the object's grasp TSRs at the object's orientation,
  solved by IK and collision-filtered. OMPL's ``GoalLazySamples`` would sample them in a
  background thread while the RRT runs, which makes the goal set (and so the path) depend on
  thread timing; instead a fixed budget of ``region_goal_samples`` poses is sampled up front
  from the seeded generator, so one seed gives one path.

During the reach the hand is in its 'open' preshape (configurable) and the object sits at
``object_theta_rad``; nothing may touch anything, the object being grasped included: the
open hand at a grasp pose is clear of the handle (the fingers touch it only when they close,
after the reach), so a path that passes through the handle is as wrong as one through the
table (issue 13: finger links went 15-32 mm into free handles when the hand was exempt).
After simplification, the path is checked again every ``verify_step_rad``; a segment that
fails (it grazed an obstacle between two motion-check samples) is re-planned locally with
denser motion checks.

Goals across the shoulder (the other sign of J2 than the start) are left out when the shoulder
cannot cross J2 = 0 in this world (:mod:`.shoulder`): no planner could reach them.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import geometric as og

from wam_description.scene import ObjectModel

from pregrasp_planner.collision.dense_check import REFINE, segment_clear, segment_samples
from pregrasp_planner.collision.finger_closure import GraspClosure
from pregrasp_planner.config_checks import finite_vector
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.kinematics.branches import SHOULDER_JOINT
from pregrasp_planner.kinematics.forward import GraspFrameFK
from pregrasp_planner.planners import ompl_adapter as op
from pregrasp_planner.planners.reach.config import STAGE, ReachConfig
from pregrasp_planner.planners.reach.goals import (checked_goal_array, collision_text,
                                                   configuration_goals, out_of_limits,
                                                   sample_region_goals, without_grasps_of)
from pregrasp_planner.planners.reach.shoulder import across_shoulder, shoulder_can_cross
from pregrasp_planner.polling import StopPoll
from pregrasp_planner.trajectory import resample

__all__ = ["ReachResult", "plan_reach"]

_MAX_REPAIRS = 4  # local re-plans of grazing segments before giving up
FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]


@dataclass(frozen=True, eq=False)
class ReachResult:
    """A collision-free reach.

    Attributes:
        path: (n, 7) waypoints [rad], n >= 2; ``path[0]`` is the start, ``path[-1]`` the goal,
            both exactly.
        goal_index: row of the caller's ``goals`` that was reached; -1 for a region goal.
        q_goal: (7,) the reached goal configuration [rad].
        planning_time_s: wall clock of the whole query [s].
        counts: work done ('goals', 'validity_checks', 'ik_solutions', 'repairs', ...).
        grasp_closure: where the fingers stop when the hand closes at ``q_goal`` (the grasp's
            hand shape, which the grasp executes and the transport holds); None for a reach
            that does not end in a grasp (the hand not 'open': the caging approach).
    """

    path: FloatArray
    goal_index: int
    q_goal: FloatArray
    planning_time_s: float
    counts: dict[str, int] = field(default_factory=dict)
    grasp_closure: GraspClosure | None = None


def _check(progress: Progress | None, should_stop: Callable[[], bool] | None,
           fraction: float, text: str) -> None:
    if should_stop is not None and should_stop():
        raise PlanningCanceled(STAGE)
    if progress is not None:
        progress(fraction, text)


def _first_bad_segment(is_valid: Callable[[FloatArray], bool], near: Callable[[], bool],
                       path: FloatArray, step: float, first: int = 0,
                       poll: Callable[[], None] = lambda: None) -> int:
    """Index i >= first of the first segment path[i] -> path[i + 1] with an invalid
    configuration when sampled every ``step`` [rad] (and finer where it skims furniture,
    :func:`.dense_check.segment_clear`); -1 if none. ``poll`` (a cancel check that raises)
    is called per segment."""
    for i in range(first, len(path) - 1):
        poll()
        a, d = path[i], path[i + 1] - path[i]
        n = segment_samples(float(np.linalg.norm(d)), step)
        if not segment_clear(lambda s: is_valid(a + s * d), near, n):
            return i
    return -1


def _verify_and_repair(ctx: PlanningContext, Q: FloatArray, is_valid: Callable[[FloatArray], bool],
                       near: Callable[[], bool],
                       config: ReachConfig, seed: int, deadline: float,
                       should_stop: Callable[[], bool] | None,
                       counts: dict[str, int]) -> FloatArray:
    """Check the path every ``verify_step_rad``, and ``REFINE`` times finer where it skims
    furniture (:mod:`.dense_check`). Motion checks sample every ~0.05 rad, so a straight
    shortcut can graze an obstacle between two samples (seen: a fingertip 8 mrad deep into a
    table top); such a segment is re-planned locally, between its two valid end points, with
    motion checks denser than the finest verification, and spliced in."""
    extent = float(np.linalg.norm(ctx.wam.q_upper - ctx.wam.q_lower))  # OMPL's, for the WAM
    # Cancel only: a found path is verified even past the deadline, as it always was.
    poll = StopPoll(STAGE, should_stop)
    i = 0
    for attempt in range(_MAX_REPAIRS + 1):
        i = _first_bad_segment(is_valid, near, Q, config.verify_step_rad, i,  # earlier passed
                               poll)
        if i < 0:
            return Q
        if attempt == _MAX_REPAIRS:
            break
        counts["repairs"] = counts.get("repairs", 0) + 1
        # Motion checks finer than the refined verification step (and finer again at every
        # further repair), else the local planner may return the same grazing segment; short
        # extensions keep the local trees near the segment (the detour is small).
        length = float(np.linalg.norm(Q[i + 1] - Q[i]))
        step = config.verify_step_rad / REFINE / 2.0 ** attempt
        local = _rrt(ctx, Q[i], Q[i + 1][None], is_valid, config, step / extent,
                     seed + attempt + 1, deadline, should_stop, None, counts,
                     range_rad=float(np.clip(length / 4.0, 0.02, config.range_rad)))
        local[0], local[-1] = Q[i], Q[i + 1]
        Q = np.concatenate([Q[:i], local, Q[i + 2:]])
    raise PlanningError(STAGE, ErrorCode.PLANNING_FAILED,
                        f"the path still collides between motion-check steps after "
                        f"{_MAX_REPAIRS} local repairs (segment {i} of {len(Q) - 1})")


def _rrt(ctx: PlanningContext, q_start: FloatArray, goals: FloatArray,
         is_valid: Callable[[FloatArray], bool], config: ReachConfig, resolution: float,
         seed: int, deadline: float, should_stop: Callable[[], bool] | None,
         progress: Progress | None, counts: dict[str, int],
         range_rad: float | None = None) -> FloatArray:
    """One seeded RRTConnect query plus simplification; the (n, 7) path."""
    space = op.joint_space(ctx.wam.q_lower, ctx.wam.q_upper)
    ss, validity = op.simple_setup(space, is_valid, resolution=resolution, seed=seed)
    si = ss.getSpaceInformation()
    ss.setStartState(op.to_state(space, q_start))
    ss.setGoal(op.goal_states(si, space, goals))
    ss.setPlanner(op.rrt_connect(si, range_rad or config.range_rad))
    try:
        outcome = op.solve(ss, deadline - time.perf_counter(), should_stop, validity)
        _finish_rrt(ss, validity, outcome, goals, config, deadline, should_stop, progress)
    finally:  # planning and simplification checks, also of a failed query
        counts["validity_checks"] = counts.get("validity_checks", 0) + validity.calls
    return op.path_to_array(ss.getSolutionPath(), 7)


def _finish_rrt(ss: og.SimpleSetup, validity: op.ValidityAdapter, outcome: op.SolveOutcome,
                goals: FloatArray, config: ReachConfig, deadline: float,
                should_stop: Callable[[], bool] | None, progress: Progress | None) -> None:
    """Typed errors for a failed solve; simplification of a successful one."""
    if outcome.canceled:
        raise PlanningCanceled(STAGE)
    if not outcome.exact:
        if outcome.timed_out:
            raise PlanningError(STAGE, ErrorCode.TIMEOUT,
                                f"no path to any of {len(goals)} goals within the time limit "
                                f"({config.time_limit_s:.1f} s; RRTConnect ran "
                                f"{outcome.elapsed_s:.1f} s, {outcome.validity_checks} checks)")
        raise PlanningError(STAGE, ErrorCode.PLANNING_FAILED,
                            f"RRTConnect found no path to any of {len(goals)} goals "
                            f"({outcome.status}, {outcome.elapsed_s:.1f} s)")
    if config.simplify:
        _check(progress, should_stop, 0.8, "simplifying the path")
        op.simplify(ss, max(deadline - time.perf_counter(), 0.5), should_stop, validity)
        if should_stop is not None and should_stop():
            raise PlanningCanceled(STAGE)


def _checked_start(ctx: PlanningContext, q_start: ArrayLike, goals: ArrayLike | None,
                   object_name: str, object_theta_rad: float, to_grasp_region: bool,
                   config: ReachConfig) -> tuple[FloatArray, float, ObjectModel]:
    """(q_start clipped onto the limits, the object's yaw [rad], the object); typed errors for
    malformed input and a start outside the limits."""
    q_start = finite_vector(q_start, "q_start", 7, STAGE)
    theta = finite_vector(object_theta_rad, "object_theta_rad", 1, STAGE)[0]
    if (goals is None) == (not to_grasp_region):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            "give either goal configurations or to_grasp_region=True (not both)")
    if goals is not None:
        checked_goal_array(goals)  # shape, count and finiteness before any work
    obj = ctx.object(object_name, STAGE)
    reason = out_of_limits(ctx, q_start, config.limit_tolerance_rad)
    if reason:
        raise PlanningError(STAGE, ErrorCode.START_OUT_OF_LIMITS, f"start {reason}")
    return np.clip(q_start, ctx.wam.q_lower, ctx.wam.q_upper), theta, obj


def _plan_path(ctx: PlanningContext, q_start: FloatArray, goals: ArrayLike | None,
               object_name: str, theta: float, to_grasp_region: bool, config: ReachConfig,
               seed: int, deadline: float, should_stop: Callable[[], bool] | None,
               progress: Progress | None, counts: dict[str, int],
               avoid_q: FloatArray) -> tuple[FloatArray, int]:
    """The verified path (n, 7) and the goal row it ends at (-1 for a region goal), with the
    checker already in the reach's preshape and the object at ``theta``."""
    checker = ctx.checker

    def is_valid(q: FloatArray) -> bool:
        return checker.is_valid(q)

    if not is_valid(q_start):
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the start configuration is in collision: "
                            f"{collision_text(ctx, q_start, object_name)}")
    _check(progress, should_stop, 0.0, "preparing goals")
    rng = np.random.default_rng(int(seed) % 2**64)  # any int, as for OMPL
    # Goal preparation counts against the time limit (it can take seconds) and is cancelable.
    poll = StopPoll(STAGE, should_stop, deadline, "goal preparation")
    if to_grasp_region:
        G = sample_region_goals(ctx, object_name, theta, config, rng, counts, poll)
        rows = np.full(len(G), -1)
    else:
        G, rows = configuration_goals(
            ctx, goals, object_name, config, poll,
            ctx.object(object_name, STAGE).T_world_object(theta) if _grasps(ctx, config) else None)
    if len(avoid_q):
        keep = without_grasps_of(ctx, G, avoid_q,
                                 ctx.object(object_name, STAGE).T_world_object(theta), object_name)
        counts["avoided_goals"] = int(np.count_nonzero(~keep))
        G, rows = G[keep], rows[keep]
    G, rows = _on_reachable_side(ctx, q_start, G, rows, is_valid, config, rng, counts)
    counts["goals"] = len(G)
    near = np.linalg.norm(G - q_start, axis=1)
    if near.min() <= 1e-9:  # already there: OMPL would report a degenerate path
        k = int(np.argmin(near))
        return np.stack([q_start, G[k]]), int(rows[k])
    _check(progress, should_stop, 0.1, f"RRTConnect to {len(G)} goals")
    Q = _rrt(ctx, q_start, G, is_valid, config, config.validity_resolution, seed,
             deadline, should_stop, progress, counts)
    k = int(np.argmin(np.linalg.norm(G - Q[-1], axis=1)))
    if np.linalg.norm(G[k] - Q[-1]) > 1e-6:
        raise PlanningError(STAGE, ErrorCode.INTERNAL_ERROR,
                            "the planner's path does not end at a goal state")
    Q[0], Q[-1] = q_start, G[k]
    _check(progress, should_stop, 0.9, "verifying the path")
    Q = _verify_and_repair(ctx, Q, is_valid, checker.near_obstacle, config, seed,
                           deadline, should_stop, counts)
    return Q, int(rows[k])


def _on_reachable_side(ctx: PlanningContext, q_start: FloatArray, G: FloatArray,
                       rows: NDArray[np.int64], is_valid: Callable[[FloatArray], bool],
                       config: ReachConfig, rng: np.random.Generator, counts: dict[str, int]
                       ) -> tuple[FloatArray, NDArray[np.int64]]:
    """The goals without those across the shoulder when it cannot cross J2 = 0 (:mod:`.shoulder`);
    GOAL_UNREACHABLE when that leaves none."""
    across = across_shoulder(q_start, G)
    if not across.any() or config.shoulder_crossing_samples == 0:
        return G, rows
    if shoulder_can_cross(is_valid, ctx.wam.q_lower, ctx.wam.q_upper, rng,
                          config.shoulder_crossing_samples):
        return G, rows
    counts["goals_across_shoulder"] = int(np.count_nonzero(across))
    if across.all():
        raise PlanningError(
            STAGE, ErrorCode.GOAL_UNREACHABLE,
            f"{'the goal has' if len(G) == 1 else f'all {len(G)} goals have'} J2 on the "
            f"other side of 0 from the start (J2 = "
            f"{float(q_start[SHOULDER_JOINT]):.2f} rad), and the shoulder cannot get there: none of "
            f"{config.shoulder_crossing_samples} sampled configurations with J2 = 0 is "
            "collision-free (the upper arm then points along J1's axis, over the table)")
    return G[~across], rows[~across]


def plan_reach(ctx: PlanningContext, q_start: ArrayLike, *, goals: ArrayLike | None = None,
               object_name: str, object_theta_rad: float, to_grasp_region: bool = False,
               config: ReachConfig | None = None, seed: int = 0,
               avoid_grasps_of: ArrayLike | None = None,
               should_stop: Callable[[], bool] | None = None,
               progress: Progress | None = None) -> ReachResult:
    """Plan a collision-free reach from ``q_start`` to any goal (Section III-B).

    Args:
        q_start: (7,) start joints [rad].
        goals: (k, 7) goal configurations [rad] (e.g. q_t of a selection), or None with
            ``to_grasp_region``.
        object_name: the object being grasped (placed at ``object_theta_rad`` [rad], yaw about
            its pivot; nothing may touch it).
        to_grasp_region: plan to IK solutions sampled in the object's grasp regions instead.
        seed: seeds goal sampling and OMPL; the same seed gives the same path.
        avoid_grasps_of: (m, 7) configurations [rad] whose grasps the goals must not repeat
            (a goal holding the object within AVOID_GRASP_POSITION_M / AVOID_GRASP_ANGLE_RAD
            of one is dropped): the re-plan after the transport refused the reached grasp.
        should_stop: polled during the query; True raises ``PlanningCanceled``.
        progress: called with (fraction 0..1, status text) at each phase.
    Raises:
        PlanningError(stage='reach'): INVALID_GOAL (malformed or non-finite input, goals out of
            limits), START_OUT_OF_LIMITS, START_IN_COLLISION, GOAL_IN_COLLISION,
            GOAL_UNREACHABLE (no IK in the region; every goal across a shoulder that cannot
            cross J2 = 0, :mod:`.shoulder`), TIMEOUT, PLANNING_FAILED;
            PlanningCanceled.
    """
    t0 = time.perf_counter()
    config = config or ReachConfig()
    if not isinstance(config, ReachConfig):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"config must be a ReachConfig, got {config!r}")
    deadline = t0 + config.time_limit_s
    q_start, theta, obj = _checked_start(ctx, q_start, goals, object_name, object_theta_rad,
                                         to_grasp_region, config)
    avoid_q = np.zeros((0, 7)) if avoid_grasps_of is None or not len(avoid_grasps_of) else \
        checked_goal_array(avoid_grasps_of)
    checker = ctx.checker
    previous_preshape = checker.hand_preshape
    counts: dict[str, int] = {"repairs": 0}
    try:
        if previous_preshape != config.hand_preshape:
            checker.set_hand_preshape(config.hand_preshape)
        checker.set_object_pose(object_name, obj.T_world_object(theta))
        Q, goal_index = _plan_path(ctx, q_start, goals, object_name, theta, to_grasp_region,
                                   config, seed, deadline, should_stop, progress, counts, avoid_q)
    finally:
        if checker.hand_preshape != previous_preshape:
            checker.set_hand_preshape(previous_preshape)
        # Leave the checker's world as the scene presents it (as transition selection does).
        checker.set_object_pose(object_name, obj.T_world_object_initial)
    if config.output_step_rad > 0.0:
        Q = resample(Q, config.output_step_rad)
    elapsed = time.perf_counter() - t0
    if progress is not None:
        progress(1.0, f"reached goal after {elapsed:.2f} s, {len(Q)} waypoints")
    Q.setflags(write=False)
    q_goal = Q[-1].copy()
    q_goal.setflags(write=False)
    closure = ctx.finger_closure.close(GraspFrameFK(ctx.wam.model).T_world_grasp(q_goal),
                                       object_name, obj.T_world_object(theta)) \
        if _grasps(ctx, config) else None
    return ReachResult(Q, goal_index, q_goal, elapsed, counts, closure)


def _grasps(ctx: PlanningContext, config: ReachConfig) -> bool:
    """A reach with the hand in the preshape a grasp closes from ('open') ends in a grasp; one
    in another (the caging approach's pre_cage) does not close the hand."""
    return config.hand_preshape == ctx.finger_closure.start
