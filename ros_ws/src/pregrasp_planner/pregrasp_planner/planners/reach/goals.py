"""The goals of a reach (:mod:`.planner`): the caller's goal configurations, checked, or
collision-free IK solutions sampled in the object's grasp regions (module docstring there).

A region goal is kept only if the hand can also close there around the object (the 'closed'
hand and the held object collision-free, and the fingers' sweep to the object clear of the
world), so that the grasp it reaches can be carried. A caller's goal configuration is kept only
if the fingers can close there too.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pregrasp_planner.collision.held import held_object
from pregrasp_planner.config_checks import limit_violation
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.kinematics.forward import GraspFrameFK
from pregrasp_planner.planners.reach.config import (AVOID_GRASP_ANGLE_RAD, AVOID_GRASP_POSITION_M,
                                                    MAX_GOAL_CONFIGURATIONS, STAGE, ReachConfig)

__all__ = ["sample_region_goals", "configuration_goals", "checked_goal_array", "out_of_limits",
           "collision_text", "without_grasps_of"]

FloatArray = NDArray[np.float64]


def out_of_limits(ctx: PlanningContext, q: FloatArray, tol_rad: float) -> str:
    """'' if q is within the joint limits (+- tol_rad), else which joint is out and where."""
    return limit_violation(q, ctx.wam.q_lower, ctx.wam.q_upper, tol_rad, ctx.wam.arm_joint_names)


def collision_text(ctx: PlanningContext, q: FloatArray, object_name: str) -> str:
    """Names of a colliding shape pair at q, for messages (pairs with the world first, then
    with the object being grasped)."""
    pair = ctx.checker.first_collision(q, ignore_objects=(object_name,)) or \
        ctx.checker.first_collision(q)
    if pair is None:  # the C++ check's margin: closer than CONTACT_MARGIN_M, not touching
        return f"the arm is within the contact margin of {object_name!r} or the world"
    return " and ".join(pair)


def sample_region_goals(ctx: PlanningContext, object_name: str, theta_rad: float,
                        config: ReachConfig, rng: np.random.Generator,
                        counts: dict[str, int],
                        poll: Callable[[], None] = lambda: None) -> FloatArray:
    """Collision-free IK solutions (k, 7) for grasp poses sampled in the object's grasp regions
    at yaw ``theta_rad`` (the object must already be placed there in ``ctx.checker``).

    ``poll`` is called per pose, IK chunk and solution (the reach's cancel and deadline check,
    which raises: this sampling took 13-15 s of CPU on the skillet scenes while every held
    check built its own geometry; 0.15-0.2 s on skillet_counter since the checker moves the
    held object instead).
    Raises GOAL_UNREACHABLE when no sampled pose has an IK solution, GOAL_IN_COLLISION when the
    hand or every solution collides.
    """
    obj = ctx.object(object_name, STAGE)
    regions = obj.grasp_regions_world(theta_rad)
    per_region = -(-config.region_goal_samples // len(regions))  # ceil
    poses = np.concatenate([r.sample(rng, per_region) for r in regions])[:config.region_goal_samples]
    checker = ctx.checker
    free = [T for T in poses
            if not (poll() or checker.hand_collides(T))]
    counts["grasp_poses"] = len(poses)
    if not free:
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"the hand collides with the world at all {len(poses)} grasp poses "
                            f"sampled in the grasp regions of {object_name!r}")
    solutions = ctx.ik.solve_batch(np.array(free), free_step_rad=config.ik_free_step_rad,
                                   poll=poll)
    Q = np.concatenate([s for s in solutions if len(s)] or [np.zeros((0, 7))])
    pose_of = np.repeat(np.arange(len(free)), [len(s) for s in solutions])
    counts["ik_solutions"] = len(Q)
    if len(Q) == 0:
        raise PlanningError(STAGE, ErrorCode.GOAL_UNREACHABLE,
                            f"no IK solution for any of {len(free)} collision-free grasp poses "
                            f"in the grasp regions of {object_name!r}")
    valid = np.array([not poll() and checker.is_valid(q) for q in Q])
    if not np.any(valid):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"all {len(Q)} IK solutions for the grasp regions of "
                            f"{object_name!r} collide")
    Q, pose_of = Q[valid], pose_of[valid]
    # A region goal is a grasp only if the hand can close there holding the object (without
    # this, the baseline reached grasps whose closed fingers hit the table and failed at the
    # start of transport).
    closed = ctx.holding_checker
    T_world_object = obj.T_world_object(theta_rad)
    holdable = np.array([not poll() and closed.is_valid(
        q, held=held_object(ctx.wam, ctx.scene, obj, q, T_world_object)) for q in Q])
    counts["not_holdable"] = int(np.count_nonzero(~holdable))
    if not np.any(holdable):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"none of the {len(Q)} collision-free grasps of {object_name!r} "
                            "leaves room to close the hand")
    Q, pose_of = Q[holdable], pose_of[holdable]
    # ... and only if the fingers can close there on the object without sweeping through the
    # world (issue 13, item 2): asked once per grasp pose, of the poses with solutions left.
    blocked = {int(i): ctx.finger_closure.close(free[int(i)], object_name,
                                                T_world_object).blocked_by
               for i in np.unique(pose_of) if not poll()}
    closes = np.array([not blocked[int(i)] for i in pose_of], dtype=bool)
    counts["hand_cannot_close"] = sum(1 for why in blocked.values() if why)
    if not np.any(closes):
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"at none of the {len(blocked)} grasp poses with holdable solutions "
                            f"can the fingers close on {object_name!r} without touching the "
                            f"world ({next(iter(blocked.values()))})")
    Q = Q[closes]
    if len(Q) > config.max_goals:  # a seeded subset, in the original order
        Q = Q[np.sort(rng.choice(len(Q), config.max_goals, replace=False))]
    return Q


def configuration_goals(ctx: PlanningContext, goals: ArrayLike, object_name: str,
                         config: ReachConfig, poll: Callable[[], None] = lambda: None,
                         T_world_object: np.ndarray | None = None
                         ) -> tuple[FloatArray, NDArray[np.intp]]:
    """Valid goals (k, 7) (clipped onto the limits) and their rows in the caller's array;
    ``poll`` (the cancel and deadline check, which raises) is called per goal. With
    ``T_world_object`` (the object's pose: the goals are grasps of it), a goal is valid only if
    the fingers can also close there on the object without touching the world."""
    G = checked_goal_array(goals)
    tol = config.limit_tolerance_rad
    fk = GraspFrameFK(ctx.wam.model) if T_world_object is not None else None
    details, kept, n_collide = [], [], 0
    for i, q in enumerate(G):
        poll()
        reason = out_of_limits(ctx, q, tol)
        if not reason:
            q = np.clip(q, ctx.wam.q_lower, ctx.wam.q_upper)
            if ctx.checker.is_valid(q):
                blocked = "" if fk is None else ctx.finger_closure.close(
                    fk.T_world_grasp(q), object_name, T_world_object).blocked_by
                if not blocked:
                    kept.append(i)
                    if len(kept) == config.max_goals:
                        break
                    continue
                n_collide += 1
                reason = f"the closing fingers would touch the world ({blocked})"
            else:
                n_collide += 1
                reason = f"in collision ({collision_text(ctx, q, object_name)})"
        details.append(f"goal {i}: {reason}")
    if not kept:
        code = ErrorCode.GOAL_IN_COLLISION if n_collide else ErrorCode.INVALID_GOAL
        what = "collide" if n_collide == len(G) else "collide or are outside the joint limits"
        raise PlanningError(STAGE, code, f"all {len(G)} goal configurations {what}",
                            tuple(details))
    idx = np.array(kept)
    return np.clip(G[idx], ctx.wam.q_lower, ctx.wam.q_upper), idx


def without_grasps_of(ctx: PlanningContext, G: FloatArray, avoid_q: FloatArray,
                      T_world_object: np.ndarray, object_name: str) -> NDArray[np.bool_]:
    """Mask (k,) of the goals G (k, 7) that do not repeat the grasp of any avoided
    configuration (m, 7): their hand pose on the object (at ``T_world_object``) differs by
    more than AVOID_GRASP_POSITION_M or AVOID_GRASP_ANGLE_RAD. GOAL_IN_COLLISION when none is
    left."""
    fk = GraspFrameFK(ctx.wam.model)
    T_object_world = np.linalg.inv(T_world_object)
    avoided = np.array([T_object_world @ fk.T_world_grasp(q) for q in avoid_q])
    keep = np.ones(len(G), dtype=bool)
    for i, q in enumerate(G):
        T = T_object_world @ fk.T_world_grasp(q)
        far = np.linalg.norm(avoided[:, :3, 3] - T[:3, 3], axis=1)
        cos = (np.einsum("ij,nij->n", T[:3, :3], avoided[:, :3, :3]) - 1.0) / 2.0
        turn = np.arccos(np.clip(cos, -1.0, 1.0))
        keep[i] = not np.any((far <= AVOID_GRASP_POSITION_M) & (turn <= AVOID_GRASP_ANGLE_RAD))
    if not keep.any():
        raise PlanningError(STAGE, ErrorCode.GOAL_IN_COLLISION,
                            f"all {len(G)} goals grasp {object_name!r} where the reach was told "
                            f"not to (within {AVOID_GRASP_POSITION_M * 1e3:g} mm and "
                            f"{np.degrees(AVOID_GRASP_ANGLE_RAD):g} deg of {len(avoid_q)} "
                            "avoided grasp(s))")
    return keep


def checked_goal_array(goals: ArrayLike) -> FloatArray:
    """The caller's goal configurations as a (k, 7) finite array, 1 <= k <=
    ``MAX_GOAL_CONFIGURATIONS``; INVALID_GOAL otherwise (checked before any work)."""
    try:
        G = np.asarray(goals, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"goals are not numeric: {exc}") from None
    if G.ndim == 1 and G.size == 7:
        G = G[None]
    if G.ndim != 2 or G.shape[1] != 7 or len(G) == 0:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"goals must be a non-empty (k, 7) array, got shape {G.shape}")
    if len(G) > MAX_GOAL_CONFIGURATIONS:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"goals has {len(G)} configurations; at most "
                            f"{MAX_GOAL_CONFIGURATIONS} are allowed (1..{MAX_GOAL_CONFIGURATIONS})")
    if not np.all(np.isfinite(G)):
        bad = sorted(set(np.flatnonzero(~np.all(np.isfinite(G), axis=1)).tolist()))
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL, f"goals {bad} have non-finite values")
    return G
