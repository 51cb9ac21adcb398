"""The BarrettHand closing on an object: every finger stops where it first touches it.

A BarrettHand finger closes until its links meet resistance, then stops (the breakaway clutch
lets the distal link go on curling, which we do not model). Closing every finger to the fixed
'closed' preshape instead puts the fingers through the object they close on (issue 13: the
kettle's F3 38.6 mm into its body, the watering can's 53.1 mm), and a grasp checked only at its
two end shapes can sweep through the table on the way (the skillet's closing fingers 25 mm into
the table top; releases 7-10 mm into the cabinet base and the counter).

:class:`FingerClosure` moves each finger on its own along the straight joint-space line from the
'open' to the 'closed' preshape (proximal and distal joints together, the line the simulator
moves the hand on) and stops it at the first contact with the grasped object. On the way the
finger must keep :data:`FINGER_CLEARANCE_M` from everything else: furniture, HERB's body, the
other objects. A grasp whose closing sweep hits the world is no grasp, and a hand whose opening
sweep at the destination hits the world cannot let go there (:meth:`FingerClosure.opening_blocked`).

The motion is followed by conservative advancement: at each step, the distance ``d`` from the
finger to the object (and to the world) is computed with python-fcl, and the finger advances by
the largest joint step that cannot move any of its points further than ``d``
(:attr:`FingerClosure.reach_m` bounds how far a point moves per unit of the sweep). So no step
passes through anything, and a finger stops within :data:`CONTACT_TOL_M` of the surface it
meets, never inside it. Why not fixed steps and a bisection: a fixed step small enough not to
skip a 2 mm gap costs hundreds of checks per finger; advancement takes 5-20.

Only the fingers' proximal and distal links move while the hand closes (the palm and the spread
links stay where the arm holds them); those are checked with the arm, at both ends of a grasp.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Iterable, Mapping

import fcl
import numpy as np
import pinocchio as pin

from wam_description.models import LINK_COLLISION_PRIMITIVES, WamModel, wam_parameters
from wam_description.models.collision_geometry import hand_link_poses, transform
from wam_description.scene import Scene

from pregrasp_planner.collision.fcl_backend import make_geometry

__all__ = ["CONTACT_TOL_M", "CREEP_STEP_M", "FINGER_CLEARANCE_M", "FINGERS", "FingerClosure", "GraspClosure"]

#: A finger stops once it is this close to the object it closes on [m] (the referee counts a
#: penetration under 0.1 mm as float noise; a stop is never inside the surface).
CONTACT_TOL_M = 2e-4
#: What a moving finger keeps from furniture, HERB's body and the other objects [m]: the arm's
#: contact margin would let a finger skim a table by 0.1 mm; 1 mm is a real gap.
FINGER_CLEARANCE_M = 1e-3
#: The smallest step [m] a finger takes past the world: one creeping along a surface just
#: outside the clearance would otherwise take ever smaller steps. Between two checks it can so
#: come this much nearer than the clearance, never into anything (CREEP_STEP_M < the clearance).
CREEP_STEP_M = 2e-4
#: The most advancement steps of one finger's sweep: a finger creeping along a surface just
#: outside the clearance takes small steps; past this it counts as blocked there.
MAX_STEPS = 400
#: Each finger: (name, proximal joint, distal joint).
FINGERS: tuple[tuple[str, str, str], ...] = (("F1", "bh_j12", "bh_j13"),
                                             ("F2", "bh_j22", "bh_j23"),
                                             ("F3", "bh_j32", "bh_j33"))


@dataclass(frozen=True)
class GraspClosure:
    """Where the fingers of a closing hand stopped.

    Attributes:
        hand_shape: all eight hand joint angles [rad] by name (read-only mapping).
        stop_fractions: per finger (F1, F2, F3), how far along open -> closed it got (0..1).
        touching: per finger, True if it stopped at the object (False: closed fully).
        blocked_by: '' if every finger's sweep kept its clearance from the world; else which
            finger hit what ("F3 and furniture/table_top").
    """

    hand_shape: Mapping[str, float]
    stop_fractions: tuple[float, float, float]
    touching: tuple[bool, bool, bool]
    blocked_by: str

    @property
    def clear(self) -> bool:
        """The hand can close here without touching anything but the object."""
        return not self.blocked_by


def _min_distance(a: fcl.DynamicAABBTreeCollisionManager,
                  b: fcl.DynamicAABBTreeCollisionManager) -> tuple[float, tuple[object, object]]:
    """(smallest signed distance [m], the geometry of ``b`` it was to) between two managers."""
    data = fcl.DistanceData(fcl.DistanceRequest(enable_signed_distance=True))
    a.distance(b, data, fcl.defaultDistanceCallback)
    res = data.result
    return float(res.min_distance), (res.o1, res.o2)


def _rot_z(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


class _Finger:
    """One finger's moving capsules (proximal, distal) in one broadphase manager, placed by its
    two joint angles (the hand's other joints held at ``rest``: the spread does not move)."""

    def __init__(self, name: str, proximal: str, distal: str, rest: Mapping[str, float]) -> None:
        self.name, self.proximal, self.distal = name, proximal, distal
        joints = {j.name: j for j in wam_parameters.HAND_JOINTS}
        jp, jd = joints[proximal], joints[distal]
        if jp.axis != (0.0, 0.0, 1.0) or jd.axis != (0.0, 0.0, 1.0) or jd.parent != jp.child:
            raise ValueError(f"finger {name}: expected a two-link chain flexing about z")
        self.links = (jp.child, jd.child)
        poses = hand_link_poses(rest)  # the parent of the proximal joint, at the rest spread
        self.T_base_proximal_joint = poses[jp.parent] @ transform(jp.xyz_m, jp.rpy_rad)
        self.T_proximal_distal_joint = transform(jd.xyz_m, jd.rpy_rad)
        self.prims = [p for p in LINK_COLLISION_PRIMITIVES if p.link in self.links]
        self.objects = [fcl.CollisionObject(make_geometry(p.kind, p.dims), fcl.Transform())
                        for p in self.prims]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()
        #: The farthest any point of the finger gets from its knuckle [m] (any angles).
        self.far_m = 0.0
        for p in self.prims:
            half = p.dims[1] / 2 if p.kind in ("capsule", "cylinder") else 0.0
            r_m = float(np.linalg.norm(p.T_link_shape[:3, 3])) + half + p.dims[0]
            if p.link == self.links[1]:  # the distal joint is this far from the knuckle
                r_m += float(np.linalg.norm(self.T_proximal_distal_joint[:3, 3]))
            self.far_m = max(self.far_m, r_m)
        self.knuckle = fcl.CollisionObject(fcl.Sphere(self.far_m + FINGER_CLEARANCE_M),
                                           fcl.Transform())

    def link_poses(self, T_world_hand_base: np.ndarray, a_proximal_rad: float,
                   a_distal_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """World poses (4x4) of the proximal and distal links at these joint angles [rad]."""
        T_p = T_world_hand_base @ self.T_base_proximal_joint @ _rot_z(a_proximal_rad)
        return T_p, T_p @ self.T_proximal_distal_joint @ _rot_z(a_distal_rad)

    def place(self, T_world_hand_base: np.ndarray, angles: Mapping[str, float]) -> None:
        poses = dict(zip(self.links, self.link_poses(T_world_hand_base, angles[self.proximal],
                                                     angles[self.distal])))
        for prim, obj in zip(self.prims, self.objects):
            T = poses[prim.link] @ prim.T_link_shape
            obj.setRotation(T[:3, :3])
            obj.setTranslation(T[:3, 3])
        self.manager.update()

    def sweep_may_touch(self, T_world_hand_base: np.ndarray,
                        manager: fcl.DynamicAABBTreeCollisionManager) -> bool:
        """False if nothing in ``manager`` is within the clearance of the ball around the
        knuckle that holds the finger at any angles (then its sweep cannot come near it)."""
        T = T_world_hand_base @ self.T_base_proximal_joint
        self.knuckle.setTranslation(np.ascontiguousarray(T[:3, 3]))
        data = fcl.CollisionData()
        manager.collide(self.knuckle, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)


class FingerClosure:
    """Closing and opening sweeps of the fingers for one scene. Not thread-safe (it keeps fcl
    objects), like :class:`.CollisionChecker`.

    Args:
        wam: the robot (its grasp frame and HERB's static body).
        scene: furniture and objects (placed at their initial poses; move them with
            :meth:`set_object_pose`).
        start, end: the preshapes a grasp closes from and to (names of ``HAND_PRESHAPES``).
    """

    def __init__(self, wam: WamModel, scene: Scene, start: str = "open", end: str = "closed"
                 ) -> None:
        for shape in (start, end):
            if shape not in wam_parameters.HAND_PRESHAPES:
                raise KeyError(f"unknown hand preshape {shape!r}; valid: "
                               f"{sorted(wam_parameters.HAND_PRESHAPES)}")
        self.scene, self.start, self.end = scene, start, end
        self._a = dict(wam_parameters.HAND_PRESHAPES[start])
        self._b = dict(wam_parameters.HAND_PRESHAPES[end])
        moving = {j for _, p, d in FINGERS for j in (p, d)}
        if any(self._a[j] != self._b[j] for j in self._a if j not in moving):
            raise ValueError(f"{start!r} -> {end!r} moves the spread; a closure moves only the "
                             "fingers' flexion joints")
        self.fingers = [_Finger(*f, self._a) for f in FINGERS]
        data = wam.model.createData()
        pin.framesForwardKinematics(wam.model, data, pin.neutral(wam.model))
        T_world_base = data.oMf[wam.model.getFrameId("bh_base")].homogeneous
        T_world_grasp = data.oMf[wam.model.getFrameId(WamModel.GRASP_FRAME)].homogeneous
        #: The hand base in the grasp frame (rigid: both hang off the last link).
        self.T_grasp_hand_base = np.linalg.inv(T_world_grasp) @ T_world_base
        #: Bound on how far [m] any point of a finger moves per unit of the sweep's fraction:
        #: (|d proximal| + |d distal|) x the farthest a finger point gets from its knuckle.
        self.reach_m = max(self._finger_reach_m(f) for f in self.fingers)
        self._names: dict[int, str] = {}
        self._world: dict[str, fcl.DynamicAABBTreeCollisionManager] = {}
        self._object_shapes: dict[str, list[tuple[fcl.CollisionObject, np.ndarray]]] = {}
        furniture = []
        for box in scene.furniture:
            furniture.append(self._named(fcl.Box(*box.size_xyz_m), f"furniture/{box.name}",
                                         box.T_world_box))
        body = [self._named(make_geometry(p.kind, p.dims), f"robot/{p.name}",
                            data.oMf[wam.model.getFrameId(p.parent)].homogeneous @ p.T_link_shape)
                for p in wam.body_primitives]
        self._world["furniture"] = self._manager(furniture)
        self._world["body"] = self._manager(body)
        for name, obj in scene.objects.items():
            shapes = [(self._named(make_geometry(p.kind, p.dims), f"{name}/{p.name}", np.eye(4)),
                       np.asarray(p.T_object_prim)) for p in obj.geometry]
            self._object_shapes[name] = shapes
            self._world[name] = self._manager([o for o, _ in shapes])
            self.set_object_pose(name, obj.T_world_object(obj.theta_initial_rad))

    def _named(self, geom: fcl.CollisionGeometry, name: str, T: np.ndarray
               ) -> fcl.CollisionObject:
        self._names[id(geom)] = name
        obj = fcl.CollisionObject(geom, fcl.Transform())
        obj.setRotation(np.ascontiguousarray(T[:3, :3]))
        obj.setTranslation(np.ascontiguousarray(T[:3, 3]))
        return obj

    @staticmethod
    def _manager(objects: list[fcl.CollisionObject]) -> fcl.DynamicAABBTreeCollisionManager:
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(objects)
        manager.setup()
        return manager

    def _finger_reach_m(self, finger: _Finger) -> float:
        travel = abs(self._b[finger.proximal] - self._a[finger.proximal]) + \
            abs(self._b[finger.distal] - self._a[finger.distal])
        return travel * finger.far_m

    # ------------------------------------------------------------------ world
    def set_object_pose(self, name: str, T_world_object: np.ndarray) -> None:
        """Move scene object ``name`` to ``T_world_object`` (4x4) for the following sweeps."""
        if name not in self._object_shapes:
            raise KeyError(f"unknown object {name!r}; scene has {sorted(self._object_shapes)}")
        T_wo = np.asarray(T_world_object, dtype=float)
        for obj, T_object_prim in self._object_shapes[name]:
            T = T_wo @ T_object_prim
            obj.setRotation(np.ascontiguousarray(T[:3, :3]))
            obj.setTranslation(np.ascontiguousarray(T[:3, 3]))
        self._world[name].update()

    # ----------------------------------------------------------------- sweeps
    def shape_at(self, fractions: Iterable[float]) -> dict[str, float]:
        """The eight hand joint angles [rad] with each finger (F1, F2, F3) at its fraction of
        the way from the start preshape to the end preshape."""
        angles = dict(self._a)
        for (_, p, d), s in zip(FINGERS, fractions):
            for j in (p, d):
                angles[j] = self._a[j] + float(s) * (self._b[j] - self._a[j])
        return angles

    def _sweep(self, finger: _Finger, T_world_base: np.ndarray, s_from: float, s_to: float,
               target: str | None, avoid: list[str]) -> tuple[float, bool, str]:
        """Move ``finger`` from fraction s_from toward s_to: (where it stopped, touching the
        ``target`` object, '' or the world shape it came within the clearance of)."""
        sign = 1.0 if s_to >= s_from else -1.0
        s = s_from
        avoid = [o for o in avoid if finger.sweep_may_touch(T_world_base, self._world[o])]
        # Lower bounds on the distance to each owner now [m], and what they were when last
        # computed: a step moves no point further than the bound it was sized by, so a bound
        # stays a bound after subtracting the step. A distance is computed again only when the
        # bound has lost half of what it had, or is about to limit the step (about half the
        # distance queries of computing every owner at every step).
        bound: dict[str, float] = {}
        fresh: dict[str, float] = {}
        for _ in range(MAX_STEPS):
            finger.place(T_world_base, self.shape_at([s] * 3))
            step_m = np.inf
            if target is not None:  # the surface the finger closes on: always exact
                d, _ = _min_distance(finger.manager, self._world[target])
                if d <= CONTACT_TOL_M:
                    return s, True, ""
                step_m = d
            for owner in avoid:
                slack = bound.get(owner, -np.inf) - FINGER_CLEARANCE_M
                if slack < max(0.5 * (fresh.get(owner, 0.0) - FINGER_CLEARANCE_M), CREEP_STEP_M,
                               step_m):
                    d, geom = _min_distance(finger.manager, self._world[owner])
                    if d < FINGER_CLEARANCE_M:
                        names = [self._names[id(g)] for g in geom if id(g) in self._names]
                        return s, False, names[0] if names else owner
                    bound[owner] = fresh[owner] = d
                    slack = d - FINGER_CLEARANCE_M
                step_m = min(step_m, max(slack, CREEP_STEP_M))
            if s == s_to:
                return s, False, ""
            ds = min(step_m / self.reach_m, abs(s_to - s))
            s = s + sign * ds
            for owner in bound:
                bound[owner] -= ds * self.reach_m
        return s, False, f"{target or avoid[0]} (the finger crept {MAX_STEPS} steps along it)"

    def _avoid(self, ignore: Iterable[str]) -> list[str]:
        ignored = set(ignore)
        return [o for o in self._world if o not in ignored]

    def close(self, T_world_grasp: np.ndarray, object_name: str,
              T_world_object: np.ndarray | None = None) -> GraspClosure:
        """Close the hand, its grasp frame at ``T_world_grasp`` (4x4), on ``object_name``
        (moved to ``T_world_object`` first if given, else where :meth:`set_object_pose` last
        put it): each finger from the start preshape until it touches the object or reaches the
        end preshape, keeping its clearance from the rest of the world. A finger blocked by the
        world stops there (``blocked_by`` says where)."""
        if T_world_object is not None:
            self.set_object_pose(object_name, T_world_object)
        elif object_name not in self._object_shapes:
            raise KeyError(f"unknown object {object_name!r}; scene has "
                           f"{sorted(self._object_shapes)}")
        T_world_base = np.asarray(T_world_grasp, dtype=float) @ self.T_grasp_hand_base
        avoid = self._avoid((object_name,))
        stops, touching, blocked = [], [], ""
        for finger in self.fingers:
            s, touch, hit = self._sweep(finger, T_world_base, 0.0, 1.0, object_name, avoid)
            stops.append(s)
            touching.append(touch)
            if hit and not blocked:
                blocked = f"{finger.name} and {hit}"
        shape = MappingProxyType(self.shape_at(stops))
        return GraspClosure(shape, tuple(stops), tuple(touching), blocked)  # type: ignore[arg-type]

    def opening_blocked(self, T_world_grasp: np.ndarray, closure: GraspClosure,
                        ignore_objects: Iterable[str] = ()) -> str:
        """'' if the fingers can open from ``closure`` back to the start preshape with the grasp
        frame at ``T_world_grasp`` keeping their clearance from the world (``ignore_objects``
        left out: the object being let go, which they open away from); else which finger would
        hit what."""
        T_world_base = np.asarray(T_world_grasp, dtype=float) @ self.T_grasp_hand_base
        avoid = self._avoid(ignore_objects)
        for finger, s in zip(self.fingers, closure.stop_fractions):
            _, _, hit = self._sweep(finger, T_world_base, s, 0.0, None, avoid)
            if hit:
                return f"{finger.name} and {hit}"
        return ""
