"""Constrained post-grasp transport (paper Section III-C): carry the held object upright.

From the grasp configuration, with the object fixtured to the hand, to a configuration that puts
the object in the destination region, its tilt (roll and pitch; yaw is free) within the
tolerance along the whole path; the held object is collision-checked too (hand 'closed').

Planner: CBiRRT (Berenson et al. 2009, :mod:`.upright_constraint`) with the TSR-distance-like
constraint ``f(q) = max(0, tilt(q) - tol (1 - margin))``: zero on the whole allowed set, so the
projection (damped Gauss-Newton with the analytic Jacobian) only moves what is outside it.

1. Lift: a straight vertical segment (``lift_height_m``, orientation held), so that the search
   starts with the object clear of its support instead of scraping along it.
2. Goals: object poses sampled in the destination TSR (upright by construction), grasp poses
   ``T_world_object @ inv(T_grasp_object)``, IK, kept if valid with the held object; those in the
   start's IK branch first, nearest first. The goal tree's roots are the goals raised by
   ``place_height_m``: the path ends with a short vertical descent onto the destination.
3. Greedy carry: constrained walks up from the start, across at carry height and down to the
   roots (often a complete path at once); else CBiRRT, seeded with the greedy walk, sampling
   comfortable upright configurations over the route as well as uniform ones; then shortcuts.
   (The goals and the carry heuristics of steps 2-3 are in :mod:`.transport_goals`.)
4. Verify: every segment is re-sampled at ``check_step_rad``; each sample must be valid and
   within ``tol``. A failing path is discarded and planning repeats, so the RESULT satisfies it.

Why not OMPL's ``ProjectedStateSpace`` (tried first, RRTConnect with this constraint as a Python
``ob.Constraint``): its interpolation walks a discrete geodesic to each random sample (up to
~10 rad, a Python projection every 0.05 rad) and returns the start state if that walk fails, so
on the skillet scenes >95 % of the time went into constraint callbacks (~200 000 in 10 s for 29
tree states) and most queries hit the 60 s limit. CBiRRT keeps every step it reached, and a
numpy Generator makes it deterministic per seed without OMPL's process-wide seed.
"""
from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pregrasp_planner.collision.checker import CollisionChecker, HeldObject
from pregrasp_planner.config_checks import check_fields, in_range, is_int_in
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.planners.transport.goals import (STAGE, carry_chain, carry_sampler, goal_configurations,
                              grasp_pose, raised_goals)
from pregrasp_planner.planners.transport.upright_constraint import (ConstrainedSteer, UprightConstraint, cbirrt, shortcut,
                                 tilt_of_pose, verified_path, vertical_lift)

__all__ = ["STAGE", "TransportConfig", "TransportResult", "plan_transport", "held_object",
           "transport_checker", "vertical_lift"]

