"""Collision checking of the arm, hand and a held object against the world.

:class:`CollisionChecker` is what the planners hold. Its hot path, :meth:`~CollisionChecker.
is_valid`, runs in C++ on a pinocchio GeometryModel with coal shapes and its broadphase
(:mod:`.arm_geometry`), keeping :data:`CONTACT_MARGIN_M` of clearance. The other queries (hand
pose alone, object on its pivot, the colliding pair's names, clearance) and a second answer to
``is_valid`` for the tests go to python-fcl (:mod:`.fcl_checker`). What is checked against what
is defined once, in :mod:`.collision_model`.

A held object is checked by one of two rules (:mod:`.model`): resting (``carried=False``: the
grasp and the vertical lift, its support lowered) or carried (``carried=True``: everything after
the lift, :data:`HELD_CLEARANCE_M` from furniture and the other objects).
"""
from __future__ import annotations

import dataclasses
import weakref
from typing import Callable, Hashable, Iterable, Mapping, Union

import numpy as np

from wam_description.models import CollisionPrimitive, WamModel, wam_collision_primitives
from wam_description.scene import Scene

from pregrasp_planner.collision.arm_geometry import ArmGeometry, HeldShapes, WorldShape
from pregrasp_planner.collision.model import (HELD_CLEARANCE_M, HELD_OBJECT_VS_ARM,
                                              SELF_GROUPS, SELF_QUERIES, STATIC_GROUPS,
                                              SUPPORT_CLEARANCE_M, HeldObject, group_of)
from pregrasp_planner.collision.fcl_backend import FclChecker, make_geometry

__all__ = ["CollisionChecker", "HandShape", "shape_key", "HeldObject", "CONTACT_MARGIN_M",
           "NEAR_FURNITURE_M", "SUPPORT_CLEARANCE_M", "HELD_CLEARANCE_M", "SELF_GROUPS",
           "SELF_QUERIES", "HELD_OBJECT_VS_ARM", "make_geometry"]

#: Distance under which a path sample counts as skimming [m]: the arm to furniture or to HERB's
#: body, or a held object to anything it is checked against (see
#: :meth:`CollisionChecker.near_obstacle` and :mod:`.dense_check`).
NEAR_FURNITURE_M = 0.003
#: Clearance [m] below which the C++ check (:mod:`.arm_geometry`) reports a collision: coal and
#: fcl (and the validators) disagree on micrometre contacts, so the planner stays this far off.
CONTACT_MARGIN_M = 1e-4
#: The self queries against the static groups only (what near_obstacle adds to furniture: HERB's
#: body and the arm's own base housing).
_BODY_QUERIES: tuple[tuple[str, tuple[str, ...]], ...] = tuple(
    (a, tuple(o for o in others if o in STATIC_GROUPS)) for a, others in SELF_QUERIES
    if any(o in STATIC_GROUPS for o in others))


#: A hand shape: a preshape name or finger joint angles [rad] by joint name.
HandShape = Union[str, Mapping[str, float]]


def shape_key(shape: HandShape) -> Hashable:
    """A dictionary key for a hand shape (angle mappings are not hashable)."""
    return shape if isinstance(shape, str) else tuple(sorted(shape.items()))


def _grown(prim: CollisionPrimitive, by_m: float) -> CollisionPrimitive:
    """``prim`` with every face moved out by ``by_m`` [m] (box corners grow square)."""
    if prim.kind == "box":
        dims = tuple(d + 2 * by_m for d in prim.dims)
    elif prim.kind == "cylinder":
        dims = (prim.dims[0] + by_m, prim.dims[1] + 2 * by_m)
    else:  # sphere (r,), capsule (r, length): the segment stays, the radius grows
        dims = (prim.dims[0] + by_m, *prim.dims[1:])
    return dataclasses.replace(prim, dims=dims)


def _same_object(a: HeldObject, b: HeldObject) -> bool:
    """True if a and b are the same object with the same shapes (where it sits in the hand,
    ``T_grasp_object``, aside): one geometry serves both."""
    return a.name == b.name and len(a.primitives) == len(b.primitives) and all(
        ka == kb and tuple(da) == tuple(db) and np.array_equal(Ta, Tb)
        for (ka, da, Ta), (kb, db, Tb) in zip(a.primitives, b.primitives))


