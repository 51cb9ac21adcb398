"""The referee's caging test: is a handle inside the cage the hand's palm and curled fingers
enclose (for a pivoting object), measured on pinocchio's model of the hand, not the planner's."""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from pregrasp_referee.collision_world import (CollisionWorld, coal_geometry, coal_transform,
                                              urdf_tree)
from wam_description.models import HAND_BASE_FRAME


class CageTest:
    """Independent caging test of one hand preshape (Diankov-style, for a pivoting object).

    The cage is the cross-section the palm and the curled fingers enclose, in the plane through
    ``bh_grasp`` normal to its x axis (the F1/F2 spread axis; the fingers close in y-z). Its
    polygon is the 2-D convex hull of the finger skeletons projected on that plane: the origin of
    every link frame from each ``bh_finger{k}_tip`` up to ``bh_base`` (knuckles and joints) and
    the tip itself, taken from full-model FK. A handle is *in the cage* when its axis segment
    pierces that plane inside the polygon.
    """

    def __init__(self, world: CollisionWorld) -> None:
        self.world = world
        model, data = world.model, world.model.createData()
        pin.framesForwardKinematics(model, data,
                                    world.wam.arm_q_to_full_q(world.wam.q_home, world.preshape))
        T_grasp_world = np.linalg.inv(data.oMf[world.grasp_fid].homogeneous)
        parent, _ = urdf_tree(world.wam.urdf)
        points = []
        tips = [f"bh_finger{k}_tip" for k in (1, 2, 3) if model.existFrame(f"bh_finger{k}_tip")]
        if not tips:
            raise RuntimeError("no bh_finger{k}_tip frames: cannot build the cage")
        for tip in tips:
            link = tip
            while link is not None and link != HAND_BASE_FRAME:
                p = T_grasp_world @ data.oMf[model.getFrameId(link)].homogeneous
                points.append(p[1:3, 3])
                link = parent.get(link)
        self.polygon = np.array(points)
        hull = ConvexHull(self.polygon)
        self.equations = hull.equations  # unit normals: n . (y, z) + c <= 0 inside

    def handle_offset(self, T_world_grasp: np.ndarray, T_world_handle: np.ndarray,
                      kind: str, dims: Sequence[float]) -> float:
        """How far [m] the handle axis pierces the cage plane outside the polygon (<= 0 = caged;
        inf if the axis is parallel to the plane; the overshoot along the bar if it misses it)."""
        T = np.linalg.inv(T_world_grasp) @ T_world_handle
        if kind == "box":
            ax = int(np.argmax(dims))
            a, half = T[:3, ax], 0.5 * dims[ax]
        elif kind in ("cylinder", "capsule"):
            a, half = T[:3, 2], 0.5 * dims[1]
        else:
            a, half = T[:3, 2], 0.0
        c = T[:3, 3]
        if abs(a[0]) < 1e-6:
            return math.inf
        s = -c[0] / a[0]
        if abs(s) > half:
            return abs(s) - half + 1e-3  # the bar ends before it reaches the fingers' plane
        p = c + s * a
        return float(np.max(self.equations[:, :2] @ p[1:3] + self.equations[:, 2]))

    def hand_distances(self, prims: Iterable[tuple[object, np.ndarray]]) -> np.ndarray:
        """Signed distances [m] (hand shape x primitive) for prims (Primitive, T_world_prim),
        hand at the last ``world.place``; negative = penetration."""
        gm, gd = self.world.gm, self.world.gd
        hand = [(gm.geometryObjects[g].geometry, coal_transform(gd.oMg[g].homogeneous))
                for g in self.world.hand_ids]
        out = []
        for prim, T in prims:
            geom, tf = coal_geometry(prim.kind, prim.dims), coal_transform(T)
            out.append([coal.distance(hg, htf, geom, tf, coal.DistanceRequest(),
                                      coal.DistanceResult()) for hg, htf in hand])
        return np.array(out)
