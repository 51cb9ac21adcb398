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
    ``bh_grasp`` in which those fingers close. A finger is curled when its tip is nearer the
    palm axis (grasp z), by 5 mm or more, than its farthest joint is (the knuckle); an open
    finger lying flat, its tip the farthest point out, does not enclose anything.
    The plane is normal to whichever of the grasp frame's x and y axes the curled fingers'
    skeletons extend least along: x for the hook cage (F1/F2 beside each other, all three
    fingers closing in y-z), y when F1 and F2 are spread to face each other across x. Its
    polygon is the 2-D convex hull of the curled fingers' skeletons projected on that plane: the
    origin of every link frame from each ``bh_finger{k}_tip`` up to ``bh_base`` (knuckles and
    joints) and the tip itself, taken from full-model FK. A handle is *in the cage* when its
    axis segment pierces that plane inside the polygon.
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
            link, chain = tip, []
            while link is not None and link != HAND_BASE_FRAME:
                chain.append((T_grasp_world @ data.oMf[model.getFrameId(link)].homogeneous)[:3, 3])
                link = parent.get(link)
            # chain[0] is the tip; a curled finger's tip is back in from its farthest joint
            radii = np.hypot(*np.array(chain)[:, :2].T)
            if radii[0] < radii.max() - 0.005:
                points.extend(chain)
        if not points:
            raise RuntimeError(f"no curled finger in preshape {world.preshape!r}: no cage")
        skeleton = np.array(points)
        extent = skeleton.max(axis=0) - skeleton.min(axis=0)
        #: grasp-frame axis the cage plane is normal to (0: x, 1: y); the plane's two axes
        self.normal_axis = int(np.argmin(extent[:2]))
        self.plane_axes = (1 - self.normal_axis, 2)
        self.polygon = skeleton[:, self.plane_axes]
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
        c, n = T[:3, 3], self.normal_axis
        if abs(a[n]) < 1e-6:
            return math.inf
        s = -c[n] / a[n]
        if abs(s) > half:
            return abs(s) - half + 1e-3  # the bar ends before it reaches the fingers' plane
        p = c + s * a
        return float(np.max(self.equations[:, :2] @ p[list(self.plane_axes)]
                            + self.equations[:, 2]))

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