class CollisionChecker:
    """Collision queries for one scene and one hand preshape.

    Not thread-safe (it keeps fcl objects and pinocchio Data); make one per thread or process.

    Attributes:
        fcl: the python-fcl implementation (:class:`.FclChecker`), exact contact, no margin.
        checks: number of :meth:`is_valid` calls (benchmarks read it).
    """

    def __init__(self, wam: WamModel, scene: Scene, hand_preshape: HandShape | None = None
                 ) -> None:
        self.wam = wam
        self.scene = scene
        self.model = wam.model
        self.hand_preshape = hand_preshape or wam.hand_preshape
        self._fcl = FclChecker(self.model, scene, self.hand_preshape, wam.body_primitives)
        self._arm_geometries: dict[tuple[Hashable, str], ArmGeometry] = {}  # (shape, kind)
        # kind ('held', 'held_near', 'carried', 'carried_near') -> (preshape, held object,
        # checker): one object at a time
        self._held_geometries: dict[str, tuple[Hashable, HeldObject, ArmGeometry]] = {}
        # (q, held, ignore, touch, carried) of the last is_valid call, for near_obstacle
        self._last_query: tuple[np.ndarray, HeldObject | None, frozenset[str],
                                frozenset[str], bool] = (np.zeros(self.model.nq), None,
                                                         frozenset(), frozenset(), False)
        # T_world_object of each scene object (FclChecker has placed them there already)
        self._object_poses: dict[str, np.ndarray] = {
            name: obj.T_world_object(obj.theta_initial_rad) for name, obj in scene.objects.items()}
        # (object, ignore_support) -> object_collides' answer with every object where it is now
        self._object_collisions: dict[tuple[str, bool], bool] = {}
        # Moves are applied lazily: each object's pose has a version (one per move), and the
        # fcl world and every C++ geometry are placed when next used, at the versions they
        # lack. A rotation moves the object at every state while only one or two of the ~10
        # geometries a checker keeps (per preshape and kind) are asked at that pose; placing
        # all of them took 18 % of a failing watering-can rotation's time.
        self._pose_versions: dict[str, int] = {name: 0 for name in scene.objects}
        self._fcl_versions = dict(self._pose_versions)
        self._placed_versions: "weakref.WeakKeyDictionary[ArmGeometry, dict[str, int]]" = \
            weakref.WeakKeyDictionary()
        self.set_hand_preshape(self.hand_preshape)
        self.checks = 0

    # ----------------------------------------------------------------- world
    def set_object_pose(self, name: str, T_world_object: np.ndarray) -> None:
        """Move scene object ``name`` to ``T_world_object`` (4x4) for subsequent checks."""
        if name not in self.scene.objects:
            raise KeyError(f"unknown object {name!r}; scene has {sorted(self.scene.objects)}")
        T = np.array(T_world_object, dtype=float)
        if np.array_equal(self._object_poses[name], T):
            # Already there: a rotation's start search asks this of every IK solution at one
            # object angle, and re-placing costs more than the check it precedes.
            return
        self._object_collisions.clear()
        self._object_poses[name] = T
        self._pose_versions[name] += 1

    @property
    def fcl(self) -> FclChecker:
        """The python-fcl implementation, with every object where it is now."""
        if self._fcl_versions != self._pose_versions:
            self._fcl_versions = self._catch_up(self._fcl_versions, self._fcl.set_object_pose)
        return self._fcl

    def _placed(self, geometry: ArmGeometry) -> ArmGeometry:
        """``geometry`` with every object where it is now (a new geometry is built there)."""
        placed = self._placed_versions.get(geometry)
        if placed != self._pose_versions:
            self._placed_versions[geometry] = self._catch_up(placed, lambda name, T: (
                geometry.set_owner_pose(name, [T @ p.T_object_prim
                                               for p in self.scene.objects[name].geometry])))
        return geometry

    def _catch_up(self, placed: dict[str, int] | None,
                  move: Callable[[str, np.ndarray], None]) -> dict[str, int]:
        """``move(name, T_world_object)`` for every object whose pose version differs from
        ``placed`` (every object for None); returns the versions now placed."""
        for name, version in self._pose_versions.items():
            if placed is None or placed.get(name) != version:
                move(name, self._object_poses[name])
        return dict(self._pose_versions)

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
        key = (name, ignore_support)
        if key not in self._object_collisions:  # valid until an object moves
            self._object_collisions[key] = self.fcl.object_collides(name, ignore_support)
        return self._object_collisions[key]

    def object_turn_clear(self, name: str) -> bool:
        """True if object ``name`` turned to any yaw about its pivot cannot hit furniture
        other than its support or another object (where they are now), proven by its swept
        bounding cylinder, NEAR_FURNITURE_M larger, touching none of them (python-fcl): then
        :meth:`object_collides` is False at every yaw there, and a turn need not ask it."""
        if name not in self.scene.objects:
            raise KeyError(f"unknown object {name!r}; scene has {sorted(self.scene.objects)}")
        return self.fcl.turn_clear(name, NEAR_FURNITURE_M)

    # ------------------------------------------------------------------ arm
    def set_hand_preshape(self, preshape: HandShape) -> None:
        """Use the finger shapes of ``preshape`` from now on: a name of ``HAND_PRESHAPES``
        ('open', 'cage', 'spread_cage', 'closed') or finger joint angles [rad] by joint name
        (a hand between two preshapes, :mod:`.hand_sweep`)."""
        self.hand_preshape = preshape
        self.fcl.set_hand_preshape(preshape)
        # The arm and hand at this preshape, and HERB's static body (group "body").
        self._arm_prims = [(p, group_of(p)) for p in
                           wam_collision_primitives(preshape) + self.wam.body_primitives]
        self._arm_geometry = self._geometry(preshape)
        self._near_geometry = self._geometry(preshape, "near")

    def _geometry(self, preshape: HandShape, kind: str = "world",
                  held: HeldObject | None = None) -> ArmGeometry:
        """The C++ checker of this preshape: 'world' (arm vs world and itself), 'near' (arm vs
        the furniture and HERB's body grown by NEAR_FURNITURE_M), both cached per preshape,
        'held' (world plus ``held`` resting: its support lowered) or 'held_near' (the held
        object's pairs and the arm's with the world and the body, closer than NEAR_FURNITURE_M
        counting as contact); 'carried' / 'carried_near' the same with ``held`` carried: its
        support ordinary furniture, held-vs-world pairs HELD_CLEARANCE_M (+ NEAR_FURNITURE_M
        for near); one held object cached per kind."""
        shape = shape_key(preshape)
        if held is not None:
            cached = self._held_geometries.get(kind)
            if cached is not None and cached[0] == shape and cached[1] is held:
                return cached[2]
            if cached is not None and cached[0] == shape and _same_object(cached[1], held):
                # The same object held elsewhere in the hand: move it instead of rebuilding.
                cached[2].set_held_pose(held.T_grasp_object)
                self._held_geometries[kind] = (shape, held, cached[2])
                return cached[2]
        elif (shape, kind) in self._arm_geometries:
            return self._arm_geometries[(shape, kind)]
        world = self._world_shape_list()
        held_shapes = None
        if kind == "near":
            world = [dataclasses.replace(w, dims=tuple(np.asarray(w.dims) + 2 * NEAR_FURNITURE_M))
                     for w in world if w.owner == "furniture"]
        elif held is not None and kind.startswith("carried"):
            held_shapes = HeldShapes(
                tuple(held.primitives), WamModel.GRASP_FRAME, held.T_grasp_object,
                frozenset(HELD_OBJECT_VS_ARM),
                frozenset(w.name for w in world if w.owner == held.name), ())
        elif held is not None:  # held, held_near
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
        prims, queries = self._arm_prims, SELF_QUERIES
        if kind == "near":  # the body grown like the furniture; of the self pairs only its own
            prims = [(_grown(p, NEAR_FURNITURE_M) if g in STATIC_GROUPS else p, g)
                     for p, g in prims]
            queries = _BODY_QUERIES
        elif kind in ("held_near", "carried_near"):  # the margin does the growing
            queries = _BODY_QUERIES
        near = kind.endswith("_near")
        # Held-vs-arm pairs keep the contact margin: the hand holds the object next to the wrist
        # and forearm, and a 5 mm rule there would forbid wrist turns that touch nothing.
        pair_margins = {"held_world": HELD_CLEARANCE_M + (NEAR_FURNITURE_M if near else 0.0)} \
            if kind.startswith("carried") else None
        geometry = ArmGeometry(self.model, prims, ("wrist_hand",), queries, world, held_shapes,
                               margin_m=NEAR_FURNITURE_M if near else CONTACT_MARGIN_M,
                               static_groups=STATIC_GROUPS, pair_margins_m=pair_margins)
        self._placed_versions[geometry] = dict(self._pose_versions)  # built where they are
        if held is not None:
            self._held_geometries[kind] = (shape, held, geometry)
        else:
            self._arm_geometries[(shape, kind)] = geometry
        return geometry

    # ---------------------------------------------------------------- queries
    def hand_collides(self, T_world_grasp: np.ndarray, ignore_objects: Iterable[str] = ()) -> bool:
        """True if the hand alone, with its grasp frame at ``T_world_grasp`` (4x4), hits the
        world. Cheap pre-check for grasp poses: if it is True, no IK solution can be valid."""
        return self.fcl.hand_collides(T_world_grasp, ignore_objects)

    def is_valid(self, q: np.ndarray, *, held: HeldObject | None = None,
                 ignore_objects: Iterable[str] = (), hand_may_touch: Iterable[str] = (),
                 check_self: bool = True, carried: bool = False) -> bool:
        """True if configuration ``q`` (7 joint angles, rad) is collision-free.

        Args:
            held: an object fixtured in the hand, checked against the world (its own scene copy
                left out) and against the arm links away from the hand.
            carried: ``held`` is off its support (after the lift): it must stay
                HELD_CLEARANCE_M from all furniture, its support included, and the other
                objects; else (at the grasp, lifting) it may rest on its support (lowered by
                SUPPORT_CLEARANCE_M) and only touching counts.
            ignore_objects: scene objects the whole arm may touch.
            hand_may_touch: scene objects only the wrist and hand may touch (the object being
                grasped or caged); the rest of the arm is still checked against them.
            check_self: also check self-collision between non-adjacent links and of the arm
                against HERB's static body (chassis, torso, head, left arm).
        Shapes closer than ``CONTACT_MARGIN_M`` count as touching. Joint limits are not
        checked here (see ``RobotKinematics.within_limits``).
        """
        self.checks += 1
        ignore = frozenset(ignore_objects) | ({held.name} if held is not None else frozenset())
        touch = frozenset(hand_may_touch) - ignore
        carried = carried and held is not None
        self._last_query = (q, held, ignore, touch, carried)
        geometry = self._arm_geometry if held is None else \
            self._geometry(self.hand_preshape, "carried" if carried else "held", held)
        return not self._placed(geometry).collides(q, ignore, touch, check_self)

    def is_valid_fcl(self, q: np.ndarray, *, held: HeldObject | None = None,
                     ignore_objects: Iterable[str] = (), hand_may_touch: Iterable[str] = (),
                     check_self: bool = True, carried: bool = False) -> bool:
        """:meth:`is_valid` answered by python-fcl instead (every shape placed, broadphase
        managers, no contact margin; a carried object's clearance by fcl distance queries): a
        second implementation for the tests and the benchmark's baseline."""
        return self.fcl.is_valid(q, held=held, ignore_objects=ignore_objects,
                                 hand_may_touch=hand_may_touch, check_self=check_self,
                                 carried=carried)

    def near_obstacle(self) -> bool:
        """True if, at the configuration of the last :meth:`is_valid` call, the arm and hand
        are within about ``NEAR_FURNITURE_M`` of furniture or HERB's body (touching or not; box
        corners grow square, so a little more there) or, if that call had a held object,
        anything that call checks is within ``NEAR_FURNITURE_M`` (the held object of the world,
        the arm or the body, the arm of the world or the body; a carried object within
        HELD_CLEARANCE_M + NEAR_FURNITURE_M of the world): one cheap query that tells a path
        check where to look closer. (Self queries here are the body's only.)"""
        q, held, ignore, touch, carried = self._last_query
        if held is None:
            return self._placed(self._near_geometry).collides(q, check_self=True)
        return self._placed(self._geometry(self.hand_preshape,
                                           "carried_near" if carried else "held_near",
                                           held)).collides(q, ignore, touch, check_self=True)

    def first_collision(self, q: np.ndarray, *, held: HeldObject | None = None,
                        ignore_objects: Iterable[str] = (),
                        carried: bool = False) -> tuple[str, str] | None:
        """Names of one colliding shape pair at ``q`` (python-fcl, exact contact; a carried
        object within HELD_CLEARANCE_M counts), or None: for error messages and tests (slower
        than :meth:`is_valid`)."""
        return self.fcl.first_collision(q, held=held, ignore_objects=ignore_objects,
                                        carried=carried)

    def clearance(self, q: np.ndarray, ignore_objects: Iterable[str] = ()) -> float:
        """Smallest distance [m] between the arm/hand and the world at ``q`` (<= 0 in contact)."""
        return self.fcl.clearance(q, ignore_objects)
