"""Destination goals and carry heuristics of transport planning (:mod:`.planner`).

What :func:`.planner.plan_transport` plans between, and what seeds its CBiRRT search:

- :func:`goal_configurations`: valid IK solutions for object poses sampled in the destination
  region, start's IK branch first, nearest first (:func:`nearest_goals` of the
  :func:`destination_solutions`, which also finds goals near where a carry arrived);
  :func:`raised_goals`: the goal tree's roots, each goal raised by ``place_height_m`` so the
  path ends with a short vertical descent.
- Task-space carry heuristics: :func:`carry_chain`, the greedy lift-carry-lower walk through
  upright IK waypoints (often a complete path at once), and :func:`carry_sampler`, comfortable
  upright configurations over the route for CBiRRT to sample besides uniform ones.

Kept apart from the query flow (checks, lift, attempts, verification) in :mod:`.planner`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from wam_description.scene.model import Destination

from pregrasp_planner.collision.checker import HeldObject
from pregrasp_planner.collision.model import HELD_CLEARANCE_M
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.kinematics.branches import elbow_stretch_rad, ik_branches
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.kinematics.forward import GraspFrameFK
from pregrasp_planner.planners.transport.cbirrt import ConstrainedSteer
from pregrasp_planner.planners.transport.upright_constraint import Valid
from pregrasp_planner.planners.transport.config import STAGE, TransportConfig

__all__ = ["destination_solutions", "nearest_goals", "goal_configurations", "clear_of_surface",
           "raised_goals", "CarryWalk", "carry_chain", "carry_sampler", "ik_branch"]

Sampler = Callable[[np.random.Generator], "np.ndarray | None"]
_YAWS = np.linspace(-math.pi, math.pi, 12, endpoint=False)  # object yaws tried for carry poses


def ik_branch(ctx: PlanningContext, Q: np.ndarray) -> np.ndarray:
    """IK branch (k, 3) of configurations (k, 7): shoulder (q2 >= 0), elbow (q4 beyond full
    stretch), wrist (q6 >= 0) (:mod:`..kinematics.branches`). Changing branch means passing a
    singularity."""
    return ik_branches(Q, elbow_stretch_rad(ctx.ik.params))


def destination_solutions(ctx: PlanningContext, dest: Destination, held: HeldObject,
                          config: TransportConfig, seed: int,
                          poll: Callable[[], None] = lambda: None) -> np.ndarray:
    """IK solutions (k, 7) [rad] for ``config.goal_samples`` object poses sampled in the
    destination region (poses closer to the surface than the held clearance raised to it,
    where the region allows), unchecked; GOAL_UNREACHABLE when there are none. ``poll`` (the
    query's cancel and time-limit check, which raises) is called per IK chunk."""
    rng = np.random.default_rng(seed)
    poses = clear_of_surface(ctx, dest, dest.region.sample(rng, config.goal_samples)) \
        @ np.linalg.inv(held.T_grasp_object)
    solutions = ctx.ik.solve_batch(poses, free_step_rad=config.ik_free_step_rad, poll=poll)
    Q = np.concatenate([np.zeros((0, 7))] + [s for s in solutions if len(s)])
    if len(Q) == 0:
        raise PlanningError(STAGE, ErrorCode.GOAL_UNREACHABLE,
                            f"no IK solution puts {held.name!r} anywhere in destination "
                            f"{dest.name!r} ({config.goal_samples} sampled poses)")
    return Q


def nearest_goals(ctx: PlanningContext, solutions: np.ndarray, valid: Valid, q_ref: np.ndarray,
                  max_goals: int, poll: Callable[[], None] = lambda: None) -> np.ndarray:
    """The valid ones of ``solutions`` (k, 7), at most ``max_goals`` (m, 7), m >= 0: those in
    q_ref's IK branch first, nearest to q_ref first. ``poll`` is called per solution checked."""
    # Crossing a branch boundary with the object upright is a narrow passage, and the goals
    # nearest in joint space are often across one.
    flips = np.sum(ik_branch(ctx, solutions) != ik_branch(ctx, q_ref[None]), axis=1)
    kept = []
    for q in solutions[np.lexsort((np.linalg.norm(solutions - q_ref, axis=1), flips))]:
        poll()
        if valid(q):
            kept.append(q)
            if len(kept) == max_goals:
                break
    return np.array(kept).reshape(-1, 7)


def goal_configurations(ctx: PlanningContext, dest: Destination, held: HeldObject,
                        valid: Valid, q_start: np.ndarray, config: TransportConfig, seed: int,
                        counts: dict[str, int], poll: Callable[[], None] = lambda: None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(goals (m, 7), solutions (k, 7)) of a query: the :func:`nearest_goals` to q_start (at
    most ``max_goals``) of the :func:`destination_solutions`; typed errors when there are
    none."""
    Q = destination_solutions(ctx, dest, held, config, seed, poll)
    counts["ik_solutions"] = len(Q)
    kept = nearest_goals(ctx, Q, valid, q_start, config.max_goals, poll)
    if not len(kept):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"all {len(Q)} IK solutions putting {held.name!r} in destination "
                            f"{dest.name!r} collide")
    counts["goals"] = len(kept)
    return kept, Q


#: How far above the held clearance a goal puts the object's frame over the destination surface
#: [m]: a goal exactly at the clearance would fail it by rounding.
_GOAL_SLACK_M = 0.001


def clear_of_surface(ctx: PlanningContext, dest: Destination, T: np.ndarray) -> np.ndarray:
    """Object poses (k, 4, 4) sampled in ``dest.region``, those whose frame lies less than
    HELD_CLEARANCE_M (+ _GOAL_SLACK_M) above the destination surface raised to that height
    when the region reaches it (the carried object keeps the clearance, so such goals would
    only be refused; the object frame is its base, z = 0 on its support, so that is the
    object's lowest point when upright). The release drops it from there."""
    floor = ctx.scene.box(dest.surface).top_z + HELD_CLEARANCE_M + _GOAL_SLACK_M
    T = np.array(T, dtype=float)
    raised = T.copy()
    raised[:, 2, 3] = np.maximum(T[:, 2, 3], floor)
    inside = np.asarray(dest.region.contains(raised, tol=1e-9), dtype=bool).reshape(-1)
    T[inside] = raised[inside]
    return T


def raised_goals(ctx: PlanningContext, steer: ConstrainedSteer, goals: np.ndarray,
                 height_m: float, free_step_rad: float,
                 poll: Callable[[], None] = lambda: None) -> np.ndarray:
    """Goal tree roots (k, 7): each goal with the grasp frame raised ``height_m`` (the IK
    solution at the goal's own J3, its continuous neighbour) when that and the joint segment
    down to the goal (a near-straight vertical descent over a few cm) are valid; else the goal.
    ``poll`` (a cancel check that raises) is called per goal."""
    if height_m <= 0.0:
        return goals.copy()
    fk = GraspFrameFK(ctx.wam.model)
    T = np.array([fk.T_world_grasp(g) for g in goals])
    T[:, 2, 3] += height_m
    roots = goals.copy()
    for i, (g, sols) in enumerate(zip(goals, ctx.ik.solve_batch(
            T, free_step_rad=free_step_rad, q_seeds=goals, poll=poll))):
        poll()
        if len(sols) and float(np.max(np.abs(sols[0] - g))) <= 0.5 \
                and steer.upright.satisfied(sols[0]) and steer.edge_valid(g, sols[0]):
            roots[i] = sols[0]
    return roots


def _upright_poses(xyz: np.ndarray, yaws: np.ndarray) -> np.ndarray:
    """Object poses (len(yaws), 4, 4) upright at position xyz (3,) with the given yaws."""
    T = np.repeat(np.eye(4)[None], len(yaws), axis=0)
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = (np.cos(yaws), -np.sin(yaws),
                                                      np.sin(yaws), np.cos(yaws))
    T[:, :3, 3] = xyz
    return T


def _object_positions(ctx: PlanningContext, held: HeldObject, Q: np.ndarray) -> np.ndarray:
    """Object positions (k, 3) [m] at configurations Q (k, 7), the object held."""
    fk = GraspFrameFK(ctx.wam.model)
    return np.array([(fk.T_world_grasp(q) @ held.T_grasp_object)[:3, 3] for q in Q])


@dataclass(frozen=True)
class CarryWalk:
    """The greedy carry's walk.

    Attributes:
        path: (k, 7) walk from q_start [rad] (row 0 = q_start).
        done: whether it reached a root (its last row).
        goal, root: (7,) the goal and root it reached when they are not among the roots it was
            given (from ``goals_near``), else None.
    """

    path: np.ndarray
    done: bool
    goal: np.ndarray | None = None
    root: np.ndarray | None = None


def carry_chain(ctx: PlanningContext, held: HeldObject, steer: ConstrainedSteer,
                q_start: np.ndarray, roots: np.ndarray, config: TransportConfig,
                goals_near: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
                ) -> CarryWalk:
    """Greedy lift-carry-lower: constrained walks through IK solutions for the object upright
    at waypoints straight up from the start (every 5 cm) to ``carry_clearance_m`` above the
    higher end, then across towards the destination (every 10 cm), then to the nearest roots.
    Per waypoint (12 yaws) the 3 solutions nearest to the previous one (short walks) and the 2
    most comfortable (largest joint-limit margin: a way out of a wrist-limit corner) are tried.

    ``goals_near(q) -> (goals, roots)`` (k, 7) each: goals (and their roots) nearest to where
    the walk stopped, tried when it can go no further: no waypoint solution can be walked to,
    or none of the 5 nearest roots from over the destination. The roots are ordered by the
    start's IK branch, and a carry often passes the wrist singularity on its way (a grasp with
    q6 near 0): in 9 of 12 skillet_counter transports it arrived a wrist flip (~3 rad of q5
    and q6) from every root, and CBiRRT's path (7.2 rad after shortcuts) was nearly three
    times the walk to a goal near its end (2.6 rad)."""
    ends = _object_positions(ctx, held, np.vstack([q_start, roots]))
    p0, p1 = ends[0], ends[1:].mean(axis=0)
    height = max(p0[2], p1[2]) + config.carry_clearance_m
    n_up = max(1, int(math.ceil((height - p0[2]) / 0.05)))
    n_over = max(1, int(math.ceil(float(np.linalg.norm(p1[:2] - p0[:2])) / 0.1)))
    waypoints = [np.array([*p0[:2], p0[2] + (height - p0[2]) * k / n_up])
                 for k in range(1, n_up + 1)]
    waypoints += [np.array([*(p0[:2] + (p1[:2] - p0[:2]) * k / n_over), height])
                  for k in range(1, n_over + 1)]
    T_object_grasp = np.linalg.inv(held.T_grasp_object)
    lo, hi = np.asarray(ctx.wam.q_lower), np.asarray(ctx.wam.q_upper)
    path, q = [q_start], q_start
    for xyz in waypoints:
        sols = np.concatenate([np.zeros((0, 7))] + ctx.ik.solve_batch(
            _upright_poses(xyz, _YAWS) @ T_object_grasp, free_step_rad=config.ik_free_step_rad))
        margin = np.min(np.minimum(sols - lo, hi - sols), axis=1)
        tries = list(np.argsort(np.linalg.norm(sols - q, axis=1))[:3])
        tries += [k for k in np.argsort(-margin)[:2] if k not in tries]
        for k in tries:
            seg = steer.connect(q, sols[k], 400)
            if seg is not None:
                path += list(seg)
                q = sols[k]
                break
        else:
            return _down_to_goals_near(steer, path, goals_near)
    down = _walk_down(steer, path[-1], roots, 5)
    if down is not None:
        return CarryWalk(np.array(path + list(down[1])), True)
    return _down_to_goals_near(steer, path, goals_near)


def _walk_down(steer: ConstrainedSteer, q: np.ndarray, roots: np.ndarray,
               at_most: int) -> tuple[int, np.ndarray] | None:
    """(index, walk) of the nearest of ``roots`` (k, 7) a constrained walk from q reaches,
    trying the ``at_most`` nearest; None if none."""
    for k in np.argsort(np.linalg.norm(roots - q, axis=1))[:at_most]:
        seg = steer.connect(q, roots[k], 400)
        if seg is not None:
            return int(k), seg
    return None


def _down_to_goals_near(steer: ConstrainedSteer, path: list[np.ndarray],
                        goals_near: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None
                        ) -> CarryWalk:
    """The walk ``path`` where it stopped, continued to the nearest root of ``goals_near`` it
    can be walked to, if any."""
    if goals_near is not None:
        goals, roots = goals_near(path[-1])
        down = _walk_down(steer, path[-1], roots, len(roots))
        if down is not None:
            k, seg = down
            return CarryWalk(np.array(path + list(seg)), True, goals[k], roots[k])
    return CarryWalk(np.array(path), False)


def carry_sampler(ctx: PlanningContext, held: HeldObject, valid: Valid, q_start: np.ndarray,
                  roots: np.ndarray, config: TransportConfig) -> Sampler:
    """Sampler ``sample(rng) -> (7,) | None`` for :func:`cbirrt`.

    Uniform joint samples mostly put the hand under a surface or into a joint-limit corner
    (the transport's ends tend to sit at a wrist limit: the payload metric likes them there).
    This returns first "milestones": the most comfortable (largest joint-limit margin) valid IK
    solution in the start's branch for the object upright 0.5 and 1 x ``carry_height_m`` above
    the higher end, over the start, the midpoint and the destination (best 2 of 12 yaws each);
    then, with probability ``task_space_bias``, the most comfortable IK solution (start's or
    goals' branch) for a random upright pose in the box over both ends; else None (uniform)."""
    ends = _object_positions(ctx, held, np.vstack([q_start, roots]))
    box_lo = np.array([*(ends[:, :2].min(axis=0) - config.carry_margin_m), ends[:, 2].min()])
    box_hi = np.array([*(ends[:, :2].max(axis=0) + config.carry_margin_m),
                       ends[:, 2].max() + config.carry_height_m])
    T_object_grasp = np.linalg.inv(held.T_grasp_object)
    lo, hi = np.asarray(ctx.wam.q_lower), np.asarray(ctx.wam.q_upper)
    start_branch = ik_branch(ctx, q_start[None])
    goal_branches = np.unique(ik_branch(ctx, roots), axis=0)

    def comfortable(xyz: np.ndarray, yaws: np.ndarray, branches: np.ndarray,
                    check: bool, keep: int) -> list[np.ndarray]:
        sols = np.concatenate([np.zeros((0, 7))] + ctx.ik.solve_batch(
            _upright_poses(xyz, yaws) @ T_object_grasp, free_step_rad=config.ik_free_step_rad))
        in_branch = np.any(np.all(ik_branch(ctx, sols)[:, None] == branches[None], axis=2), axis=1)
        sols = sols[in_branch]
        margin = np.min(np.minimum(sols - lo, hi - sols), axis=1)
        best: list[np.ndarray] = []
        for k in np.argsort(-margin, kind="stable"):
            if len(best) == keep:
                break
            if not check or valid(sols[k]):
                best.append(sols[k])
        return best

    queue: list[np.ndarray] = []
    top = ends[:, 2].max()
    for xy in (ends[0, :2], 0.5 * (ends[0, :2] + ends[1:, :2].mean(axis=0)),
               ends[1:, :2].mean(axis=0)):
        for dz in (0.5 * config.carry_height_m, config.carry_height_m):
            queue += comfortable(np.array([*xy, top + dz]), _YAWS, start_branch, True, 2)

    def sample(rng: np.random.Generator) -> np.ndarray | None:
        if queue:
            return queue.pop(0)
        if rng.random() >= config.task_space_bias:
            return None
        branches = start_branch if rng.random() < 0.5 else goal_branches
        found = comfortable(rng.uniform(box_lo, box_hi), rng.uniform(-math.pi, math.pi, 1),
                            branches, False, 1)
        return found[0] if found else None

    return sample
