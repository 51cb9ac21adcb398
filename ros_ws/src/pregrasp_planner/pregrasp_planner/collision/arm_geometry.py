"""The arm's collision check in C++: a pinocchio GeometryModel (coal shapes) and its broadphase.

:class:`~.collision.CollisionChecker` answers "is configuration q free?" millions of times per
experiment run. Done with python-fcl, every check places each of the ~19 arm shapes from Python
and updates several broadphase managers (about 60 us per check, most of a plan's time). Here the
arm shapes hang off the joints of the robot's pinocchio model, so forward kinematics, shape
placement, the broadphase and the exact tests all run inside one ``pin.computeCollisions``
call (about 10-15 us).

The broadphase is pinocchio's tree manager: one AABB tree per joint, trees of different joints
tested against each other, so shapes on one joint (the world, HERB's static body and the arm's
base all hang on the universe) never cost a test against each other. No pair here joins two
shapes of one joint (static groups do not meet the world; the constructor checks it): with
the body modelled, a check of a free configuration costs about 49 us instead of 60 us with one
AABB tree over all shapes (35 and 38 us without the body; kettle_counter, CPU time, load 0.6).

Every pair that a check may test is a collision pair of the model, tagged with what it is:
arm vs a world owner ("furniture" or a scene object), arm vs arm (the checker's self queries),
held object vs a world owner or vs the arm. A query switches pairs on and off by those tags
(ignored objects, objects only the hand may touch, self-collision on or off), and only the
pairs whose state changes are touched, so repeated queries of one kind cost nothing extra.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import coal
import numpy as np
import pinocchio as pin

from wam_description.models import CollisionPrimitive

__all__ = ["coal_geometry", "WorldShape", "HeldShapes", "ArmGeometry"]


def coal_geometry(kind: str, dims: Sequence[float]) -> coal.CollisionGeometry:
    """coal shape for a primitive kind ('box' full sizes, 'cylinder'/'capsule' (radius,
    length) along z, 'sphere' (radius,)), lengths in m."""
    makers: dict[str, Callable[[], coal.CollisionGeometry]] = {
        "box": lambda: coal.Box(*map(float, dims)),
        "cylinder": lambda: coal.Cylinder(float(dims[0]), float(dims[1])),
        "capsule": lambda: coal.Capsule(float(dims[0]), float(dims[1])),
        "sphere": lambda: coal.Sphere(float(dims[0])),
    }
    if kind not in makers:
        raise ValueError(f"unknown primitive kind {kind!r}; valid: {', '.join(makers)}")
    return makers[kind]()


@dataclass(frozen=True)
class WorldShape:
    """A world shape: ``owner`` is "furniture" or a scene object's name, ``name`` unique (e.g.
    "furniture/table_top"); ``T_world_shape`` (4x4) is where it is (objects move, see
    :meth:`ArmGeometry.set_owner_pose`)."""

    owner: str
    name: str
    kind: str
    dims: tuple[float, ...]
    T_world_shape: np.ndarray


@dataclass(frozen=True)
class HeldShapes:
    """An object fixtured in the hand, as :class:`ArmGeometry` checks it.

    Attributes:
        shapes: (kind, dims, T_object_shape) of each shape in the object frame.
        grasp_frame: frame of the grasp; T_grasp_object: 4x4 object pose in it.
        vs_groups: arm groups it is checked against (those away from the hand).
        skip: names of world shapes it is not checked against (its own scene copy, its
            support surface).
        only_held: world shapes only it is checked against (its support, lowered).
    """

    shapes: tuple[tuple[str, tuple[float, ...], np.ndarray], ...]
    grasp_frame: str
    T_grasp_object: np.ndarray
    vs_groups: frozenset[str]
    skip: frozenset[str]
    only_held: tuple[WorldShape, ...]


@dataclass(frozen=True)
class _Pair:
    kind: str  # "arm_world" | "self" | "held_world" | "held_arm"
    owner: str = ""  # world owner of arm_world / held_world pairs
    near_hand: bool = False  # arm_world: the arm shape is one that may touch a grasped object


def _add_held(model: pin.Model, gm: pin.GeometryModel, held: HeldShapes,
              world_ids: list[tuple[int, WorldShape]], arm_ids: list[tuple[int, str]],
              pair: Callable[[int, int, _Pair], None]) -> list[int]:
    """Add the held object's shapes (on the grasp frame's joint) and the world shapes only it
    is checked against to ``gm``, and its pairs with the world and the arm groups away from
    the hand; the held shapes' geometry ids."""
    fid = model.getFrameId(held.grasp_frame)
    frame = model.frames[fid]
    T_joint_object = frame.placement.homogeneous @ held.T_grasp_object
    held_ids = [gm.addGeometryObject(pin.GeometryObject(
        f"held/{k}", frame.parentJoint, fid, pin.SE3(T_joint_object @ T_os),
        coal_geometry(kind, dims))) for k, (kind, dims, T_os) in enumerate(held.shapes)]
    extra = [(gm.addGeometryObject(pin.GeometryObject(
        s.name, 0, 0, pin.SE3(np.asarray(s.T_world_shape, float)),
        coal_geometry(s.kind, s.dims))), s) for s in held.only_held]
    for h in held_ids:
        for j, shape in world_ids + extra:
            if shape.name not in held.skip:
                pair(h, j, _Pair("held_world", shape.owner))
        for i, group in arm_ids:
            if group in held.vs_groups:
                pair(min(h, i), max(h, i), _Pair("held_arm"))
    return held_ids