_CHECKERS: "weakref.WeakKeyDictionary[PlanningContext, CollisionChecker]" = \
    weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class TransportConfig:
    """Settings of transport planning (lengths m, angles rad, times s).

    Attributes:
        time_limit_s: wall-clock budget of the whole query.
        tolerance_rad: allowed object tilt, in (0, pi/2); None = the object's
            ``upright_tolerance_rad`` (the paper: 6 deg kettle, 10 deg pan).
        goal_samples: object poses sampled in the destination region.
        max_goals: valid goal configurations (the goal tree's roots).
        ik_free_step_rad: J3 sweep step of the goal and carry IK.
        lift_height_m / place_height_m: straight vertical lift at the start / descent at the
            end (0 disables); lift_step_m: Cartesian step of the lift.
        max_step_rad: CBiRRT step and largest joint step (max-norm) between output points.
        edge_check_rad: validity-check spacing along each step while planning; the default
            (= max_step_rad) checks step ends only, the final check catches what it misses.
        check_step_rad: spacing (max-norm) of the final dense verification.
        margin: fraction of tol that projection keeps free (tol_inner = tol (1 - margin)).
        shortcut_iterations: constrained shortcut attempts on the path (0 = none).
        greedy_carry: try the greedy lift-carry-lower walk before CBiRRT.
        task_space_bias: probability that CBiRRT samples a comfortable upright configuration
            over the route instead of a uniform joint configuration.
        carry_clearance_m: greedy carry height above the higher end of the transport.
        carry_height_m / carry_margin_m: how far above the higher end / beside the ends the
            task-space samples may lie.
        max_attempts: planning attempts when a path fails the final verification.
    """

    time_limit_s: float = 60.0
    tolerance_rad: float | None = None
    goal_samples: int = 60
    max_goals: int = 40
    ik_free_step_rad: float = 0.2
    lift_height_m: float = 0.05
    place_height_m: float = 0.05
    lift_step_m: float = 0.005
    max_step_rad: float = 0.05
    edge_check_rad: float = 0.05
    check_step_rad: float = 0.01
    margin: float = 0.15
    shortcut_iterations: int = 30
    greedy_carry: bool = True
    task_space_bias: float = 0.5
    carry_clearance_m: float = 0.05
    carry_height_m: float = 0.3
    carry_margin_m: float = 0.15
    max_attempts: int = 3

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("time_limit_s", in_range(self.time_limit_s, 0.0, 1e6, lo_open=True), "positive"),
            ("tolerance_rad", self.tolerance_rad is None or in_range(
                self.tolerance_rad, 0.0, 0.5 * math.pi, lo_open=True, hi_open=True),
             "in (0, pi/2) rad or None"),
            ("goal_samples", is_int_in(self.goal_samples, 1, 100_000), "an integer >= 1"),
            ("max_goals", is_int_in(self.max_goals, 1, 100_000), "an integer >= 1"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, 0.0, 1.0, lo_open=True),
             "in (0, 1]"),
            ("lift_height_m", in_range(self.lift_height_m, 0.0, 0.5), "in [0, 0.5] m"),
            ("place_height_m", in_range(self.place_height_m, 0.0, 0.5), "in [0, 0.5] m"),
            ("lift_step_m", in_range(self.lift_step_m, 0.0, 0.05, lo_open=True), "in (0, 0.05] m"),
            ("max_step_rad", in_range(self.max_step_rad, 0.0, 0.5, lo_open=True),
             "in (0, 0.5] rad"),
            ("edge_check_rad", in_range(self.edge_check_rad, 0.0, self.max_step_rad, lo_open=True),
             "in (0, max_step_rad]"),
            ("check_step_rad", in_range(self.check_step_rad, 0.0, self.max_step_rad, lo_open=True),
             "in (0, max_step_rad]"),
            ("margin", in_range(self.margin, 0.0, 1.0, lo_open=True, hi_open=True), "in (0, 1)"),
            ("shortcut_iterations", is_int_in(self.shortcut_iterations, 0, 100_000),
             "an integer >= 0"),
            ("greedy_carry", isinstance(self.greedy_carry, bool), "a bool"),
            ("task_space_bias", in_range(self.task_space_bias, 0.0, 1.0), "in [0, 1]"),
            ("carry_clearance_m", in_range(self.carry_clearance_m, 0.0, 1.0), "in [0, 1] m"),
            ("carry_height_m", in_range(self.carry_height_m, 0.0, 1.0), "in [0, 1] m"),
            ("carry_margin_m", in_range(self.carry_margin_m, 0.0, 1.0), "in [0, 1] m"),
            ("max_attempts", is_int_in(self.max_attempts, 1, 100_000), "an integer >= 1"),
        ])


@dataclass(frozen=True, eq=False)
class TransportResult:
    """A transport path.

    Attributes:
        path: (n, 7) joint path [rad]: row 0 = q_grasp, steps <= max_step_rad (max-norm).
        T_grasp_object: 4x4 pose of the held object in the grasp frame.
        q_goal: (7,) last configuration [rad].
        T_world_object_goal: 4x4 object pose at q_goal (inside the destination region).
        planning_time_s: wall clock [s].
        max_tilt_rad: largest object tilt over the densely re-sampled path [rad].
        lift_points: leading rows of ``path`` that are the vertical lift (q_grasp included).
        counts: work done ('goals', 'ik_solutions', 'greedy_carry' (1 if the greedy walk was
            the path), 'attempts', 'repairs', 'collision_checks', 'projected_steps').
    """

    path: np.ndarray
    T_grasp_object: np.ndarray
    q_goal: np.ndarray
    T_world_object_goal: np.ndarray
    planning_time_s: float
    max_tilt_rad: float
    lift_points: int = 1
    counts: dict[str, int] = field(default_factory=dict)


def transport_checker(ctx: PlanningContext) -> CollisionChecker:
    """A checker with the hand 'closed' (it holds the object), one per context (cached), so
    the shared ``ctx.checker``'s preshape is left alone."""
    checker = _CHECKERS.get(ctx)
    if checker is None:
        checker = _CHECKERS[ctx] = CollisionChecker(ctx.wam, ctx.scene, "closed")
    return checker


