"""The collision queries answered with python-fcl, shape by shape from Python.

:class:`~.collision.CollisionChecker` answers its hot query, "is q free?", in C++
(:mod:`.arm_geometry`). Everything else it is asked goes to :class:`FclChecker`: the hand at a
pose alone (before any IK), the object on its pivot, the names of a colliding pair (for error
messages), the clearance, and a second, independent answer to "is q free?" for the tests and
the benchmark's baseline.

Shapes are grouped so that every query is a manager-vs-manager broadphase query whose every
candidate pair must be checked (the groups of :mod:`.collision_model`), so no per-pair
filtering runs in Python: one manager per world owner, one per self-collision group, plus
managers over unions of groups for the "others" side of each self query. HERB's static body
(:data:`.model.STATIC_GROUPS`) is placed once and queried through its own manager, never
against the world.
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import fcl
import numpy as np
import pinocchio as pin

from wam_description.models import CollisionPrimitive, WamModel, wam_collision_primitives
from wam_description.scene import Scene

from pregrasp_planner.collision.model import (HELD_CLEARANCE_M, HELD_OBJECT_VS_ARM,
                                              SELF_GROUPS, SELF_QUERIES, STATIC_GROUPS,
                                              SUPPORT_CLEARANCE_M, HeldObject, group_of)

__all__ = ["FclChecker", "make_geometry"]


def make_geometry(kind: str, dims: Sequence[float]) -> fcl.CollisionGeometry:
    """fcl shape for a primitive kind ('box' full sizes, 'cylinder'/'capsule' (radius, length)
    along z, 'sphere' (radius,)), lengths in m."""
    if kind == "box":
        return fcl.Box(*dims)
    if kind == "cylinder":
        return fcl.Cylinder(dims[0], dims[1])
    if kind == "capsule":
        return fcl.Capsule(dims[0], dims[1])
    if kind == "sphere":
        return fcl.Sphere(dims[0])
    raise ValueError(f"unknown primitive kind {kind!r}; valid: box, cylinder, capsule, sphere")


def _bounding_corners(kind: str, dims: Sequence[float], T_parent_prim: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of a primitive's bounding box, in its parent's frame [m]
    (cylinders and capsules along their z, see :func:`make_geometry`)."""
    if kind == "box":
        half = 0.5 * np.asarray(dims, dtype=float)
    elif kind in ("cylinder", "capsule"):
        r, length = float(dims[0]), float(dims[1])
        half = np.array([r, r, 0.5 * length + (r if kind == "capsule" else 0.0)])
    elif kind == "sphere":
        half = np.full(3, float(dims[0]))
    else:
        raise ValueError(f"unknown primitive kind {kind!r}; valid: box, cylinder, capsule, sphere")
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return (signs * half) @ T_parent_prim[:3, :3].T + T_parent_prim[:3, 3]


def _tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _place(obj: fcl.CollisionObject, T: np.ndarray) -> None:
    """Move ``obj`` to pose T (4x4). Half the cost of ``setTransform(Transform(R, t))`` (1.8
    vs 3.6 us in python-fcl 0.7), and this runs for every shape in every check."""
    obj.setRotation(T[:3, :3])
    obj.setTranslation(T[:3, 3])


class _Group:
    """Shapes of one group with their parent frames, in one broadphase manager."""

    def __init__(self, items: Iterable[tuple[int, np.ndarray, fcl.CollisionGeometry]]):
        self.frame_ids: list[int] = []
        self.T_frame_shape: list[np.ndarray] = []
        self.objects: list[fcl.CollisionObject] = []
        for frame_id, T_fs, geom in items:
            self.frame_ids.append(frame_id)
            self.T_frame_shape.append(np.asarray(T_fs, dtype=float))
            self.objects.append(fcl.CollisionObject(geom, fcl.Transform()))
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()


def _stop_at_first(o1: fcl.CollisionObject, o2: fcl.CollisionObject, data: list) -> bool:
    request, result = data[0], data[1]
    if fcl.collide(o1, o2, request, result) > 0:
        data[2] = True
    return data[2]


