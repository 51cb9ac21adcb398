"""Collision checking of the arm, hand and a held object against the world.

The hot path, :meth:`CollisionChecker.is_valid`, runs in C++ on a pinocchio GeometryModel with
coal shapes and its broadphase (:mod:`.arm_geometry`). The other queries (hand pose alone,
object on its pivot, the colliding pair's names, clearance) and a second answer to
``is_valid`` for the tests use python-fcl, as described next.

Shapes are grouped so that every query is a manager-vs-manager broadphase query whose every
candidate pair must be checked: no group pair contains a link pair that may touch
(``WamModel.allowed_collision_pairs``), so no per-pair filtering runs in Python.

- world: one manager per owner (``"furniture"`` and each scene object), so a query can leave
  out the object being grasped or turned;
- arm: one manager per self-collision group (:data:`SELF_GROUPS`); self-collision is the short
  list :data:`SELF_QUERIES` of group-vs-groups queries;
- held object: shapes rigidly attached to the grasp frame, checked against the world (minus its
  own support, see :meth:`CollisionChecker.is_valid`) and the arm groups away from the hand.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import fcl
import numpy as np
import pinocchio as pin

from wam_sim.models import CollisionPrimitive, WamModel, wam_collision_primitives
from wam_sim.scene import Scene

from .arm_geometry import ArmGeometry, HeldShapes, WorldShape

#: Self-collision groups by physical link. Links within a group, and groups not paired in
#: SELF_QUERIES, are adjacent or mechanically unable to meet.
SELF_GROUPS: Mapping[str, frozenset[str]] = {
    "base": frozenset({"wam_base"}),
    "shoulder": frozenset({"wam_link1", "wam_link2"}),
    "upper_arm": frozenset({"wam_link3"}),
    "forearm": frozenset({"wam_link4"}),
    # Everything from the wrist on: links 5-7, F/T spacer, palm and fingers.
    "wrist_hand": frozenset(),  # filled with whatever is not in another group
}
#: (group, groups it is checked against) for self-collision.
SELF_QUERIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("wrist_hand", ("base", "shoulder", "upper_arm")),
    ("forearm", ("base", "shoulder")),
    ("upper_arm", ("base",)),
)
#: How far below its real top the support of a held object is checked [m] (see _held_collides).
SUPPORT_CLEARANCE_M = 0.002
#: Arm-to-furniture distance under which a path sample counts as skimming [m] (see
#: :meth:`CollisionChecker.arm_near_furniture` and :mod:`.dense_check`).
NEAR_FURNITURE_M = 0.003
#: Clearance [m] below which the C++ check (:mod:`.arm_geometry`) reports a collision: coal and
#: fcl (and the validators) disagree on micrometre contacts, so the planner stays this far off.
CONTACT_MARGIN_M = 1e-4
#: Arm groups the held object is checked against (the hand holds it; the wrist is next to it).
HELD_OBJECT_VS_ARM: tuple[str, ...] = ("base", "shoulder", "upper_arm", "forearm")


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


def _tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _place(obj: fcl.CollisionObject, T: np.ndarray) -> None:
    """Move ``obj`` to pose T (4x4). Half the cost of ``setTransform(Transform(R, t))`` (1.8
    vs 3.6 us in python-fcl 0.7), and this runs for every shape in every check."""
    obj.setRotation(T[:3, :3])
    obj.setTranslation(T[:3, 3])


@dataclass(frozen=True)
class HeldObject:
    """An object fixtured in the hand.

    Attributes:
        name: scene object name (its world copy is left out of the checks while held).
        primitives: (kind, dims, T_object_shape) of each shape in the object frame.
        T_grasp_object: 4x4 pose of the object frame in the grasp frame ``bh_grasp``.
        support_top_z_m: height of the surface it was lifted from [m] (informational; the
            checker treats that surface as lowered by SUPPORT_CLEARANCE_M).
    """

    name: str
    primitives: tuple[tuple[str, tuple[float, ...], np.ndarray], ...]
    T_grasp_object: np.ndarray
    support_top_z_m: float


class _Group:
    """Shapes of one group with their parent frames, in one broadphase manager."""

    def __init__(self, items: Iterable[tuple[int, np.ndarray, fcl.CollisionGeometry, str]]):
        self.frame_ids: list[int] = []
        self.T_frame_shape: list[np.ndarray] = []
        self.objects: list[fcl.CollisionObject] = []
        self.names: dict[int, str] = {}
        for frame_id, T_fs, geom, name in items:
            self.frame_ids.append(frame_id)
            self.T_frame_shape.append(np.asarray(T_fs, dtype=float))
            self.objects.append(fcl.CollisionObject(geom, fcl.Transform()))
            self.names[id(geom)] = name
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.objects)
        self.manager.setup()


def _group_of(prim: CollisionPrimitive) -> str:
    """Self-collision group (SELF_GROUPS) of a shape's link."""
    return next((g for g, links in SELF_GROUPS.items() if prim.link in links), "wrist_hand")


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