class ArmGeometry:
    """Arm shapes on the robot model, world shapes on the universe, optionally a held object on
    the grasp frame's joint, with the collision pairs a check needs.

    Args:
        model: the robot's pinocchio model (shared, not modified).
        arm: the robot's shapes (arm, hand and the static body), with the self-collision
            group of each.
        hand_groups: groups whose shapes may touch a grasped object (``hand_may_touch``).
        self_queries: (group, other groups) pairs checked for self-collision.
        world: furniture and object shapes.
        static_groups: groups fixed to the robot base (HERB's body): no pairs with the world
            (static against static), only self queries and the held object.
        held: an object in the hand, or None.
        margin_m: shapes closer than this [m] count as colliding. coal's and fcl's exact
            tests can disagree on contacts of a few micrometres (seen: 1.5 um between a held
            skillet and the shoulder, free here, colliding for fcl and for the validators),
            so the planner keeps this much clearance and errs on the safe side.
        pair_margins_m: a margin [m] per pair kind ("arm_world", "self", "held_world",
            "held_arm") instead of ``margin_m``: coal keeps one CollisionRequest per pair, so
            a carried object can keep its clearance from the world while the arm keeps only
            the contact margin (pinocchio's broadphase grows each shape's AABB by half of the
            largest margin of its pairs, so no pair within its margin is culled).
    """

    def __init__(self, model: pin.Model, arm: Sequence[tuple[CollisionPrimitive, str]],
                 hand_groups: Sequence[str], self_queries: Sequence[tuple[str, Sequence[str]]],
                 world: Sequence[WorldShape], held: HeldShapes | None = None,
                 margin_m: float = 0.0, static_groups: frozenset[str] = frozenset(),
                 pair_margins_m: Mapping[str, float] | None = None) -> None:
        self.model = model
        self.data = model.createData()
        gm = pin.GeometryModel()
        arm_ids, groups = [], []
        for prim, group in arm:
            fid = model.getFrameId(prim.parent)
            frame = model.frames[fid]
            placement = pin.SE3(frame.placement.homogeneous @ prim.T_link_shape)
            arm_ids.append(gm.addGeometryObject(pin.GeometryObject(
                prim.name, frame.parentJoint, fid, placement, coal_geometry(prim.kind, prim.dims))))
            groups.append(group)
        self._owner_geoms: dict[str, list[int]] = {}
        world_ids = []
        for shape in world:
            gid = gm.addGeometryObject(pin.GeometryObject(
                shape.name, 0, 0, pin.SE3(np.asarray(shape.T_world_shape, float)),
                coal_geometry(shape.kind, shape.dims)))
            world_ids.append((gid, shape))
            self._owner_geoms.setdefault(shape.owner, []).append(gid)
        tags: list[_Pair] = []

        def pair(i: int, j: int, tag: _Pair) -> None:
            objects = gm.geometryObjects
            if objects[i].parentJoint == objects[j].parentJoint:
                # The tree broadphase never tests shapes of one joint against each other.
                raise ValueError(f"collision pair {objects[i].name} / {objects[j].name} is on "
                                 f"one joint ({objects[i].parentJoint})")
            gm.addCollisionPair(pin.CollisionPair(i, j))
            tags.append(tag)

        for i, group in zip(arm_ids, groups):
            for j, shape in world_ids if group not in static_groups else ():
                pair(i, j, _Pair("arm_world", shape.owner, group in hand_groups))
        for a, others in self_queries:
            for i, gi in zip(arm_ids, groups):
                for j, gj in zip(arm_ids, groups):
                    if gi == a and gj in others:
                        pair(min(i, j), max(i, j), _Pair("self"))
        #: (geometry ids, T_joint_grasp, T_object_shape of each) of the held shapes
        self._held: tuple[list[int], np.ndarray, list[np.ndarray]] | None = None
        if held is not None:
            ids = _add_held(model, gm, held, world_ids, list(zip(arm_ids, groups)), pair)
            T_joint_grasp = model.frames[model.getFrameId(held.grasp_frame)].placement.homogeneous
            self._held = (ids, T_joint_grasp, [np.asarray(T, float) for _, _, T in held.shapes])
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        margins = dict(pair_margins_m or {})
        for request, tag in zip(self.geometry_data.collisionRequests, tags):
            request.security_margin = float(margins.get(tag.kind, margin_m))
        self._tags = tags
        self._active = np.ones(len(tags), dtype=bool)
        self._mode: tuple | None = None
        self._manager = pin.TreeBroadPhaseManager_DynamicAABBTreeCollisionManager(
            model, gm, self.geometry_data)

    def set_owner_pose(self, owner: str, T_world_shapes: Sequence[np.ndarray]) -> None:
        """Move the shapes of world owner ``owner`` (in the order they were given) to
        ``T_world_shapes`` (4x4 each)."""
        objects = self.geometry_model.geometryObjects
        for gid, T in zip(self._owner_geoms.get(owner, ()), T_world_shapes):
            objects[gid].placement = pin.SE3(np.asarray(T, dtype=float))

    def set_held_pose(self, T_grasp_object: np.ndarray) -> None:
        """Put the held object at ``T_grasp_object`` (4x4) in the grasp frame: the same shapes
        and pairs as a geometry built with that pose, without the ~13 ms of building one (a
        reach checks that the hand can hold the object at hundreds of grasps, each holding it
        at its own pose)."""
        if self._held is None:
            raise ValueError("this geometry holds no object")
        ids, T_joint_grasp, T_object_shapes = self._held
        T_joint_object = T_joint_grasp @ np.asarray(T_grasp_object, dtype=float)
        objects = self.geometry_model.geometryObjects
        for gid, T_os in zip(ids, T_object_shapes):
            objects[gid].placement = pin.SE3(T_joint_object @ T_os)

    def _set_mode(self, ignore: frozenset[str], touch: frozenset[str], check_self: bool) -> None:
        mode = (ignore, touch, check_self)
        if mode == self._mode:
            return
        want = np.array([
            (t.kind == "self" and check_self)
            or (t.kind == "arm_world" and t.owner not in ignore
                and (t.owner not in touch or not t.near_hand))
            or (t.kind == "held_world" and t.owner not in ignore and t.owner not in touch)
            or t.kind == "held_arm"
            for t in self._tags], dtype=bool)
        gd = self.geometry_data
        for k in np.flatnonzero(want != self._active).tolist():
            (gd.activateCollisionPair if want[k] else gd.deactivateCollisionPair)(k)
        self._active, self._mode = want, mode

    def collides(self, q: np.ndarray, ignore: frozenset[str] = frozenset(),
                 touch: frozenset[str] = frozenset(), check_self: bool = True) -> bool:
        """True if any active pair collides at q (7, rad): the arm against the world owners
        not in ``ignore`` (only its non-hand shapes against owners in ``touch``), against
        itself (``check_self``), and the held object against the world and the arm."""
        self._set_mode(ignore, touch, check_self)
        return bool(pin.computeCollisions(self.model, self.data, self._manager,
                                          np.asarray(q, dtype=float), True))
