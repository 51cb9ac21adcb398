"""Constrained post-grasp transport (paper Section III-C): carry the held object upright.

From the grasp configuration, with the object fixtured to the hand, to a configuration that puts
the object in the destination region, its tilt (roll and pitch; yaw is free) within the
tolerance along the whole path; the held object is collision-checked too, and the hand with
its fingers where they stopped on it (:mod:`..collision.finger_closure`).

Planner: CBiRRT (Berenson et al. 2009, :mod:`.cbirrt` on :mod:`.upright_constraint`) with the
TSR-distance-like constraint ``f(q) = max(0, tilt(q) - tol (1 - margin))``: zero on the whole
allowed set, so the projection (damped Gauss-Newton with the analytic Jacobian) only moves what
is outside it.

1. Lift: a straight vertical segment (``lift_height_m``, orientation held), so that the search
   starts with the object clear of its support instead of scraping along it. The lift is
   checked with the held object resting (its support lowered by 2 mm: it starts on it);
   everything after it with the object carried (:data:`.collision.model.HELD_CLEARANCE_M`
   from all furniture and other objects, its support included), so the lift must end with
   the object that far clear (else START_IN_COLLISION).
2. Goals: object poses sampled in the destination TSR (upright by construction), grasp poses
   ``T_world_object @ inv(T_grasp_object)``, IK, kept if valid with the held object; those in the
   start's IK branch first, nearest first. The goal tree's roots are the goals raised by
   ``place_height_m``: the path ends with a short vertical descent to the destination, the
   object left the held clearance above its surface (the release drops it from there).
3. Greedy carry: constrained walks up from the start, across at carry height and down to the
   roots, or to a goal near where it stopped (often a complete path at once); else CBiRRT,
   seeded with the greedy walk, sampling comfortable upright configurations over the route as
   well as uniform ones; then shortcuts.
   (The goals and the carry heuristics of steps 2-3 are in :mod:`.goals`.)
4. Verify: every segment is re-sampled at ``check_step_rad``; each sample must be valid (the
   lift's segments by the resting rule, the rest by the carried one) and within ``tol``. A
   failing path is discarded and planning repeats, so the RESULT satisfies it.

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
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from wam_description.scene import Destination, ObjectModel

from pregrasp_planner.collision.checker import CollisionChecker, HeldObject
from pregrasp_planner.collision.finger_closure import GraspClosure
from pregrasp_planner.collision.held import held_object
from pregrasp_planner.collision.model import HELD_CLEARANCE_M
from pregrasp_planner.config_checks import finite_vector, limit_violation
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.kinematics.forward import GraspFrameFK
from pregrasp_planner.planners.transport.cbirrt import (ConstrainedSteer, cbirrt, shortcut,
                                                        verified_path)
from pregrasp_planner.planners.transport.config import STAGE, TransportConfig
from pregrasp_planner.planners.transport.goals import (CarryWalk, Sampler, carry_chain,
                                                       carry_sampler, goal_configurations,
                                                       nearest_goals, raised_goals)
from pregrasp_planner.planners.transport.upright_constraint import (UprightConstraint, Valid,
                                                                    tilt_of_pose, vertical_lift)

__all__ = ["TransportResult", "plan_transport"]

Progress = Callable[[float, str], None]

#: Goals nearest to where the greedy carry stopped that it tries to walk down to when it can go
#: no further (:func:`.goals.carry_chain`'s ``goals_near``).
_END_GOALS = 5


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
        lift_points: leading rows of ``path`` that are the vertical lift (q_grasp included),
            checked with the object resting; every later row and segment keeps the held
            clearance. (Should the dense check repair a graze inside the lift, the detour's
            rows count as lift too: they were checked by its rule.)
        counts: work done ('goals', 'ik_solutions', 'greedy_carry' (1 if the greedy walk was
            the path), 'attempts', 'repairs', 'collision_checks', 'projected_steps').
        hand_shape: the eight hand joint angles [rad] the object is held and carried with
            (the fingers where they stopped on it, :mod:`.collision.finger_closure`).
    """

    path: np.ndarray
    T_grasp_object: np.ndarray
    q_goal: np.ndarray
    T_world_object_goal: np.ndarray
    planning_time_s: float
    max_tilt_rad: float
    lift_points: int = 1
    counts: dict[str, int] = field(default_factory=dict)
    hand_shape: dict[str, float] = field(default_factory=dict)