class CollisionChecker:
    """Collision queries for one scene and one hand preshape.

    Not thread-safe (it keeps fcl objects and a pinocchio Data); make one per thread or process.
    """

    def __init__(self, wam: WamModel, scene: Scene, hand_preshape: str | None = None) -> None:
        self.wam = wam
        self.scene = scene
        self.model = wam.model
        self.data = self.model.createData()
        self._names: dict[int, str] = {}
        self._world: dict[str, fcl.DynamicAABBTreeCollisionManager] = {}
        self._world_objects: dict[str, list[tuple[fcl.CollisionObject, np.ndarray]]] = {}
        self._held_cache: dict[int, tuple] = {}
        self._furniture_probe: dict[str, list[fcl.CollisionObject]] = {}
        self._support_probe: dict[str, fcl.CollisionObject] = {}
        self._arm_geometries: dict[tuple[str, str], ArmGeometry] = {}  # (preshape, kind)
        self._held_geometry: tuple[str, HeldObject, ArmGeometry] | None = None
        self._q_last = np.zeros(self.model.nq)
        self._object_poses: dict[str, np.ndarray] = {}  # T_world_object of each scene object
        self._build_world()
        self.set_hand_preshape(hand_preshape or wam.hand_preshape)
        self.checks = 0  # number of is_valid calls (benchmarks read it)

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
        """Move scene object ``name`` to ``T_world_object`` (4x4) for subsequent checks."""
        if name not in self._world_objects:
            raise KeyError(f"unknown object {name!r}; scene has {sorted(self._world_objects)}")
        poses = [T_world_object @ T_op for _, T_op in self._world_objects[name]]
        for (obj, _), T in zip(self._world_objects[name], poses):
            _place(obj, T)
        self._world[name].update()
        self._object_poses[name] = np.array(T_world_object, dtype=float)
        held = [self._held_geometry[2]] if self._held_geometry is not None else []
        for geometry in list(self._arm_geometries.values()) + held:
            geometry.set_owner_pose(name, poses)

    def _world_shape_list(self) -> list[WorldShape]:
        """Furniture and every object's shapes where they are now (for building a C++ model;
        derived on demand so that moving an object stays cheap)."""
        shapes = [WorldShape("furniture", f"furniture/{b.name}", "box", tuple(b.size_xyz_m),
                             b.T_world_box) for b in self.scene.furniture]
        for name, T_world_object in self._object_poses.items():
            shapes += [WorldShape(name, f"{name}/{p.name}", p.kind, tuple(p.dims),
                                  T_world_object @ p.T_object_prim)
                       for p in self.scene.objects[name].geometry]
        return shapes

    def object_collides(self, name: str, T_world_object: np.ndarray,
                        ignore_support: bool = True) -> bool:
        """True if object ``name`` at ``T_world_object`` hits furniture (its support excluded
        when ``ignore_support``: it rests on it) or another object. Moves the object there."""
        self.set_object_pose(name, T_world_object)
        support = self.scene.objects[name].support if ignore_support else None
        for owner, manager in self._world.items():
            if owner == name:
                continue
            if owner == "furniture":
                for probe in self._furniture_except(support or ""):
                    if self._collide_object_manager(probe, self._world[name]):
                        return True
            elif self._managers_collide(manager, self._world[name]):
                return True
        return False

    # ------------------------------------------------------------------ arm
    def set_hand_preshape(self, preshape: str) -> None:
        """Use the finger shapes of ``preshape`` ('open', 'cage', 'closed') from now on."""
        self.hand_preshape = preshape
        self._groups = self._make_groups(wam_collision_primitives(preshape))
        # Shapes rigid with the grasp frame (the last link and its fixed children: flange, F/T,
        # palm, locked fingers) can be checked from a hand pose alone, before any IK.
        grasp_id = self.model.getFrameId(WamModel.GRASP_FRAME)
        self._grasp_frame_id = grasp_id
        last_joint = self.model.frames[grasp_id].parentJoint
        pin.framesForwardKinematics(self.model, self.data, np.zeros(self.model.nq))
        T_grasp_world = np.linalg.inv(self.data.oMf[grasp_id].homogeneous)
        wrist = self._groups["wrist_hand"]
        self._hand_shapes = [
            (T_grasp_world @ self.data.oMf[fid].homogeneous @ T_fs, obj)
            for fid, T_fs, obj in zip(wrist.frame_ids, wrist.T_frame_shape, wrist.objects)
            if self.model.frames[fid].parentJoint == last_joint
        ]
        # Every arm shape in one more manager, so a world check is one query per world owner.
        groups = list(self._groups.values())
        self._arm_objects = [o for g in groups for o in g.objects]
        self._arm_all = fcl.DynamicAABBTreeCollisionManager()
        self._arm_all.registerObjects(self._arm_objects)
        self._arm_all.setup()
        # Self queries as one manager-vs-manager query each: the "others" side of every query
        # (and the arm side of held-object checks) gets a manager of its own over the same objects.
        self._union: dict[tuple[str, ...], fcl.DynamicAABBTreeCollisionManager] = {}
        for names in {others for _, others in SELF_QUERIES} | {HELD_OBJECT_VS_ARM}:
            manager = fcl.DynamicAABBTreeCollisionManager()
            manager.registerObjects([o for n in names for o in self._groups[n].objects])
            manager.setup()
            self._union[names] = manager
        self._self_pairs = [(self._groups[a].manager, self._union[others])
                            for a, others in SELF_QUERIES]
        self._arm_managers = ([self._groups[a].manager for a, _ in SELF_QUERIES]
                              + list(self._union.values()) + [self._arm_all])
        # One batched placement for all shapes: unique parent frames, then one matmul.
        frame_ids = [f for g in groups for f in g.frame_ids]
        self._unique_frames = sorted(set(frame_ids))
        self._frame_index = np.array([self._unique_frames.index(f) for f in frame_ids])
        self._T_frame_shape = np.stack([T for g in groups for T in g.T_frame_shape])
        self._hand_manager = fcl.DynamicAABBTreeCollisionManager()
        self._hand_manager.registerObjects([o for _, o in self._hand_shapes])
        self._hand_manager.setup()
        self._arm_prims = [(p, _group_of(p)) for p in wam_collision_primitives(preshape)]
        self._arm_geometry = self._geometry(preshape)
        self._near_geometry = self._geometry(preshape, "near")

    def _geometry(self, preshape: str, kind: str = "world",
                  held: HeldObject | None = None) -> ArmGeometry:
        """The C++ checker of this preshape: 'world' (arm vs world and itself), 'near' (arm vs
        the furniture grown by NEAR_FURNITURE_M), both cached per preshape, or 'held' (world
        plus ``held``; one held object cached at a time)."""
        if kind == "held":
            cached = self._held_geometry
            if cached is not None and cached[0] == preshape and cached[1] is held:
                return cached[2]
        elif (preshape, kind) in self._arm_geometries:
            return self._arm_geometries[(preshape, kind)]
        world = self._world_shape_list()
        held_shapes = None
        if kind == "near":
            world = [dataclasses.replace(w, dims=tuple(np.asarray(w.dims) + 2 * NEAR_FURNITURE_M))
                     for w in world if w.owner == "furniture"]
        elif kind == "held":
            support = self.scene.objects[held.name].support
            box = self.scene.box(support)
            T_lowered = np.array(box.T_world_box, dtype=float)
            T_lowered[2, 3] -= SUPPORT_CLEARANCE_M
            held_shapes = HeldShapes(
                tuple(held.primitives), WamModel.GRASP_FRAME, held.T_grasp_object,
                frozenset(HELD_OBJECT_VS_ARM),
                frozenset({f"furniture/{support}"} | {
                    w.name for w in world if w.owner == held.name}),
                (WorldShape("furniture", f"lowered/{support}", "box", tuple(box.size_xyz_m),
                            T_lowered),))
        geometry = ArmGeometry(self.model, self._arm_prims, ("wrist_hand",),
                               SELF_QUERIES if kind != "near" else (), world, held_shapes,
                               margin_m=CONTACT_MARGIN_M)
        if kind == "held":
            self._held_geometry = (preshape, held, geometry)
        else:
            self._arm_geometries[(preshape, kind)] = geometry
        return geometry

    def _make_groups(self, prims: Sequence[CollisionPrimitive]) -> dict[str, _Group]:
        items: dict[str, list] = {g: [] for g in SELF_GROUPS}
        for p in prims:
            group = _group_of(p)
            if not self.model.existFrame(p.parent):
                raise KeyError(f"collision shape {p.name}: frame {p.parent!r} not in the model")
            geom = make_geometry(p.kind, p.dims)
            self._names[id(geom)] = f"robot/{p.name}"
            items[group].append((self.model.getFrameId(p.parent), p.T_link_shape, geom, p.name))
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

    @staticmethod
    def _managers_collide(a: fcl.DynamicAABBTreeCollisionManager,
                          b: fcl.DynamicAABBTreeCollisionManager) -> bool:
        data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
        a.collide(b, data, _stop_at_first)
        return data[2]

    @staticmethod
    def _collide_object_manager(o: fcl.CollisionObject,
                                m: fcl.DynamicAABBTreeCollisionManager) -> bool:
        data = [fcl.CollisionRequest(), fcl.CollisionResult(), False]
        m.collide(o, data, _stop_at_first)
        return data[2]

    # ---------------------------------------------------------------- queries
    def _world_managers(self, ignore: Iterable[str]) -> list[fcl.DynamicAABBTreeCollisionManager]:
        ignored = set(ignore)
        return [m for owner, m in self._world.items() if owner not in ignored]

    def hand_collides(self, T_world_grasp: np.ndarray, ignore_objects: Iterable[str] = ()) -> bool:
        """True if the hand alone, with its grasp frame at ``T_world_grasp`` (4x4), hits the
        world. Cheap pre-check for grasp poses: if it is True, no IK solution can be valid."""
        for T_grasp_shape, obj in self._hand_shapes:
            _place(obj, T_world_grasp @ T_grasp_shape)
        self._hand_manager.update()
        return any(self._managers_collide(m, self._hand_manager)
                   for m in self._world_managers(ignore_objects))

    def is_valid(self, q: np.ndarray, *, held: HeldObject | None = None,
                 ignore_objects: Iterable[str] = (), hand_may_touch: Iterable[str] = (),
                 check_self: bool = True) -> bool:
        """True if configuration ``q`` (7 joint angles, rad) is collision-free.

        Args:
            held: an object fixtured in the hand, checked against the world (its own scene copy
                left out) and against the arm links away from the hand.
            ignore_objects: scene objects the whole arm may touch.
            hand_may_touch: scene objects only the wrist and hand may touch (the object being
                grasped or caged); the rest of the arm is still checked against them.
            check_self: also check self-collision between non-adjacent links.
        Shapes closer than ``CONTACT_MARGIN_M`` count as touching. Joint limits are not
        checked here (see ``RobotKinematics.within_limits``).
        """
        self.checks += 1
        self._q_last = q
        ignore = frozenset(ignore_objects) | ({held.name} if held is not None else frozenset())
        touch = frozenset(hand_may_touch) - ignore
        geometry = self._arm_geometry if held is None else \
            self._geometry(self.hand_preshape, "held", held)
        return not geometry.collides(q, ignore, touch, check_self)

    def is_valid_fcl(self, q: np.ndarray, *, held: HeldObject | None = None,
                     ignore_objects: Iterable[str] = (), hand_may_touch: Iterable[str] = (),
                     check_self: bool = True) -> bool:
        """:meth:`is_valid` answered by python-fcl instead (every shape placed, broadphase
        managers): a second implementation for the tests and the benchmark's baseline."""
        self._place_arm(q)
        ignore = set(ignore_objects)
        if held is not None:
            ignore.add(held.name)
        touch = set(hand_may_touch) - ignore
        world = self._world_managers(ignore | touch)
        for m in world:
            if self._managers_collide(m, self._arm_all):
                return False
        for name in touch:
            if self._managers_collide(self._world[name], self._union[HELD_OBJECT_VS_ARM]):
                return False
        if check_self:
            for a, b in self._self_pairs:
                if self._managers_collide(a, b):
                    return False
        if held is not None and self._held_collides(held, world):
            return False
        return True

    def arm_near_furniture(self) -> bool:
        """True if the arm and hand, at the configuration of the last :meth:`is_valid` call,
        are within about ``NEAR_FURNITURE_M`` of furniture (touching or not; box corners grow
        square, so a little more there): one cheap query that tells a path check where to look
        closer."""
        return self._near_geometry.collides(self._q_last, check_self=False)

    def _held_objects(self, held: HeldObject) -> fcl.DynamicAABBTreeCollisionManager:
        T_world_object = self.data.oMf[self._grasp_frame_id].homogeneous @ held.T_grasp_object
        key = id(held)
        cached = self._held_cache.get(key)
        if cached is None or cached[0] is not held:
            objs = [(fcl.CollisionObject(make_geometry(k, d), fcl.Transform()), T)
                    for k, d, T in held.primitives]
            manager = fcl.DynamicAABBTreeCollisionManager()
            manager.registerObjects([o for o, _ in objs])
            manager.setup()
            cached = (held, objs, manager)
            self._held_cache = {key: cached}  # one held object at a time
        _, objs, manager = cached
        for obj, T_op in objs:
            _place(obj, T_world_object @ T_op)
        manager.update()
        return manager

    def _held_collides(self, held: HeldObject,
                       world: list[fcl.DynamicAABBTreeCollisionManager]) -> bool:
        manager = self._held_objects(held)
        support = self.scene.objects[held.name].support
        # The object starts resting on its support, so the support is checked as a copy
        # lowered by SUPPORT_CLEARANCE_M: resting on it and lifting off are allowed, a tilted
        # rim dipping into it or the object hitting its edge are not.
        if self._collide_object_manager(self._lowered_support(support), manager):
            return True
        for owner, m in self._world.items():
            if m not in world:
                continue
            if owner == "furniture":
                for obj in self._furniture_except(support):
                    if self._collide_object_manager(obj, manager):
                        return True
            elif self._managers_collide(m, manager):
                return True
        return self._managers_collide(self._union[HELD_OBJECT_VS_ARM], manager)

    def _lowered_support(self, name: str) -> fcl.CollisionObject:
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
                        ignore_objects: Iterable[str] = ()) -> tuple[str, str] | None:
        """Names of one colliding shape pair at ``q``, or None: for error messages and tests
        (slower than :meth:`is_valid`)."""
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
        if held is not None and self._held_collides(held, self._world_managers(ignore)):
            return (f"held/{held.name}", "world or arm")
        return None

    def clearance(self, q: np.ndarray, ignore_objects: Iterable[str] = ()) -> float:
        """Smallest distance [m] between the arm/hand and the world at ``q`` (<= 0 in contact)."""
        self._place_arm(q)
        best = np.inf
        for m in self._world_managers(ignore_objects):
            data = fcl.DistanceData()
            m.distance(self._arm_all, data, fcl.defaultDistanceCallback)
            best = min(best, data.result.min_distance)
        return float(best)
