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

During the reach the hand is in its 'open' preshape (configurable) and the object sits at ``object_theta_rad``;
the wrist and hand may touch the object being grasped (they close around its handle), nothing
else may touch anything. After simplification, the path is checked again every
``verify_step_rad``; a segment that fails (it grazed an obstacle between two motion-check
samples) is re-planned locally with denser motion checks.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import geometric as og

from pregrasp_planner.planners import ompl_adapter as op
from pregrasp_planner.config_checks import check_fields, finite_vector, in_range, is_int_in
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.collision.dense_check import REFINE, segment_clear, segment_samples
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.trajectory import resample
from pregrasp_planner.planners.transport.planner import held_object, transport_checker

__all__ = ["ReachConfig", "ReachResult", "plan_reach", "sample_region_goals", "STAGE"]

STAGE = "reach"
_MAX_REPAIRS = 4  # local re-plans of grazing segments before giving up
FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]


@dataclass(frozen=True)
class ReachConfig:
    """Settings of the reach planner.

    Attributes:
        time_limit_s: wall-clock budget of one query [s] (the paper's 60 s), goal sampling,
            planning and simplification included.
        simplify: shortcut and smooth the RRT path (OMPL ``simplifySolution``).
        max_goals: at most this many goal configurations go to the planner (configuration goals:
            the first ones, i.e. the cheapest of a selection; region goals: a seeded subset).
        region_goal_samples: grasp poses sampled over the grasp regions in region mode.
        range_rad: RRTConnect extension step [rad]. 1.0 rather than 0.3: the reaches start far
            from the object (home) and most of the space is free, so long extensions pay;
            measured over 21 region reaches 1.9 -> 0.73 s median (watering can 10-15 -> 2-3 s)
            and over 13 caging approaches 1.1 -> 0.55 s, same successes.
        validity_resolution: motion-check step as a fraction of the joint space's extent
            (~13.1 rad for the WAM: 0.004 checks every ~0.05 rad, up to ~5 cm at the hand).
            Coarse on purpose: the dense check at ``verify_step_rad`` catches what it misses
            and repairs that segment; 0.0015 doubled the median approach time (2.6 -> 1.0 s
            over 16 problems) for no change in success.
        verify_step_rad: step of the final dense check of the returned path [rad].
        limit_tolerance_rad: a start or goal this close outside a joint limit is clipped onto it
            (joint encoders and rounding); farther out is an error [rad].
        ik_free_step_rad: free-joint sweep step of IK in region mode [rad].
        output_step_rad: the returned path is resampled so that consecutive waypoints are at
            most this far apart [rad] (a dense path, as the trajectory tools and the path
            validators expect); 0 returns the simplified polyline's vertices only.
        hand_preshape: the hand's shape during the reach: 'open' to grasp, 'cage' for the
            approach to a caging grasp (the hand is pre-shaped before it moves).
    """

    time_limit_s: float = 60.0
    simplify: bool = True
    max_goals: int = 200
    region_goal_samples: int = 60
    range_rad: float = 1.0
    validity_resolution: float = 0.004
    verify_step_rad: float = 0.005
    limit_tolerance_rad: float = 1e-6
    ik_free_step_rad: float = 0.1
    output_step_rad: float = 0.05
    hand_preshape: str = "open"

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("time_limit_s", in_range(self.time_limit_s, 0.0, 1e6, lo_open=True), "> 0"),
            ("simplify", isinstance(self.simplify, bool), "a bool"),
            ("max_goals", is_int_in(self.max_goals, 1, 10**6), "an integer >= 1"),
            ("region_goal_samples", is_int_in(self.region_goal_samples, 1, 10**5),
             "an integer in [1, 100000]"),
            ("range_rad", in_range(self.range_rad, 0.0, 100.0, lo_open=True), "> 0"),
            ("validity_resolution", in_range(self.validity_resolution, 0.0, 0.1, lo_open=True),
             "in (0, 0.1]"),
            ("verify_step_rad", in_range(self.verify_step_rad, 0.0, 1.0, lo_open=True),
             "in (0, 1]"),
            ("limit_tolerance_rad", in_range(self.limit_tolerance_rad, 0.0, 0.1), "in [0, 0.1]"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, 0.0, 1.0, lo_open=True),
             "in (0, 1]"),
            ("output_step_rad", in_range(self.output_step_rad, 0.0, 10.0), ">= 0"),
            ("hand_preshape", self.hand_preshape in ("open", "cage", "closed"),
             "'open', 'cage' or 'closed'"),
        ])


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
    """

    path: FloatArray
    goal_index: int
    q_goal: FloatArray
    planning_time_s: float
    counts: dict[str, int] = field(default_factory=dict)


def _out_of_limits(ctx: PlanningContext, q: FloatArray, tol: float) -> str:
    """'' if q is within the limits (+- tol), else which joint is out and by how much."""
    lo, hi = ctx.wam.q_lower, ctx.wam.q_upper
    for j in np.flatnonzero((q < lo - tol) | (q > hi + tol)):
        return (f"joint {ctx.wam.arm_joint_names[j]} = {q[j]:.6f} rad is outside "
                f"[{lo[j]:.4f}, {hi[j]:.4f}]")
    return ""


def _collision_text(ctx: PlanningContext, q: FloatArray, object_name: str) -> str:
    """Names of a colliding shape pair at q, for messages (the hand touching the object being
    grasped is allowed, so that pair is looked for last)."""
    pair = ctx.checker.first_collision(q, ignore_objects=(object_name,))
    if pair is None:
        return f"the arm (not the hand) touches {object_name!r}"
    return " and ".join(pair)


def _check(progress: Progress | None, should_stop: Callable[[], bool] | None,
           fraction: float, text: str) -> None:
    if should_stop is not None and should_stop():
        raise PlanningCanceled(STAGE)
    if progress is not None:
        progress(fraction, text)


def sample_region_goals(ctx: PlanningContext, object_name: str, theta_rad: float,
                        config: ReachConfig, rng: np.random.Generator,
                        counts: dict[str, int]) -> FloatArray:
    """Collision-free IK solutions (k, 7) for grasp poses sampled in the object's grasp regions
    at yaw ``theta_rad`` (the object must already be placed there in ``ctx.checker``).

    Raises GOAL_UNREACHABLE when no sampled pose has an IK solution, GOAL_IN_COLLISION when the
    hand or every solution collides.
    """
    obj = ctx.object(object_name, STAGE)
    regions = obj.grasp_regions_world(theta_rad)
    per_region = -(-config.region_goal_samples // len(regions))  # ceil
    poses = np.concatenate([r.sample(rng, per_region) for r in regions])[:config.region_goal_samples]
    checker = ctx.checker
    free = [T for T in poses if not checker.hand_collides(T, ignore_objects=(object_name,))]
    counts["grasp_poses"] = len(poses)
    if not free:
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"the hand collides with the world at all {len(poses)} grasp poses "
                            f"sampled in the grasp regions of {object_name!r}")
    solutions = ctx.ik.solve_batch(np.array(free), free_step_rad=config.ik_free_step_rad)
    Q = np.concatenate([s for s in solutions if len(s)] or [np.zeros((0, 7))])
    counts["ik_solutions"] = len(Q)
    if len(Q) == 0:
        raise PlanningError(STAGE, ErrorCode.GOAL_UNREACHABLE,
                            f"no IK solution for any of {len(free)} collision-free grasp poses "
                            f"in the grasp regions of {object_name!r}")
    valid = np.array([checker.is_valid(q, hand_may_touch=(object_name,)) for q in Q])
    if not np.any(valid):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"all {len(Q)} IK solutions for the grasp regions of "
                            f"{object_name!r} collide")
    Q = Q[valid]
    # A region goal is a grasp only if the hand can close there holding the object (without
    # this, the baseline reached grasps whose closed fingers hit the table and failed at the
    # start of transport).
    closed = transport_checker(ctx)
    T_world_object = obj.T_world_object(theta_rad)
    holdable = np.array([closed.is_valid(q, held=held_object(ctx, object_name, q, T_world_object))
                         for q in Q])
    counts["not_holdable"] = int(np.count_nonzero(~holdable))
    if not np.any(holdable):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"none of the {len(Q)} collision-free grasps of {object_name!r} "
                            "leaves room to close the hand")
    Q = Q[holdable]
    if len(Q) > config.max_goals:  # a seeded subset, in the original order
        Q = Q[np.sort(rng.choice(len(Q), config.max_goals, replace=False))]
    return Q


def _configuration_goals(ctx: PlanningContext, goals: ArrayLike, object_name: str,
                         config: ReachConfig) -> tuple[FloatArray, NDArray[np.intp]]:
    """Valid goals (k, 7) (clipped onto the limits) and their rows in the caller's array."""
    G = np.asarray(goals, dtype=float)
    if G.ndim == 1 and G.size == 7:
        G = G[None]
    if G.ndim != 2 or G.shape[1] != 7 or len(G) == 0:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"goals must be a non-empty (k, 7) array, got shape {G.shape}")
    if not np.all(np.isfinite(G)):
        bad = sorted(set(np.flatnonzero(~np.all(np.isfinite(G), axis=1)).tolist()))
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL, f"goals {bad} have non-finite values")
    tol = config.limit_tolerance_rad
    details, kept, n_collide = [], [], 0
    for i, q in enumerate(G):
        reason = _out_of_limits(ctx, q, tol)
        if not reason:
            q = np.clip(q, ctx.wam.q_lower, ctx.wam.q_upper)
            if ctx.checker.is_valid(q, hand_may_touch=(object_name,)):
                kept.append(i)
                if len(kept) == config.max_goals:
                    break
                continue
            n_collide += 1
            reason = f"in collision ({_collision_text(ctx, q, object_name)})"
        details.append(f"goal {i}: {reason}")
    if not kept:
        code = ErrorCode.GOAL_IN_COLLISION if n_collide else ErrorCode.INVALID_GOAL
        what = "collide" if n_collide == len(G) else "collide or are outside the joint limits"
        raise PlanningError(STAGE, code, f"all {len(G)} goal configurations {what}",
                            tuple(details))
    idx = np.array(kept)
    return np.clip(G[idx], ctx.wam.q_lower, ctx.wam.q_upper), idx


