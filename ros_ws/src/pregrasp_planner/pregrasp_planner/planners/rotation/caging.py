"""Caging grasps on an object's handle (Diankov et al. 2008, as used in paper Section III-A).

Precomputation, per object, in the OBJECT frame and without the arm: candidate hand poses
``T_object_grasp`` (the ``bh_grasp`` frame) come from a regular grid over the object's
``caging_region`` TSR; a candidate is kept if the hand in the 'cage' preshape

1. does not collide with any primitive of the object at rest (no penetration), and
2. blocks the handle: for every hand perturbation (the nominal pose plus +-``hand_offset_m``
   along and +-``hand_tilt_deg`` about each grasp-frame axis) and both pivot directions, the
   object is swept about its pivot axis in steps of ``sweep_step_deg``; the sweep must hit the
   hand (any object primitive touching any hand shape) while the handle point is still inside
   the cage volume, and the handle point must stay inside the cage volume at every step before.
   A sweep that reaches ``sweep_limit_deg`` untouched counts as an escape. The pivot
   perturbations ``pivot_perturbations_deg`` (2 and 5 deg) are checked explicitly too: at each,
   the handle is either still inside the cage volume or the sweep was blocked before it.

Definitions (grasp frame g = ``bh_grasp``: z out of the palm, x the F1/F2 spread axis, which
the caging regions align with the handle bar; y the closing direction, F1/F2 on -y, F3 on +y):

- handle point: the point of the handle's axis nearest to the nominal grasp origin (for a
  sphere or box handle, its centre), a material point of the object tracked through the sweep;
- cage volume: the axis-aligned box in g between the palm and the fingertips, from the 'cage'
  hand shapes: ``x`` within the outer faces of the fingers (+-0.041 m), ``y`` between the inner
  faces of the opposing proximal links (+-0.034 m), ``z`` from the palm face (-0.035 m) to the
  highest fingertip point (+0.062 m). A handle point outside it has left the hand: between the
  fingers and the palm is the only place the hand can push it from.

:func:`caging_cache_key` is a sha256 of everything the result depends on; the disk cache keyed
by it is :mod:`.caging_cache`.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from typing import Callable

import fcl
import numpy as np
import pinocchio as pin

from wam_description.models import GRASP_FRAME, WamModel, wam_collision_primitives
from wam_description.scene import ObjectModel
from wam_description.scene import geometry as geo

from pregrasp_planner.collision.fcl_backend import make_geometry
from pregrasp_planner.planners.rotation.config import CagingConfig

#: Bump when the test below changes, so stale cache files are never read.
ALGORITHM_VERSION = "caging-sweep-v1"
CAGE_PRESHAPE = "cage"


@dataclass(frozen=True)
class CageVolume:
    """Axis-aligned box in the grasp frame between palm and fingertips (module docstring) [m]."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def contains(self, p_grasp: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) in the grasp frame [m] lie inside (boundary included)."""
        p = np.asarray(p_grasp, dtype=float)
        return np.all((p >= np.asarray(self.lo) - 1e-12) & (p <= np.asarray(self.hi) + 1e-12),
                      axis=-1)


@dataclass(frozen=True, eq=False)
class CagingSet:
    """The caging grasps of one object, in its frame.

    Attributes:
        object_name: scene object name (informative; the key does not depend on it).
        key: sha256 cache key (:func:`caging_cache_key`).
        T_object_grasp: (n, 4, 4) poses of ``bh_grasp`` in the object frame [m].
        grid_index: (n, 6) integer grid coordinates of each grasp in the candidate grid;
            :meth:`neighbours` uses them.
        contact_angles_rad: (n, 2) pivot angles [rad] at which the object first touches the
            nominal hand turning negative (<= 0) and positive (>= 0): the play of the cage.
        num_candidates: candidates tested.
        cage_volume: the cage volume used.
    """

    object_name: str
    key: str
    T_object_grasp: np.ndarray
    grid_index: np.ndarray
    contact_angles_rad: np.ndarray
    num_candidates: int
    cage_volume: CageVolume

    def __len__(self) -> int:
        return int(self.T_object_grasp.shape[0])

    def neighbours(self, i: int) -> np.ndarray:
        """Indices of the grasps next to grasp ``i`` on the grid (Chebyshev distance 1)."""
        d = np.abs(self.grid_index - self.grid_index[i]).max(axis=1)
        return np.flatnonzero(d == 1)