class _Query:
    """The clock, cancel polling and progress of one query: ``stop`` is polled by the search
    loops, ``report`` between phases (it raises on a cancel), and progress never goes back,
    even when an attempt is repeated."""

    def __init__(self, t0: float, time_limit_s: float, should_stop: Callable[[], bool] | None,
                 progress: Progress | None) -> None:
        self.t0, self.time_limit_s = t0, time_limit_s
        self.should_stop, self.progress = should_stop, progress
        self.canceled = False
        self.next_poll = t0
        self.high = 0.0  # the highest fraction reported
        self.last_iteration_report = t0

    def stop(self, *, ask_now: bool = False) -> bool:
        """True once canceled or out of time; ``ask_now`` asks ``should_stop`` regardless of
        when it was last asked."""
        now = time.perf_counter()
        # should_stop may be costly (an action server's cancel check): the search loops ask it
        # every 50 ms at most.
        if self.should_stop is not None and not self.canceled and \
                (ask_now or now >= self.next_poll):
            self.next_poll = now + 0.05
            self.canceled = bool(self.should_stop())
        return self.canceled or now - self.t0 > self.time_limit_s

    def poll(self) -> None:
        """For the long loops of goal preparation: raise on a cancel (``PlanningCanceled``) or
        once out of time (TIMEOUT)."""
        if self.stop():
            if self.canceled:
                raise PlanningCanceled(STAGE)
            raise PlanningError(STAGE, ErrorCode.TIMEOUT,
                                f"the time limit ({self.time_limit_s:.1f} s) ran out while "
                                "preparing the goal configurations")

    def report(self, fraction: float, text: str) -> None:
        # Between phases the cancel flag is always asked: a search that ends inside the 50 ms
        # poll interval after a cancel must not hand back a path the caller gave up on.
        if self.stop(ask_now=True) and self.canceled:
            raise PlanningCanceled(STAGE)
        self.high = max(self.high, fraction)
        if self.progress is not None:
            self.progress(self.high, text)

    def on_iteration(self, iteration: int, n_start: int, n_goal: int) -> None:
        """CBiRRT's per-iteration callback: progress at most every 0.5 s."""
        if self.progress is not None and time.perf_counter() - self.last_iteration_report > 0.5:
            self.last_iteration_report = now = time.perf_counter()
            self.high = max(self.high, min(0.8, 0.25 + 0.55 * (now - self.t0) /
                                           self.time_limit_s))
            self.progress(self.high, f"CBiRRT iteration {iteration}: trees of {n_start} + "
                                     f"{n_goal} nodes")


@dataclass
class _Problem:
    """What the attempts plan between and with: the held object and its checks, the lift,
    the goals and the goal tree's roots, the greedy walk and the task-space sampler."""

    held: HeldObject
    upright: UprightConstraint
    valid: Valid  # carried: the held clearance kept
    lift_valid: Valid  # resting: may touch its support
    checker: CollisionChecker
    steer: ConstrainedSteer
    lift: np.ndarray
    goals: np.ndarray
    roots: np.ndarray
    chain: np.ndarray
    chain_done: bool
    sampler: Sampler | None
    hand_shape: Mapping[str, float]


def _checked_start(ctx: PlanningContext, obj: ObjectModel, q_grasp: np.ndarray,
                   object_theta_rad: float, T_world_object: np.ndarray | None,
                   config: TransportConfig) -> tuple[float, np.ndarray, np.ndarray]:
    """(tolerance [rad], q_grasp clipped onto the limits, the object's 4x4 pose at the grasp);
    typed errors for a bad tolerance, bad or out-of-limit joints, a start tilted too far."""
    tol = obj.upright_tolerance_rad if config.tolerance_rad is None else config.tolerance_rad
    if not (math.isfinite(tol) and 0.0 < tol < 0.5 * math.pi):
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"upright tolerance must be in (0, pi/2) rad, got {tol}")
    q_grasp = finite_vector(q_grasp, "q_grasp", 7, STAGE, ErrorCode.INVALID_JOINTS)
    lo, hi = np.asarray(ctx.wam.q_lower), np.asarray(ctx.wam.q_upper)
    reason = limit_violation(q_grasp, lo, hi, 1e-6, ctx.wam.arm_joint_names)
    if reason:
        raise PlanningError(STAGE, ErrorCode.START_OUT_OF_LIMITS, f"q_grasp: {reason}")
    q_grasp = np.clip(q_grasp, lo, hi)  # encoder rounding
    T_wo = obj.T_world_object(object_theta_rad) if T_world_object is None else \
        np.asarray(T_world_object, dtype=float)
    if tilt_of_pose(T_wo) > tol:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"the object is tilted {math.degrees(tilt_of_pose(T_wo)):.2f} deg at "
                            f"the start, beyond the tolerance {math.degrees(tol):.2f} deg")
    return tol, q_grasp, T_wo