def held_object(ctx: PlanningContext, object_name: str, q_grasp: np.ndarray,
                T_world_object: np.ndarray) -> HeldObject:
    """The object fixtured in the hand at q_grasp, its pose then being T_world_object (4x4):
    ``T_grasp_object = inv(T_world_grasp(q_grasp)) @ T_world_object``."""
    obj = ctx.object(object_name, STAGE)
    T_world_grasp = grasp_pose(ctx.wam.model, ctx.wam.model.createData(), q_grasp)
    T_grasp_object = np.linalg.inv(T_world_grasp) @ np.asarray(T_world_object, dtype=float)
    prims = tuple((p.kind, tuple(p.dims), np.asarray(p.T_object_prim)) for p in obj.geometry)
    return HeldObject(obj.name, prims, T_grasp_object, ctx.scene.box(obj.support).top_z)


def plan_transport(ctx: PlanningContext, q_grasp: np.ndarray, object_name: str,
                   object_theta_rad: float, destination: str = "", *,
                   config: TransportConfig | None = None, seed: int = 0,
                   T_world_object: np.ndarray | None = None,
                   should_stop: Callable[[], bool] | None = None,
                   progress: Callable[[float, str], None] | None = None) -> TransportResult:
    """Plan a path carrying ``object_name`` upright from q_grasp into ``destination``.

    Args:
        q_grasp: (7,) grasp configuration [rad]; the hand holds the object there.
        object_theta_rad: yaw of the object on its pivot at grasp time [rad].
        destination: scene destination name ('' = the scene's default task's).
        T_world_object: the object's pose at grasp time (4x4) when it is not on its pivot at
            ``object_theta_rad`` (e.g. a measured pose); its tilt must be within tolerance.
        seed: seeds goal sampling and the planner; a query that finishes within its time limit
            is repeatable for a seed.
        should_stop: polled (every <= 50 ms) while planning; True raises ``PlanningCanceled``.
        progress: called with (fraction 0..1 non-decreasing, status text) between phases.
    Raises:
        PlanningError: UNKNOWN_OBJECT / UNKNOWN_DESTINATION (valid names listed), INVALID_GOAL
            (tolerance not in (0, pi/2), start tilted beyond it), INVALID_JOINTS,
            START_OUT_OF_LIMITS, START_IN_COLLISION, GOAL_UNREACHABLE (no IK solution in the
            destination), GOAL_IN_COLLISION (all collide), PLANNING_FAILED (time limit).
    """
    t0 = time.perf_counter()
    config = config or TransportConfig()
    obj = ctx.object(object_name, STAGE)
    dest = ctx.destination(destination, STAGE)
    tol = obj.upright_tolerance_rad if config.tolerance_rad is None else config.tolerance_rad
    if not (math.isfinite(tol) and 0.0 < tol < 0.5 * math.pi):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"upright tolerance must be in (0, pi/2) rad, got {tol}")
    q_grasp = np.asarray(q_grasp, dtype=float).reshape(-1)
    if q_grasp.shape != (7,) or not np.all(np.isfinite(q_grasp)):
        raise PlanningError(STAGE, ErrorCode.INVALID_JOINTS,
                            f"q_grasp must be 7 finite joint angles, got {q_grasp.tolist()}")
    lo, hi = np.asarray(ctx.wam.q_lower), np.asarray(ctx.wam.q_upper)
    if np.any(q_grasp < lo - 1e-6) or np.any(q_grasp > hi + 1e-6):
        raise PlanningError(STAGE, ErrorCode.START_OUT_OF_LIMITS,
                            f"q_grasp {np.round(q_grasp, 4).tolist()} is outside the joint limits")
    q_grasp = np.clip(q_grasp, lo, hi)  # encoder rounding
    T_wo = obj.T_world_object(object_theta_rad) if T_world_object is None else \
        np.asarray(T_world_object, dtype=float)
    if tilt_of_pose(T_wo) > tol:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"the object is tilted {math.degrees(tilt_of_pose(T_wo)):.2f} deg at "
                            f"the start, beyond the tolerance {math.degrees(tol):.2f} deg")
    held = held_object(ctx, object_name, q_grasp, T_wo)
    checker = transport_checker(ctx)
    checks0 = checker.checks
    upright = UprightConstraint(ctx.wam, held.T_grasp_object, tol, config.margin)

    def valid(q: np.ndarray) -> bool:
        return checker.is_valid(q, held=held, hand_may_touch=())

    if not valid(q_grasp):
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the grasp configuration collides with the object held: "
                            f"{checker.first_collision(q_grasp, held=held)}")
    canceled, next_poll = [False], [t0]

    def stop() -> bool:
        now = time.perf_counter()
        # should_stop may be costly (an action server's cancel check): poll it every 50 ms.
        if should_stop is not None and not canceled[0] and now >= next_poll[0]:
            next_poll[0] = now + 0.05
            canceled[0] = bool(should_stop())
        return canceled[0] or now - t0 > config.time_limit_s

    high = [0.0]  # progress never goes back, even when an attempt is repeated

    def report(fraction: float, text: str) -> None:
        if stop() and canceled[0]:
            raise PlanningCanceled(STAGE)
        high[0] = max(high[0], fraction)
        if progress is not None:
            progress(high[0], text)

    counts: dict[str, int] = {"attempts": 0}
    lift = vertical_lift(ctx.wam, q_grasp, config.lift_height_m, config.lift_step_m, valid,
                         config.max_step_rad)
    report(0.05, f"lifted by {len(lift) - 1} steps")
    goals = goal_configurations(ctx, dest, held, valid, lift[-1], config, seed, counts)
    steer = ConstrainedSteer(upright, valid, config.max_step_rad, config.edge_check_rad)
    roots = raised_goals(ctx, steer, goals, config.place_height_m, config.ik_free_step_rad)
    report(0.15, f"{len(goals)} goal configurations")
    chain, chain_done = carry_chain(ctx, held, steer, lift[-1], roots, config) \
        if config.greedy_carry else (lift[-1:], False)
    counts["greedy_carry"] = int(chain_done)
    report(0.25, "greedy carry " + ("reached the destination" if chain_done else "stopped"))
    sampler = carry_sampler(ctx, held, valid, lift[-1], roots, config) \
        if config.task_space_bias > 0.0 else None
    last = [time.perf_counter()]

    def on_iteration(iteration: int, n_start: int, n_goal: int) -> None:
        if progress is not None and time.perf_counter() - last[0] > 0.5:
            last[0] = time.perf_counter()
            high[0] = max(high[0], min(0.8, 0.25 + 0.55 * (last[0] - t0) / config.time_limit_s))
            progress(high[0], f"CBiRRT iteration {iteration}: trees of {n_start} + {n_goal} "
                              f"nodes")

    for attempt in range(config.max_attempts):
        if stop():  # the time limit (a cancel raises in report)
            break
        counts["attempts"] = attempt + 1
        rng = np.random.default_rng([seed, attempt])
        planned = chain if chain_done and attempt == 0 else \
            cbirrt(steer, lift[-1], roots, rng, stop, sample=sampler, start_path=chain,
                   on_iteration=on_iteration)
        report(0.8, "path found" if planned is not None else "no path")
        if planned is None:
            break
        planned = shortcut(steer, planned, rng, config.shortcut_iterations, stop)
        report(0.9, f"shortcut to {len(planned)} points")
        k = int(np.argmin(np.max(np.abs(roots - planned[-1]), axis=1)))
        tail = goals[k:k + 1] if np.any(roots[k] != goals[k]) else goals[:0]  # the descent
        checked = verified_path(np.vstack([lift, planned[1:], tail]), upright, valid,
                                config.max_step_rad, config.check_step_rad, rng, stop,
                                near=checker.near_obstacle)
        if checked is not None:
            path, worst, repairs = checked
            counts["repairs"] = counts.get("repairs", 0) + repairs
            n = min(len(lift), len(path))  # a repair may have replaced part of the lift
            n_lift = int(np.cumprod(np.all(path[:n] == lift[:n], axis=1)).sum())
            T_goal = grasp_pose(ctx.wam.model, upright.data, path[-1]) @ held.T_grasp_object
            counts["collision_checks"] = checker.checks - checks0
            counts["projected_steps"] = steer.steps
            report(1.0, f"path of {len(path)} points, max tilt {math.degrees(worst):.2f} deg")
            return TransportResult(path, held.T_grasp_object, path[-1].copy(), T_goal,
                                   time.perf_counter() - t0, worst, n_lift, counts)
        report(0.25, f"attempt {attempt + 1}: the path failed dense verification; replanning")
    elapsed = time.perf_counter() - t0
    # Out of time is TIMEOUT (a bigger budget may help); giving up earlier is PLANNING_FAILED.
    code = ErrorCode.TIMEOUT if elapsed >= 0.95 * config.time_limit_s else \
        ErrorCode.PLANNING_FAILED
    raise PlanningError(STAGE, code,
                        f"no upright path for {object_name!r} to {dest.name!r} within "
                        f"{elapsed:.1f} s (limit {config.time_limit_s:.1f} s; "
                        f"{counts['attempts']} attempt(s), {len(goals)} goal configurations)")