# ------------------------------------------------------------------------- hand geometry
def hand_shapes_in_grasp_frame(wam: WamModel, preshape: str = CAGE_PRESHAPE
                               ) -> list[tuple[str, str, tuple[float, ...], np.ndarray]]:
    """(name, kind, dims, T_grasp_shape) of every shape rigid with the grasp frame (flange,
    F/T, palm, fingers at ``preshape``). FK at q = 0: these offsets do not depend on q."""
    model = wam.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    grasp_id = model.getFrameId(GRASP_FRAME)
    last_joint = model.frames[grasp_id].parentJoint
    T_grasp_world = np.linalg.inv(data.oMf[grasp_id].homogeneous)
    out = []
    for p in wam_collision_primitives(preshape):
        fid = model.getFrameId(p.parent)
        if model.frames[fid].parentJoint == last_joint:
            T = T_grasp_world @ data.oMf[fid].homogeneous @ p.T_link_shape
            out.append((p.name, p.kind, p.dims, T))
    return out


def cage_volume(shapes: list[tuple[str, str, tuple[float, ...], np.ndarray]]) -> CageVolume:
    """The cage volume (module docstring) from the hand shapes in the grasp frame."""
    boxes = {name: geo.primitive_aabb(kind, dims, T) for name, kind, dims, T in shapes}
    fingers = [b for n, b in boxes.items() if n.endswith(("_proximal", "_distal"))]
    proximal = [b for n, b in boxes.items() if n.endswith("_proximal")]
    palm = [b for n, b in boxes.items() if "palm" in n]
    if not fingers or not proximal or not palm:
        raise ValueError("hand shapes need a palm and proximal/distal finger links")
    x_half = max(max(abs(lo[0]), abs(hi[0])) for lo, hi in fingers)
    # Inner face of each proximal link: the side of its box nearer the approach axis.
    y_half = min(min(abs(lo[1]), abs(hi[1])) for lo, hi in proximal)
    z_lo = max(hi[2] for _, hi in palm)
    z_hi = max(hi[2] for _, hi in fingers)
    return CageVolume((-float(x_half), -float(y_half), float(z_lo)),
                      (float(x_half), float(y_half), float(z_hi)))


def handle_point(obj: ObjectModel, T_object_grasp: np.ndarray) -> np.ndarray:
    """Point (3,) of the handle axis nearest the grasp origin, object frame [m]."""
    prim = obj.handle_primitive
    c = prim.T_object_prim[:3, 3]
    g = np.asarray(T_object_grasp)[:3, 3]
    if prim.kind in ("cylinder", "capsule"):
        a = prim.T_object_prim[:3, 2]
        half = 0.5 * prim.dims[1]
        return c + a * float(np.clip(a @ (g - c), -half, half))
    return c.copy()


# ------------------------------------------------------------------------- the test
class CagingTester:
    """Hand-vs-object collision queries in the object frame (python-fcl), for one object."""

    def __init__(self, wam: WamModel, obj: ObjectModel, config: CagingConfig,
                 preshape: str = CAGE_PRESHAPE) -> None:
        self.obj = obj
        self.config = config
        shapes = hand_shapes_in_grasp_frame(wam, preshape)
        self.volume = cage_volume(shapes)
        self._hand = [(fcl.CollisionObject(make_geometry(k, d), fcl.Transform()), T)
                      for _, k, d, T in shapes]
        self._hand_manager = fcl.DynamicAABBTreeCollisionManager()
        self._hand_manager.registerObjects([o for o, _ in self._hand])
        self._hand_manager.setup()
        self._obj = [(fcl.CollisionObject(make_geometry(p.kind, p.dims), fcl.Transform()),
                      p.T_object_prim) for p in obj.geometry]
        self._obj_manager = fcl.DynamicAABBTreeCollisionManager()
        self._obj_manager.registerObjects([o for o, _ in self._obj])
        self._obj_manager.setup()
        self.perturbations = config.hand_perturbations()

    def _place(self, items: list, manager: fcl.DynamicAABBTreeCollisionManager,
               T: np.ndarray) -> None:
        for o, T_local in items:
            M = T @ T_local
            o.setTransform(fcl.Transform(M[:3, :3], M[:3, 3]))
        manager.update()

    def collides(self, T_object_grasp: np.ndarray, delta_rad: float = 0.0) -> bool:
        """True if the hand at ``T_object_grasp`` (object frame at rest) touches the object
        turned by ``delta_rad`` about its pivot axis."""
        self._place(self._hand, self._hand_manager, np.asarray(T_object_grasp, dtype=float))
        self._place(self._obj, self._obj_manager, geo.Rz(delta_rad))
        data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
        self._hand_manager.collide(self._obj_manager, data, _stop_at_first)
        return bool(data[2])

    def sweep(self, T_object_grasp: np.ndarray, p_object: np.ndarray, sign: float
              ) -> float | None:
        """Turn the object from 0 toward ``sign`` until it touches the hand; the contact angle
        [rad] (signed), or None if the handle point left the cage volume first or the sweep
        reached the limit untouched."""
        T_grasp_object = geo.invert_pose(T_object_grasp)
        step = math.radians(self.config.sweep_step_deg)
        n = int(math.ceil(self.config.sweep_limit_deg / self.config.sweep_step_deg - 1e-9))
        deltas = sign * step * np.arange(n + 1)
        deltas[-1] = sign * math.radians(self.config.sweep_limit_deg)
        # Handle point in the grasp frame for every step at once (cheap), then contacts in order.
        p = (T_grasp_object @ geo.Rz(deltas) @ np.append(p_object, 1.0))[:, :3]
        inside = self.volume.contains(p)
        self._place(self._hand, self._hand_manager, np.asarray(T_object_grasp, dtype=float))
        for delta, ok in zip(deltas, inside):
            if not ok:
                return None
            self._place(self._obj, self._obj_manager, geo.Rz(delta))
            data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
            self._hand_manager.collide(self._obj_manager, data, _stop_at_first)
            if data[2]:
                return float(delta)
        return None

    def test(self, T_object_grasp: np.ndarray) -> tuple[float, float] | None:
        """Contact angles (negative, positive) [rad] of the nominal hand if the grasp cages the
        handle (module docstring), else None."""
        T = np.asarray(T_object_grasp, dtype=float)
        if self.collides(T, 0.0):
            return None  # penetrates the object at rest
        p_obj = handle_point(self.obj, T)
        if not self.volume.contains((geo.invert_pose(T) @ np.append(p_obj, 1.0))[:3]):
            return None
        perturb = [math.radians(d) for d in self.config.pivot_perturbations_deg]
        nominal: list[float] = []
        for k, D in enumerate(self.perturbations):
            for sign in (-1.0, 1.0):
                contact = self.sweep(T @ D, p_obj, sign)
                if contact is None:
                    return None
                # Perturbations short of the contact must leave the handle inside the cage
                # (the sweep steps checked that on its grid; this checks the exact angles);
                # those beyond it are blocked by the contact.
                T_gp = geo.invert_pose(T @ D)
                for d in perturb:
                    if d < abs(contact):
                        p = T_gp @ geo.Rz(sign * d) @ np.append(p_obj, 1.0)
                        if not self.volume.contains(p[:3]):
                            return None
                if k == 0:
                    nominal.append(contact)
        return nominal[0], nominal[1]


