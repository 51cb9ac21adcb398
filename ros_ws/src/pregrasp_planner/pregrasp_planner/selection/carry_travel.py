"""How far the base joint J1 must turn to carry the object from a grasp to its destination.

Why this exists: the WAM reaches most grasp poses in two shoulder families, a "main" one and
its twin with J1 turned by about pi and J2 negated. Both are fine for grasping, and the payload
metric cannot tell them apart, but from a twin the destination is often only reachable by
swinging J1 through 4 rad with the object held upright behind the arm: on the skillet scenes the
transport planner timed out (60 s) from every such grasp and took ~0.3 s from the main family.
J1 cannot wrap (its range is 0.54..5.74 rad, herb.md §4), and leaving the shoulder branch with the object upright
passes a singularity, so the J1 travel to the nearest destination IK solution in the same
shoulder branch is a cheap, purely kinematic predictor of a long, hard transport.

The same holds for the elbow: a grasp with the elbow bent the other way (J4 short of full
stretch) can reach the destination only through the stretched, singular arm. On skillet_counter
(issue 13's raised handle) every sampled grasp in that branch at 50-80 deg failed its transport
in 3 s (10 of 10) and every one in the other branch succeeded (20 of 20, 0.4 s), so a
destination solution counts only in the same shoulder and elbow branch
(:mod:`..kinematics.branches`). The wrist branch is left free: grasps of both wrist branches
succeeded in that sample.

A destination solution counts only where the held object fits: clear of the world by the held
clearance, as the transport's goals must be (the object raised off the surface as the transport
raises its goals), with the hand in its 'closed' preshape, the fingers curled a little further
than where they stop on the handle, towards the object, not the world. In the grid at d9a6347
selection, which then kept solutions whatever they hit, chose a grasp of the watering can at
180 deg (seed 3) whose every placement in the plant's region collided: the transport refused
it (GOAL_IN_COLLISION) where direct grasping succeeded.

Grasps are fixed in the object frame, so the destination solutions of each grasp do not depend
on the object's orientation: selection computes them once per query.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from pregrasp_planner.collision.held import held_object_in_grasp
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.kinematics.branches import elbow_stretch_rad, ik_branches
from pregrasp_planner.planners.transport.goals import clear_of_surface

__all__ = ["DestinationSolutions", "destination_solutions", "j1_travel_rad"]


@dataclass(frozen=True, eq=False)
class DestinationSolutions:
    """Per grasp index: the IK solutions (k_g, 7) [rad] that hold the object upright on a grid
    of the destination region with the held object clear of the world (module doc)."""

    configurations: tuple[np.ndarray, ...]
    elbow_stretch_rad: float  # J4 [rad] of the stretched arm: the elbow branches' boundary

    def sorted_j1(self, grasp_index: int, upper: bool, elbow_out: bool) -> np.ndarray:
        """Ascending J1 values [rad] of grasp ``grasp_index``'s solutions in the shoulder branch
        J2 >= 0 (``upper``) or J2 < 0 and the elbow branch J4 >= the stretch (``elbow_out``)
        or below; sorted on first use and kept (selection asks for them at every
        orientation)."""
        key = (int(grasp_index), bool(upper), bool(elbow_out))
        table = self.__dict__.setdefault("_sorted_j1", {})  # frozen: no attribute to assign
        if key not in table:
            D = self.configurations[key[0]]
            b = ik_branches(D, self.elbow_stretch_rad)
            table[key] = np.sort(D[(b[:, 0] == key[1]) & (b[:, 1] == key[2]), 0])
        return table[key]


def destination_solutions(ctx: PlanningContext, object_name: str, destination: str,
                          T_world_grasp: np.ndarray, theta_rad: float, *,
                          samples_per_axis: int = 3, ik_free_step_rad: float = 0.2,
                          poll: Callable[[], None] | None = None) -> DestinationSolutions:
    """Collision-free IK solutions putting the object in ``destination`` ('' = the scene's)
    for each grasp (module doc).

    Args:
        T_world_grasp: (g, 4, 4) grasp-frame poses with the object at ``theta_rad`` [rad]
            (the grasp set; only their pose relative to the object matters).
        samples_per_axis: grid count on every non-degenerate coordinate of the region.
        poll: called before every grasp's IK (a cancel check that raises; thousands of grasps
            take seconds).
    """
    obj = ctx.object(object_name, "selection")
    dest = ctx.destination(destination, "selection")
    T_world_object = obj.T_world_object(theta_rad)
    # Object poses, upright by construction, off the surface by the held clearance.
    D = clear_of_surface(ctx, dest, dest.region.grid(samples_per_axis))
    checker = ctx.holding_checker  # the 'closed' hand (module doc)
    per_grasp = []
    for T in np.asarray(T_world_grasp, dtype=float):
        if poll is not None:
            poll()
        T_object_grasp = np.linalg.inv(T_world_object) @ T
        sols = ctx.ik.solve_batch(D @ T_object_grasp, free_step_rad=ik_free_step_rad)
        Q = np.concatenate([np.zeros((0, 7))] + [s for s in sols if len(s)])
        held = held_object_in_grasp(ctx.scene, obj, np.linalg.inv(T_object_grasp))
        fits = [checker.is_valid(q, held=held, carried=True) for q in Q]
        per_grasp.append(Q[np.array(fits, dtype=bool)] if len(Q) else Q)
    return DestinationSolutions(tuple(per_grasp), elbow_stretch_rad(ctx.ik.params))


def j1_travel_rad(Q: np.ndarray, grasp_indices: np.ndarray,
                  solutions: DestinationSolutions) -> np.ndarray:
    """(n,) least |J1 change| [rad] from each grasp configuration Q[i] (n, 7) to a destination
    solution of its grasp ``grasp_indices[i]`` in the same shoulder branch (sign of J2, J2 = 0
    counted as >= 0) and elbow branch (module doc); inf if there is none.

    Per grasp and branch the destination J1 values are sorted once (``solutions.sorted_j1``),
    and each configuration looks up its neighbours on either side: rounding is monotone, so the
    nearer of the two is the least |d - q1| over all d, the same float as the exhaustive
    minimum (thousands of configurations against thousands of solutions took ~0.3 s)."""
    Q = np.asarray(Q, dtype=float).reshape(-1, 7)
    grasp_indices = np.asarray(grasp_indices)
    travel = np.full(len(Q), math.inf)
    if len(Q) == 0:
        return travel
    b = ik_branches(Q, solutions.elbow_stretch_rad)
    # Rows grouped by (grasp, branch) with one sort: a loop of masks over every grasp would
    # cost grasps x rows (1000 grasps per region).
    group = 4 * grasp_indices.astype(np.int64) + 2 * (~b[:, 0]) + (~b[:, 1])
    order = np.argsort(group, kind="stable")
    keys, starts = np.unique(group[order], return_index=True)
    for key, rows in zip(keys.tolist(), np.split(order, starts[1:])):
        values = solutions.sorted_j1(key // 4, (key // 2) % 2 == 0, key % 2 == 0)
        if len(values) == 0:
            continue
        q1 = Q[rows, 0]
        right = np.searchsorted(values, q1)  # values[right - 1] < q1 <= values[right]
        below = np.abs(values[np.maximum(right - 1, 0)] - q1)
        above = np.abs(values[np.minimum(right, len(values) - 1)] - q1)
        travel[rows] = np.minimum(below, above)
    return travel