def _prepare(ctx: PlanningContext, dest: Destination, held: HeldObject, upright: UprightConstraint,
             checker: CollisionChecker, q_grasp: np.ndarray, config: TransportConfig, seed: int,
             query: _Query, counts: dict[str, int], closure: GraspClosure) -> _Problem:
    """Steps 1-3 of the module docstring up to the search: lift, goals, roots, greedy carry,
    task-space sampler. A goal is one where the hand can also let go: its fingers open from
    ``closure`` without touching the world (issue 13: releases went 7-10 mm into the cabinet
    base and the counter)."""
    fk = GraspFrameFK(ctx.wam.model)

    def lift_valid(q: np.ndarray) -> bool:
        return checker.is_valid(q, held=held, hand_may_touch=())

    def valid(q: np.ndarray) -> bool:
        return checker.is_valid(q, held=held, hand_may_touch=(), carried=True)

    if not lift_valid(q_grasp):
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the grasp configuration collides with the object held: "
                            f"{checker.first_collision(q_grasp, held=held)}")
    lift = vertical_lift(ctx.wam, q_grasp, config.lift_height_m, config.lift_step_m, lift_valid,
                         config.max_step_rad)
    if not valid(lift[-1]):
        clear = checker.fcl.held_clearance(lift[-1], held)
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the lift ({len(lift) - 1} steps) leaves {held.name!r} "
                            f"{clear * 1e3:.2f} mm from the world, inside the held clearance "
                            f"{HELD_CLEARANCE_M * 1e3:g} mm, or touching the arm: "
                            f"{checker.first_collision(lift[-1], held=held, carried=True)}")
    query.report(0.05, f"lifted by {len(lift) - 1} steps")
    def releasable(q: np.ndarray) -> bool:
        return valid(q) and not ctx.finger_closure.opening_blocked(
            fk.T_world_grasp(q), closure, ignore_objects=(held.name,))

    goals, solutions = goal_configurations(ctx, dest, held, releasable, lift[-1], config, seed,
                                           counts, query.poll)
    steer = ConstrainedSteer(upright, valid, config.max_step_rad, config.edge_check_rad)
    roots = raised_goals(ctx, steer, goals, config.place_height_m, config.ik_free_step_rad,
                         query.poll)
    query.report(0.15, f"{len(goals)} goal configurations")

    def goals_near(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        near = nearest_goals(ctx, solutions, releasable, q, _END_GOALS, query.poll)
        return near, raised_goals(ctx, steer, near, config.place_height_m,
                                  config.ik_free_step_rad, query.poll)

    walk = carry_chain(ctx, held, steer, lift[-1], roots, config, goals_near) \
        if config.greedy_carry else CarryWalk(lift[-1:], False)
    if walk.goal is not None:  # a goal near where the walk stopped: one of the query's too
        goals, roots = np.vstack([goals, walk.goal]), np.vstack([roots, walk.root])
    chain, chain_done = walk.path, walk.done
    counts["greedy_carry"] = int(chain_done)
    query.report(0.25, "greedy carry " + ("reached the destination" if chain_done else "stopped"))
    sampler = carry_sampler(ctx, held, valid, lift[-1], roots, config) \
        if config.task_space_bias > 0.0 else None
    return _Problem(held, upright, valid, lift_valid, checker, steer, lift, goals, roots, chain,
                    chain_done, sampler, closure.hand_shape)


def _attempt(ctx: PlanningContext, pb: _Problem, planned: np.ndarray, rng: np.random.Generator,
             config: TransportConfig, query: _Query, counts: dict[str, int],
             checks0: int) -> TransportResult | None:
    """Shortcut a path from the lift's top to a root, add the lift and the descent, verify it
    densely; the result, or None if it fails verification."""
    planned = shortcut(pb.steer, planned, rng, config.shortcut_iterations, query.stop)
    query.report(0.9, f"shortcut to {len(planned)} points")
    k = int(np.argmin(np.max(np.abs(pb.roots - planned[-1]), axis=1)))
    tail = pb.goals[k:k + 1] if np.any(pb.roots[k] != pb.goals[k]) else pb.goals[:0]  # descent
    checked = verified_path(np.vstack([pb.lift, planned[1:], tail]), pb.upright, pb.valid,
                            config.max_step_rad, config.check_step_rad, rng, query.stop,
                            near=pb.checker.near_obstacle, lift_rows=len(pb.lift),
                            lift_valid=pb.lift_valid)
    if checked is None:
        return None
    path, worst, repairs, n_lift = checked
    counts["repairs"] = counts.get("repairs", 0) + repairs
    T_goal = GraspFrameFK(ctx.wam.model).T_world_grasp(path[-1]) @ pb.held.T_grasp_object
    counts["collision_checks"] = pb.checker.checks - checks0
    counts["projected_steps"] = pb.steer.steps
    query.report(1.0, f"path of {len(path)} points, max tilt {math.degrees(worst):.2f} deg")
    return TransportResult(path, pb.held.T_grasp_object, path[-1].copy(), T_goal,
                           time.perf_counter() - query.t0, worst, n_lift, counts,
                           dict(pb.hand_shape))


def plan_transport(ctx: PlanningContext, q_grasp: np.ndarray, object_name: str,
                   object_theta_rad: float, destination: str = "", *,
                   config: TransportConfig | None = None, seed: int = 0,
                   T_world_object: np.ndarray | None = None,
                   should_stop: Callable[[], bool] | None = None,
                   progress: Progress | None = None) -> TransportResult:
    """Plan a path carrying ``object_name`` upright from q_grasp into ``destination``.

    Args:
        q_grasp: (7,) grasp configuration [rad]; the hand holds the object there.
        object_theta_rad: yaw of the object on its pivot at grasp time [rad].
        destination: scene destination name ('' = the scene's default task's).
        T_world_object: the object's pose at grasp time (4x4) when it is not on its pivot at
            ``object_theta_rad`` (e.g. a measured pose); its tilt must be within tolerance.
        seed: seeds goal sampling and the planner; a query that finishes within its time limit
            is repeatable for a seed.
        should_stop: polled (every <= 50 ms) while planning and at every phase boundary; True
            raises ``PlanningCanceled``.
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
    tol, q_grasp, T_wo = _checked_start(ctx, obj, q_grasp, object_theta_rad, T_world_object,
                                        config)
    held = held_object(ctx.wam, ctx.scene, obj, q_grasp, T_wo)
    # The hand holds the object with its fingers where they stopped on it (the reach's grasp
    # closure, computed again from the same grasp), not in a fixed 'closed' fist.
    fk = GraspFrameFK(ctx.wam.model)
    closure = ctx.finger_closure.close(fk.T_world_grasp(q_grasp), object_name, T_wo)
    if not closure.clear:
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the fingers cannot close on {object_name!r} at the grasp "
                            f"configuration without touching the world: {closure.blocked_by}")
    checker = ctx.holding_checker_for(closure.hand_shape)
    checks0 = checker.checks
    upright = UprightConstraint(ctx.wam, held.T_grasp_object, tol, config.margin)
    query = _Query(t0, config.time_limit_s, should_stop, progress)
    counts: dict[str, int] = {"attempts": 0}
    pb = _prepare(ctx, dest, held, upright, checker, q_grasp, config, seed, query, counts,
                  closure)
    query.last_iteration_report = time.perf_counter()
    for attempt in range(config.max_attempts):
        if query.stop():  # the time limit (a cancel raises in report)
            break
        counts["attempts"] = attempt + 1
        rng = np.random.default_rng([seed, attempt])
        planned = pb.chain if pb.chain_done and attempt == 0 else \
            cbirrt(pb.steer, pb.lift[-1], pb.roots, rng, query.stop, sample=pb.sampler,
                   start_path=pb.chain, on_iteration=query.on_iteration)
        query.report(0.8, "path found" if planned is not None else "no path")
        if planned is None:
            break
        result = _attempt(ctx, pb, planned, rng, config, query, counts, checks0)
        if result is not None:
            return result
        query.report(0.25, f"attempt {attempt + 1}: the path failed dense verification; "
                           "replanning")
    raise _no_path(object_name, dest.name, time.perf_counter() - t0, config, counts["attempts"],
                   len(pb.goals))


def _no_path(object_name: str, dest_name: str, elapsed_s: float, config: TransportConfig,
             attempts: int, n_goals: int) -> PlanningError:
    """The error of a query whose attempts found no verified path within ``elapsed_s``."""
    # Out of time is TIMEOUT (a bigger budget may help); giving up earlier is PLANNING_FAILED.
    code = ErrorCode.TIMEOUT if elapsed_s >= 0.95 * config.time_limit_s else \
        ErrorCode.PLANNING_FAILED
    return PlanningError(STAGE, code,
                         f"no upright path for {object_name!r} to {dest_name!r} within "
                         f"{elapsed_s:.1f} s (limit {config.time_limit_s:.1f} s; "
                         f"{attempts} attempt(s), {n_goals} goal configurations)")