def _first_bad_segment(is_valid: Callable[[FloatArray], bool], near: Callable[[], bool],
                       path: FloatArray, step: float, first: int = 0) -> int:
    """Index i >= first of the first segment path[i] -> path[i + 1] with an invalid
    configuration when sampled every ``step`` [rad] (and finer where it skims furniture,
    :func:`.dense_check.segment_clear`); -1 if none."""
    for i in range(first, len(path) - 1):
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
    i = 0
    for attempt in range(_MAX_REPAIRS + 1):
        i = _first_bad_segment(is_valid, near, Q, config.verify_step_rad, i)  # earlier ones passed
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


def plan_reach(ctx: PlanningContext, q_start: ArrayLike, *, goals: ArrayLike | None = None,
               object_name: str, object_theta_rad: float, to_grasp_region: bool = False,
               config: ReachConfig | None = None, seed: int = 0,
               should_stop: Callable[[], bool] | None = None,
               progress: Progress | None = None) -> ReachResult:
    """Plan a collision-free reach from ``q_start`` to any goal (Section III-B).

    Args:
        q_start: (7,) start joints [rad].
        goals: (k, 7) goal configurations [rad] (e.g. q_t of a selection), or None with
            ``to_grasp_region``.
        object_name: the object being grasped (placed at ``object_theta_rad`` [rad], yaw about
            its pivot; the hand may touch it).
        to_grasp_region: plan to IK solutions sampled in the object's grasp regions instead.
        seed: seeds goal sampling and OMPL; the same seed gives the same path.
        should_stop: polled during the query; True raises ``PlanningCanceled``.
        progress: called with (fraction 0..1, status text) at each phase.
    Raises:
        PlanningError(stage='reach'): INVALID_GOAL (malformed or non-finite input, goals out of
            limits), START_OUT_OF_LIMITS, START_IN_COLLISION, GOAL_IN_COLLISION,
            GOAL_UNREACHABLE (no IK in the region), TIMEOUT, PLANNING_FAILED;
            PlanningCanceled.
    """
    t0 = time.perf_counter()
    config = config or ReachConfig()
    if not isinstance(config, ReachConfig):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"config must be a ReachConfig, got {config!r}")
    deadline = t0 + config.time_limit_s
    q_start = finite_vector(q_start, "q_start", 7, STAGE)
    theta = finite_vector(object_theta_rad, "object_theta_rad", 1, STAGE)[0]
    if (goals is None) == (not to_grasp_region):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            "give either goal configurations or to_grasp_region=True (not both)")
    obj = ctx.object(object_name, STAGE)
    reason = _out_of_limits(ctx, q_start, config.limit_tolerance_rad)
    if reason:
        raise PlanningError(STAGE, ErrorCode.START_OUT_OF_LIMITS, f"start {reason}")
    q_start = np.clip(q_start, ctx.wam.q_lower, ctx.wam.q_upper)
    checker = ctx.checker
    previous_preshape = checker.hand_preshape
    counts: dict[str, int] = {"repairs": 0}

    def is_valid(q: FloatArray) -> bool:
        return checker.is_valid(q, hand_may_touch=(object_name,))

    try:
        if previous_preshape != config.hand_preshape:
            checker.set_hand_preshape(config.hand_preshape)
        checker.set_object_pose(object_name, obj.T_world_object(theta))
        if not is_valid(q_start):
            raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                                f"the start configuration is in collision: "
                                f"{_collision_text(ctx, q_start, object_name)}")
        _check(progress, should_stop, 0.0, "preparing goals")
        rng = np.random.default_rng(int(seed) % 2**64)  # any int, as for OMPL
        if to_grasp_region:
            G = sample_region_goals(ctx, object_name, theta, config, rng, counts)
            rows = np.full(len(G), -1)
        else:
            G, rows = _configuration_goals(ctx, goals, object_name, config)
        counts["goals"] = len(G)
        near = np.linalg.norm(G - q_start, axis=1)
        if near.min() <= 1e-9:  # already there: OMPL would report a degenerate path
            k = int(np.argmin(near))
            Q = np.stack([q_start, G[k]])
        else:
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
    return ReachResult(Q, int(rows[k]), q_goal, elapsed, counts)
