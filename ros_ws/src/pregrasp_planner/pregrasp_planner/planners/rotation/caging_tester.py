"""The caging test of :mod:`.caging` (module docstring there): the hand's shapes in the grasp
frame, its cage volume, the handle point, and :class:`CagingTester`, which sweeps the object
about its pivot against a fixed hand (python-fcl, object frame)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np
import pinocchio as pin

from wam_description.models import GRASP_FRAME, WamModel, wam_collision_primitives
from wam_description.scene import ObjectModel
from wam_description.scene import geometry as geo

from pregrasp_planner.collision.fcl_backend import make_geometry
from pregrasp_planner.planners.rotation.config import CAGING_PRESHAPES, CagingConfig

__all__ = ["CAGE_PRESHAPE", "CageVolume", "CagingTester", "cage_volume",
           "hand_shapes_in_grasp_frame", "handle_point"]

CAGE_PRESHAPE = "cage"
#: A finger takes part in the cage when its proximal joint is curled at least this far [rad].
_CURLED_RAD = 0.5


@dataclass(frozen=True)
class CageVolume:
    """Axis-aligned box in the grasp frame between palm and fingertips (:mod:`.caging`) [m]."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def contains(self, p_grasp: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) in the grasp frame [m] lie inside (boundary included)."""
        p = np.asarray(p_grasp, dtype=float)
        return np.all((p >= np.asarray(self.lo) - 1e-12) & (p <= np.asarray(self.hi) + 1e-12),
                      axis=-1)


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


def _finger(name: str) -> str | None:
    """'1', '2', '3' for the finger a hand shape belongs to (``bh_link{k}{2,3}_...``), else None."""
    if name.startswith("bh_link") and name.endswith(("_proximal", "_distal")):
        return name[len("bh_link")]
    return None


def cage_volume(shapes: list[tuple[str, str, tuple[float, ...], np.ndarray]],
                hand_q: dict[str, float] | None = None,
                bar_yaw_rad: float = 0.0) -> tuple[CageVolume, CageVolume]:
    """The cage volume (module docstring) from the hand shapes in the grasp frame, as
    (in the grasp frame, in the cage frame): the cage frame is the grasp frame turned by
    ``bar_yaw_rad`` (a multiple of pi/2) about z, so its x runs along the caged bar. Only
    fingers curled >= 0.5 rad (``hand_q``, the preshape's joint angles; None: all) bound it."""
    quarter = bar_yaw_rad / (0.5 * math.pi)
    if abs(quarter - round(quarter)) > 1e-9:
        raise ValueError(f"bar_yaw_rad must be a multiple of pi/2, got {bar_yaw_rad}")
    T_cage_grasp = geo.Rz(-bar_yaw_rad)
    curled = None if hand_q is None else {
        k for k in "123" if hand_q.get(f"bh_j{k}2", 0.0) >= _CURLED_RAD}
    boxes = {name: geo.primitive_aabb(kind, dims, T_cage_grasp @ T)
             for name, kind, dims, T in shapes
             if _finger(name) is None or curled is None or _finger(name) in curled}
    vol = _volume_from_boxes(boxes)
    corners = np.array([[x, y, z] for x in (vol.lo[0], vol.hi[0]) for y in (vol.lo[1], vol.hi[1])
                        for z in (vol.lo[2], vol.hi[2])])
    in_grasp = corners @ geo.Rz(bar_yaw_rad)[:3, :3].T  # exact: a quarter turn keeps it a box
    return (CageVolume(tuple(float(v) for v in in_grasp.min(axis=0)),  # type: ignore[arg-type]
                       tuple(float(v) for v in in_grasp.max(axis=0))), vol)