def _named_contact(o1: fcl.CollisionObject, o2: fcl.CollisionObject, data: list) -> bool:
    result = fcl.CollisionResult()
    if fcl.collide(o1, o2, data[0], result) > 0:
        data[1].extend(result.contacts)
        return True
    return False


def _managers_collide(a: fcl.DynamicAABBTreeCollisionManager,
                      b: fcl.DynamicAABBTreeCollisionManager) -> bool:
    data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
    a.collide(b, data, _stop_at_first)
    return data[2]


def _object_collides_with(o: fcl.CollisionObject, m: fcl.DynamicAABBTreeCollisionManager) -> bool:
    data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
    m.collide(o, data, _stop_at_first)
    return data[2]


def _managers_distance(a: fcl.DynamicAABBTreeCollisionManager,
                       b: fcl.DynamicAABBTreeCollisionManager) -> float:
    """Smallest signed distance [m] between the shapes of two managers (< 0: penetrating)."""
    data = fcl.DistanceData(fcl.DistanceRequest(enable_signed_distance=True))
    a.distance(b, data, fcl.defaultDistanceCallback)
    return float(data.result.min_distance)


class FclChecker:
    """python-fcl collision queries for one scene and one hand preshape (exact contact, no
    margin), with HERB's static ``body`` shapes (``WamModel.body_primitives``, on fixed frames of
    ``model``). Not thread-safe: it keeps fcl objects and a pinocchio Data."""

    def __init__(self, model: pin.Model, scene: Scene, hand_preshape: str | Mapping[str, float],
                 body: Sequence[CollisionPrimitive] = ()) -> None:
        self.model = model
        self._body = tuple(body)
        self.scene = scene
        self.data = model.createData()
        self._names: dict[int, str] = {}
        self._world: dict[str, fcl.DynamicAABBTreeCollisionManager] = {}
        self._world_objects: dict[str, list[tuple[fcl.CollisionObject, np.ndarray]]] = {}
        self._held_cache: tuple[HeldObject, list, fcl.DynamicAABBTreeCollisionManager] | None = \
            None
        self._furniture_probe: dict[str, list[fcl.CollisionObject]] = {}
        self._support_probe: dict[str, fcl.CollisionObject] = {}
        self._grasp_frame_id = model.getFrameId(WamModel.GRASP_FRAME)
        self._build_world()
        self.set_hand_preshape(hand_preshape)

    # ----------------------------------------------------------------- world
    def _build_world(self) -> None:
        furniture = []
        for box in self.scene.furniture:
            geom = fcl.Box(*box.size_xyz_m)
            self._names[id(geom)] = f"furniture/{box.name}"
            furniture.append(fcl.CollisionObject(geom, _tf(box.T_world_box)))
        manager = fcl.DynamicAABBTreeCollisionManager()
        manager.registerObjects(furniture)
        manager.setup()
        self._world["furniture"] = manager
        for name, obj in self.scene.objects.items():
            shapes = []
            for prim in obj.geometry:
                geom = make_geometry(prim.kind, prim.dims)
                self._names[id(geom)] = f"{name}/{prim.name}"
                shapes.append((fcl.CollisionObject(geom, fcl.Transform()), prim.T_object_prim))
            self._world_objects[name] = shapes
            manager = fcl.DynamicAABBTreeCollisionManager()
            manager.registerObjects([o for o, _ in shapes])
            manager.setup()
            self._world[name] = manager
            self.set_object_pose(name, obj.T_world_object(obj.theta_initial_rad))

    def set_object_pose(self, name: str, T_world_object: np.ndarray) -> None:
        """Move scene object ``name`` (a known name) to ``T_world_object`` (4x4)."""
        for obj, T_object_prim in self._world_objects[name]:
            _place(obj, T_world_object @ T_object_prim)
        self._world[name].update()

    def object_collides(self, name: str, ignore_support: bool) -> bool:
        """True if object ``name``, where it is now, hits furniture (its support excluded when
        ``ignore_support``) or another object."""
        support = self.scene.objects[name].support if ignore_support else ""
        return self._hits_world(self._world[name], support, self._others(name))

    def _others(self, name: str) -> list[str]:
        """The world owners ("furniture" and the scene objects) but object ``name``."""
        return [owner for owner in self._world if owner != name]

    def _hits_world(self, probe: fcl.DynamicAABBTreeCollisionManager, support: str,
                    owners: Iterable[str]) -> bool:
        """True if the shapes of ``probe`` hit those of the world ``owners`` ("furniture" but
        box ``support``, '' for none; scene objects by name)."""
        for owner in owners:
            manager = self._world[owner]
            if owner == "furniture":
                if any(_object_collides_with(box, probe)
                       for box in self._furniture_except(support)):
                    return True
            elif _managers_collide(manager, probe):
                return True
        return False

    def turn_clear(self, name: str, margin_m: float) -> bool:
        """True if object ``name`` cannot hit furniture other than its support, or another
        object where it is now, at any yaw about its pivot: the vertical cylinder about the
        pivot axis that holds every primitive's bounding box at every yaw, grown by
        ``margin_m`` [m], touches none of them (it may reach into the support)."""
        obj = self.scene.objects[name]
        corners = np.vstack([_bounding_corners(p.kind, p.dims, p.T_object_prim)
                             for p in obj.geometry])
        radius = float(np.max(np.hypot(corners[:, 0], corners[:, 1]))) + margin_m
        z_lo, z_hi = float(corners[:, 2].min()) - margin_m, float(corners[:, 2].max()) + margin_m
        T = np.eye(4)
        T[:2, 3] = obj.pivot_xy_world
        T[2, 3] = obj.pivot_z_world + 0.5 * (z_lo + z_hi)
        swept = fcl.DynamicAABBTreeCollisionManager()
        swept.registerObjects([fcl.CollisionObject(fcl.Cylinder(radius, z_hi - z_lo), _tf(T))])
        swept.setup()
        return not self._hits_world(swept, obj.support, self._others(name))

    # ------------------------------------------------------------------ arm
    def set_hand_preshape(self, preshape: str | Mapping[str, float]) -> None:
        """Use the finger shapes of ``preshape`` (a name of ``HAND_PRESHAPES`` or finger joint
        angles [rad] by joint name) from now on."""
        self._groups = self._make_groups(wam_collision_primitives(preshape) + self._body)
        moving = [g for n, g in self._groups.items() if n not in STATIC_GROUPS]
        # Shapes rigid with the grasp frame (the last link and its fixed children: flange, F/T,
        # palm, locked fingers) can be checked from a hand pose alone, before any IK.
        last_joint = self.model.frames[self._grasp_frame_id].parentJoint
        pin.framesForwardKinematics(self.model, self.data, np.zeros(self.model.nq))
        T_grasp_world = np.linalg.inv(self.data.oMf[self._grasp_frame_id].homogeneous)
        wrist = self._groups["wrist_hand"]
        self._hand_shapes = [
            (T_grasp_world @ self.data.oMf[fid].homogeneous @ T_fs, obj)
            for fid, T_fs, obj in zip(wrist.frame_ids, wrist.T_frame_shape, wrist.objects)
            if self.model.frames[fid].parentJoint == last_joint
        ]
        # The static body, placed once (its frames do not move with q).
        for name in STATIC_GROUPS:
            group = self._groups[name]
            for fid, T_fs, obj in zip(group.frame_ids, group.T_frame_shape, group.objects):
                _place(obj, self.data.oMf[fid].homogeneous @ T_fs)
            group.manager.update()
        # Every moving arm shape in one more manager, so a world check is one query per owner.
        self._arm_objects = [o for g in moving for o in g.objects]
        self._arm_all = fcl.DynamicAABBTreeCollisionManager()
        self._arm_all.registerObjects(self._arm_objects)
        self._arm_all.setup()
        # Self queries as one manager-vs-manager query each: the moving groups of the "others"
        # side of every query (and the arm side of held-object checks) get a manager of their own
        # over the same objects; a static group on that side is queried through its own manager.
        self._union: dict[tuple[str, ...], fcl.DynamicAABBTreeCollisionManager] = {}
        for names in {others for _, others in SELF_QUERIES} | {HELD_OBJECT_VS_ARM}:
            manager = fcl.DynamicAABBTreeCollisionManager()
            manager.registerObjects([o for n in names if n not in STATIC_GROUPS
                                     for o in self._groups[n].objects])
            manager.setup()
            self._union[names] = manager
        self._self_pairs = [(self._groups[a].manager, m) for a, others in SELF_QUERIES
                            for m in self._vs(others)]
        self._held_vs_arm = self._vs(HELD_OBJECT_VS_ARM)
        self._arm_managers = ([self._groups[a].manager for a, _ in SELF_QUERIES]
                              + list(self._union.values()) + [self._arm_all])
        # One batched placement for all moving shapes: unique parent frames, then one matmul.
        frame_ids = [f for g in moving for f in g.frame_ids]
        self._unique_frames = sorted(set(frame_ids))
        self._frame_index = np.array([self._unique_frames.index(f) for f in frame_ids])
        self._T_frame_shape = np.stack([T for g in moving for T in g.T_frame_shape])
        self._hand_manager = fcl.DynamicAABBTreeCollisionManager()
        self._hand_manager.registerObjects([o for _, o in self._hand_shapes])
        self._hand_manager.setup()

    def _vs(self, names: tuple[str, ...]) -> list[fcl.DynamicAABBTreeCollisionManager]:
        """Managers covering groups ``names``: their moving union and each static group."""
        return [self._union[names]] + [self._groups[n].manager for n in names
                                       if n in STATIC_GROUPS]

    def _make_groups(self, prims: Sequence[CollisionPrimitive]) -> dict[str, _Group]:
        items: dict[str, list] = {g: [] for g in SELF_GROUPS}
        for p in prims:
            if not self.model.existFrame(p.parent):
                raise KeyError(f"collision shape {p.name}: frame {p.parent!r} not in the model")
            geom = make_geometry(p.kind, p.dims)
            self._names[id(geom)] = f"robot/{p.name}"
            items[group_of(p)].append((self.model.getFrameId(p.parent), p.T_link_shape, geom))
        return {g: _Group(v) for g, v in items.items()}

    def _place_arm(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        oMf = self.data.oMf
        frames = np.array([oMf[f].homogeneous for f in self._unique_frames])
        poses = frames[self._frame_index] @ self._T_frame_shape
        for obj, T in zip(self._arm_objects, poses):
            _place(obj, T)
        for manager in self._arm_managers:
            manager.update()

    # ---------------------------------------------------------------- queries
    def _world_managers(self, ignore: Iterable[str]) -> list[fcl.DynamicAABBTreeCollisionManager]:
        ignored = set(ignore)
        return [m for owner, m in self._world.items() if owner not in ignored]

    def hand_collides(self, T_world_grasp: np.ndarray, ignore_objects: Iterable[str] = ()) -> bool:
        """True if the hand alone, with its grasp frame at ``T_world_grasp`` (4x4), hits the
        world."""
        for T_grasp_shape, obj in self._hand_shapes:
            _place(obj, T_world_grasp @ T_grasp_shape)
        self._hand_manager.update()
        return any(_managers_collide(m, self._hand_manager)
                   for m in self._world_managers(ignore_objects))

    def is_valid(self, q: np.ndarray, *, held: HeldObject | None = None,
                 ignore_objects: Iterable[str] = (), hand_may_touch: Iterable[str] = (),
                 check_self: bool = True, carried: bool = False) -> bool:
        """True if ``q`` is collision-free: the arguments and answer of
        :meth:`.CollisionChecker.is_valid`, with exact contact (no margin; a carried object
        HELD_CLEARANCE_M from the world by fcl's signed distance)."""
        self._place_arm(q)
        ignore = set(ignore_objects)
        if held is not None:
            ignore.add(held.name)
        touch = set(hand_may_touch) - ignore
        world = self._world_managers(ignore | touch)
        if any(_managers_collide(m, self._arm_all) for m in world):
            return False
        if any(_managers_collide(self._world[name], self._union[HELD_OBJECT_VS_ARM])
               for name in touch):
            return False
        if check_self and any(_managers_collide(a, b) for a, b in self._self_pairs):
            return False
        return held is None or not self._held_collides(held, world, carried)

    def _held_objects(self, held: HeldObject) -> fcl.DynamicAABBTreeCollisionManager:
        """The held object's shapes (one held object cached at a time) where the hand holds
        them at the last placed configuration."""
        T_world_object = self.data.oMf[self._grasp_frame_id].homogeneous @ held.T_grasp_object
        if self._held_cache is None or self._held_cache[0] is not held:
            objs = [(fcl.CollisionObject(make_geometry(k, d), fcl.Transform()), T)
                    for k, d, T in held.primitives]
            manager = fcl.DynamicAABBTreeCollisionManager()
            manager.registerObjects([o for o, _ in objs])
            manager.setup()
            self._held_cache = (held, objs, manager)
        _, objs, manager = self._held_cache
        for obj, T_op in objs:
            _place(obj, T_world_object @ T_op)
        manager.update()
        return manager

    def _held_collides(self, held: HeldObject, world: list[fcl.DynamicAABBTreeCollisionManager],
                       carried: bool = False) -> bool:
        manager = self._held_objects(held)
        if carried:  # every world owner, the support among the furniture, at the clearance
            if any(_managers_distance(m, manager) < HELD_CLEARANCE_M for m in world):
                return True
            return any(_managers_collide(m, manager) for m in self._held_vs_arm)
        support = self.scene.objects[held.name].support
        if _object_collides_with(self._lowered_support(support), manager):
            return True
        if self._hits_world(manager, support, [o for o, m in self._world.items() if m in world]):
            return True
        return any(_managers_collide(m, manager) for m in self._held_vs_arm)

    def _lowered_support(self, name: str) -> fcl.CollisionObject:
        """Furniture box ``name`` lowered by SUPPORT_CLEARANCE_M (see :mod:`.collision_model`)."""
        cached = self._support_probe.get(name)
        if cached is None:
            box = self.scene.box(name)
            T = np.array(box.T_world_box, dtype=float)
            T[2, 3] -= SUPPORT_CLEARANCE_M
            cached = fcl.CollisionObject(fcl.Box(*box.size_xyz_m), _tf(T))
            self._support_probe[name] = cached
        return cached

    def _furniture_except(self, name: str) -> list[fcl.CollisionObject]:
        cached = self._furniture_probe.get(name)
        if cached is None:
            cached = [fcl.CollisionObject(fcl.Box(*b.size_xyz_m), _tf(b.T_world_box))
                      for b in self.scene.furniture if b.name != name]
            self._furniture_probe[name] = cached
        return cached

    def first_collision(self, q: np.ndarray, *, held: HeldObject | None = None,
                        ignore_objects: Iterable[str] = (),
                        carried: bool = False) -> tuple[str, str] | None:
        """Names of one colliding shape pair at ``q`` (a carried object: within
        HELD_CLEARANCE_M of the world), or None."""
        self._place_arm(q)
        ignore = set(ignore_objects) | ({held.name} if held else set())
        pairs = [(m, self._arm_all) for m in self._world_managers(ignore)]
        pairs += self._self_pairs
        for a, b in pairs:
            data = [fcl.CollisionRequest(enable_contact=True), []]
            a.collide(b, data, _named_contact)
            if data[1]:
                c = data[1][0]
                return (self._names.get(id(c.o1), "?"), self._names.get(id(c.o2), "?"))
        if held is not None and self._held_collides(held, self._world_managers(ignore), carried):
            what = f"world within {HELD_CLEARANCE_M * 1e3:g} mm, or arm" if carried else \
                "world or arm"
            return (f"held/{held.name}", what)
        return None

    def held_clearance(self, q: np.ndarray, held: HeldObject) -> float:
        """Smallest signed distance [m] of ``held`` at ``q`` to furniture (its support
        included) and the other scene objects (< 0: penetrating): what the carried rule
        keeps >= HELD_CLEARANCE_M."""
        self._place_arm(q)
        manager = self._held_objects(held)
        return min(_managers_distance(m, manager)
                   for m in self._world_managers({held.name}))

    def clearance(self, q: np.ndarray, ignore_objects: Iterable[str] = ()) -> float:
        """Smallest distance [m] between the arm/hand and the world at ``q`` (<= 0 in contact)."""
        self._place_arm(q)
        best = np.inf
        for m in self._world_managers(ignore_objects):
            data = fcl.DistanceData()
            m.distance(self._arm_all, data, fcl.defaultDistanceCallback)
            best = min(best, data.result.min_distance)
        return float(best)