def _stop_at_first(o1: fcl.CollisionObject, o2: fcl.CollisionObject, data: list) -> bool:
    if fcl.collide(o1, o2, data[0], data[1]) > 0:
        data[2] = True
    return data[2]


# ------------------------------------------------------------------------- the set
def _r(values: object) -> list:
    return [float(f"{v:.12g}") for v in np.asarray(values, dtype=float).ravel()]


def caging_cache_key(wam: WamModel, obj: ObjectModel, config: CagingConfig,
                     preshape: str = CAGE_PRESHAPE) -> str:
    """sha256 of the object geometry and handle, its caging region, the hand preshape angles
    and hand shapes, the config and :data:`ALGORITHM_VERSION` (not the object's name or
    pivot: the set lives in the object frame)."""
    region = obj.caging_region
    payload = {
        "version": ALGORITHM_VERSION,
        "geometry": [[p.name, p.kind, _r(p.dims), _r(p.T_object_prim)] for p in obj.geometry],
        "handle": obj.handle,
        "caging_region": [_r(region.T0_w), _r(region.Tw_e), _r(region.bounds)],
        "preshape": sorted((k, float(f"{v:.12g}")) for k, v in wam.hand_q(preshape).items()),
        "hand_shapes": [[n, k, _r(d), _r(T)] for n, k, d, T in
                        hand_shapes_in_grasp_frame(wam, preshape)],
        "config": asdict(config),
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def compute_caging_set(wam: WamModel, obj: ObjectModel, config: CagingConfig | None = None,
                       poll: Callable[[], None] | None = None) -> CagingSet:
    """Test every grid candidate of ``obj.caging_region`` (no cache); ``poll`` is called
    before each candidate (the planner's cancel check, which raises)."""
    config = config or CagingConfig()
    region = obj.caging_region
    disp = geo.tsr_grid_displacements(region.bounds, config.grid_counts)
    axes = [geo.grid_axis(lo, hi, c, i >= 3)
            for i, ((lo, hi), c) in enumerate(zip(region.bounds, config.grid_counts))]
    index = np.stack(np.meshgrid(*[np.arange(len(a)) for a in axes], indexing="ij"),
                     axis=-1).reshape(-1, 6)
    poses = region.pose(disp)
    tester = CagingTester(wam, obj, config)
    kept, angles = [], []
    for i, T in enumerate(poses):
        if poll is not None:
            poll()
        result = tester.test(T)
        if result is not None:
            kept.append(i)
            angles.append(result)
    key = caging_cache_key(wam, obj, config)
    return CagingSet(obj.name, key, poses[kept].reshape(-1, 4, 4),
                     index[kept].reshape(-1, 6).astype(np.int64),
                     np.array(angles, dtype=float).reshape(-1, 2), len(poses), tester.volume)