def _volume_from_boxes(boxes: dict[str, tuple[np.ndarray, np.ndarray]]) -> CageVolume:
    """The cage box in the frame the shapes' bounding boxes are given in (x along the bar)."""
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
    """Point (3,) of the handle axis nearest the grasp origin, object frame [m]; (m, 3) for
    grasps (m, 4, 4)."""
    prim = obj.handle_primitive
    c = prim.T_object_prim[:3, 3]
    g = np.asarray(T_object_grasp)[..., :3, 3]
    if prim.kind in ("cylinder", "capsule"):
        a = prim.T_object_prim[:3, 2]
        half = 0.5 * prim.dims[1]
        along = np.clip((g - c) @ a, -half, half)
        return c + a * (along[..., None] if g.ndim > 1 else float(along))
    return np.broadcast_to(c, g.shape).copy()


# ------------------------------------------------------------------------- the test
class CagingTester:
    """Hand-vs-object collision queries in the object frame (python-fcl), for one object.

    Each query tests only the (hand shape, object primitive) pairs whose bounding spheres can
    meet while the object turns through the query's pivot range (the primitive's centre moves
    on a horizontal arc about the pivot axis): exact for the others, which cannot touch.
    """

    def __init__(self, wam: WamModel, obj: ObjectModel, config: CagingConfig,
                 preshape: str = CAGE_PRESHAPE) -> None:
        if preshape not in CAGING_PRESHAPES:
            raise ValueError(f"unknown caging preshape {preshape!r}; valid: "
                             f"{sorted(CAGING_PRESHAPES)}")
        self.obj = obj
        self.config = config
        self.preshape = preshape
        #: The bar's direction in the grasp frame [rad about z] (:data:`CAGING_PRESHAPES`).
        self.bar_yaw_rad = CAGING_PRESHAPES[preshape]
        shapes = hand_shapes_in_grasp_frame(wam, preshape)
        self.volume, self.cage_frame_volume = cage_volume(shapes, dict(wam.hand_q(preshape)),
                                                          self.bar_yaw_rad)
        self._hand = [fcl.CollisionObject(make_geometry(k, d), fcl.Transform())
                      for _, k, d, _ in shapes]
        self._hand_local = np.array([T for *_, T in shapes])
        self._hand_radius = np.array([_bounding_radius(k, d) for _, k, d, _ in shapes])
        self._obj = [fcl.CollisionObject(make_geometry(p.kind, p.dims), fcl.Transform())
                     for p in obj.geometry]
        self._obj_local = np.array([p.T_object_prim for p in obj.geometry])
        self._obj_radius = np.array([_bounding_radius(p.kind, p.dims) for p in obj.geometry])
        c = self._obj_local[:, :3, 3]
        self._obj_cyl = (np.hypot(c[:, 0], c[:, 1]), np.arctan2(c[:, 1], c[:, 0]), c[:, 2])
        self._reach2 = (self._hand_radius[:, None] + self._obj_radius[None, :] + 1e-6) ** 2
        self.perturbations = config.hand_perturbations()
        self._request, self._result = fcl.CollisionRequest(), fcl.CollisionResult()
        # The sweep's angles and the object primitives' poses at each, per direction.
        n = int(math.ceil(config.sweep_limit_deg / config.sweep_step_deg - 1e-9))
        self._deltas, self._steps = {}, {}
        for sign in (-1.0, 1.0):
            d = sign * math.radians(config.sweep_step_deg) * np.arange(n + 1)
            d[-1] = sign * math.radians(config.sweep_limit_deg)
            self._deltas[sign] = d
            self._steps[sign] = geo.Rz(d)[:, None] @ self._obj_local[None]  # (n+1, P, 4, 4)

    def _possible(self, M: np.ndarray, mid: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(m, H, P): whether hand shape k of hand pose i (shapes at M (m, H, 4, 4), object
        frame) can meet primitive j while the object turns within mid_i +- half_i [rad]: their
        bounding spheres, the primitive's centre on its arc about the pivot axis."""
        h = M[..., :3, 3]
        rho_h, phi_h = np.hypot(h[..., 0], h[..., 1]), np.arctan2(h[..., 1], h[..., 0])
        rho_p, phi_p, z_p = self._obj_cyl
        off = np.abs((phi_h[..., None] - phi_p - mid[:, None, None] + math.pi)
                     % (2.0 * math.pi) - math.pi)
        gap = np.maximum(off - half[:, None, None], 0.0)
        d2 = (rho_h[..., None] ** 2 + rho_p ** 2
              - 2.0 * rho_h[..., None] * rho_p * np.cos(gap) + (h[..., 2, None] - z_p) ** 2)
        return d2 <= self._reach2

    def _place_hand(self, M: np.ndarray, possible: np.ndarray
                    ) -> tuple[list[tuple[int, int]], list[int]]:
        """Place the hand shapes of one pose (M (H, 4, 4)) that appear in ``possible`` (H, P);
        the (hand shape, primitive) pairs to test and the primitives among them."""
        hs, ps = np.nonzero(possible)
        hs_l, ps_l = hs.tolist(), ps.tolist()
        for i in set(hs_l):
            self._hand[i].setRotation(M[i, :3, :3])
            self._hand[i].setTranslation(M[i, :3, 3])
        return list(zip(hs_l, ps_l)), sorted(set(ps_l))

    def _touch(self, pairs: list[tuple[int, int]], prims: list[int], T_prims: np.ndarray
               ) -> bool:
        """Whether any pair touches, the hand placed and the object primitives at T_prims
        (P, 4, 4), object frame."""
        for j in prims:
            self._obj[j].setRotation(T_prims[j, :3, :3])
            self._obj[j].setTranslation(T_prims[j, :3, 3])
        req, res = self._request, self._result
        return any(fcl.collide(self._hand[i], self._obj[j], req, res) > 0 for i, j in pairs)

    def collides(self, T_object_grasp: np.ndarray, delta_rad: float = 0.0) -> bool:
        """True if the hand at ``T_object_grasp`` (object frame at rest) touches the object
        turned by ``delta_rad`` about its pivot axis."""
        M = (np.asarray(T_object_grasp, dtype=float) @ self._hand_local)[None]
        possible = self._possible(M, np.array([delta_rad]), np.zeros(1))
        pairs, prims = self._place_hand(M[0], possible[0])
        return bool(pairs) and self._touch(pairs, prims, geo.Rz(delta_rad) @ self._obj_local)

    def sweep(self, T_object_grasp: np.ndarray, p_object: np.ndarray, sign: float,
              hint: int | None = None) -> float | None:
        """Turn the object from 0 toward ``sign`` in steps of ``sweep_step_deg`` until it
        touches the hand while the handle point is inside the cage volume (at that step and
        every step before); the contact angle [rad] (signed), or None if the handle point left
        the cage volume first or the sweep reached the limit untouched (:meth:`sweeps`)."""
        hints = None if hint is None else np.array([[hint, hint]])
        c = self.sweeps(np.asarray(T_object_grasp, dtype=float)[None], p_object, hints)
        value = c[0, 0 if sign < 0 else 1]
        return None if math.isnan(value) else float(value)

    def sweeps(self, T_poses: np.ndarray, p_object: np.ndarray,
               hints: np.ndarray | None = None) -> np.ndarray:
        """Contact angles (m, 2) [rad] of the sweeps toward - and + (:meth:`sweep`) of the
        hand at each of T_poses (m, 4, 4), object frame; NaN where the handle escapes.

        Without ``hints`` each contact is the first one. With ``hints`` ((m, 2) step indices,
        e.g. the nominal hand's contact steps) the steps from the hint onward are tried first,
        then those before it: contact or NaN is the same, the angle is of a contact at or after
        the first one (so "short of the contact" is checked over a range at least as long)."""
        T_poses = np.asarray(T_poses, dtype=float)
        m = len(T_poses)
        T_go = geo.invert_pose(T_poses)
        M = T_poses[:, None] @ self._hand_local[None]  # hand shapes (m, H, 4, 4)
        out = np.full((m, 2), np.nan)
        for j, sign in enumerate((-1.0, 1.0)):
            deltas, steps = self._deltas[sign], self._steps[sign]
            n = len(deltas) - 1
            # The handle point in each grasp frame at every step (cheap): where it leaves.
            c, s = np.cos(deltas), np.sin(deltas)
            path = np.stack([c * p_object[0] - s * p_object[1],
                             s * p_object[0] + c * p_object[1], np.full_like(c, p_object[2])], -1)
            inside = self.volume.contains(np.einsum("mij,sj->msi", T_go[:, :3, :3], path)
                                          + T_go[:, None, :3, 3])
            stop = np.where(inside.all(axis=1), n + 1, np.argmin(inside, axis=1))
            end = deltas[np.maximum(stop - 1, 0)]
            possible = self._possible(M, 0.5 * end, 0.5 * np.abs(end))  # turns 0 .. end
            for k in range(m):
                if stop[k] == 0:
                    continue
                pairs, prims = self._place_hand(M[k], possible[k])
                if not pairs:
                    continue
                if hints is None:
                    order: list[int] = list(range(stop[k]))
                else:
                    a = min(max(int(hints[k, j]), 0), stop[k] - 1)
                    order = list(range(a, stop[k])) + list(range(a - 1, -1, -1))
                for step in order:
                    if self._touch(pairs, prims, steps[step]):
                        out[k, j] = deltas[step]
                        break
        return out

    def _short_of_contact_inside(self, T_poses: np.ndarray, p_object: np.ndarray,
                                 contacts: np.ndarray) -> bool:
        """Every pivot perturbation (``pivot_perturbations_deg``) short of its sweep's contact
        leaves the handle point inside the cage volume, for every pose and direction (the
        sweep steps checked that on their grid; this checks the exact angles)."""
        T_go = geo.invert_pose(np.asarray(T_poses, dtype=float))
        for d in np.radians(self.config.pivot_perturbations_deg):
            for j, sign in enumerate((-1.0, 1.0)):
                p = (geo.Rz(sign * d) @ np.append(p_object, 1.0))[:3]
                inside = self.volume.contains(T_go[:, :3, :3] @ p + T_go[:, :3, 3])
                if np.any((d < np.abs(contacts[:, j])) & ~inside):
                    return False
        return True

    def test(self, T_object_grasp: np.ndarray) -> tuple[float, float] | None:
        """Contact angles (negative, positive) [rad] of the nominal hand if the grasp cages the
        handle (the test of :mod:`.caging`), else None. The nominal hand is swept first; the
        perturbed hands' sweeps start at its contact steps (:meth:`sweeps`' ``hints``)."""
        T = np.asarray(T_object_grasp, dtype=float)
        if self.collides(T, 0.0):
            return None  # penetrates the object at rest
        p_obj = handle_point(self.obj, T)
        if not self.volume.contains((geo.invert_pose(T) @ np.append(p_obj, 1.0))[:3]):
            return None
        nominal = self.sweeps(T[None], p_obj)
        if np.any(np.isnan(nominal)) or not self._short_of_contact_inside(T[None], p_obj,
                                                                           nominal):
            return None
        perturbed = T @ self.perturbations[1:]
        hints = np.repeat(np.round(np.abs(nominal) / math.radians(self.config.sweep_step_deg)),
                          len(perturbed), axis=0).astype(int)
        contacts = self.sweeps(perturbed, p_obj, hints)
        if np.any(np.isnan(contacts)) or not self._short_of_contact_inside(perturbed, p_obj,
                                                                           contacts):
            return None
        return float(nominal[0, 0]), float(nominal[0, 1])


def _bounding_radius(kind: str, dims: tuple[float, ...]) -> float:
    """Radius [m] of the sphere about a primitive's origin that holds it."""
    if kind == "box":
        return 0.5 * float(np.linalg.norm(dims))
    if kind == "cylinder":
        return math.hypot(dims[0], 0.5 * dims[1])
    if kind == "capsule":
        return dims[0] + 0.5 * dims[1]
    return float(dims[0])
