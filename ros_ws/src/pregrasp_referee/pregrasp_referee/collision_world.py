"""The referee's collision world: pinocchio's geometry of the robot, built from the URDF text
(``buildGeomFromUrdfString``; capsules arrive as a cylinder plus two spheres), plus the scene's
furniture and objects as coal shapes, with the collision pairs of one query mode. Not the
planner's python-fcl checker: the two stacks are meant to disagree only by their margins.

The robot's shapes include HERB's static body (links fixed to the world through fixed joints
only: the chassis, torso, head and resting left arm, and the right wam_base). Those are checked
against everything that moves (the arm, the hand, a moving or held object) and not against
the static world nor each other: a plan cannot change a pair that never moves.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Mapping, Sequence

import coal
import numpy as np
import pinocchio as pin

from wam_description.models import ALLOWED_COLLISION_PAIRS, GRASP_FRAME, HAND_BASE_FRAME, WamModel
from wam_description.scene import Scene

Preshape = str | Mapping[str, float]  # a name of wam.hand_preshapes, or finger angles [rad]

#: Links from this joint's child on (wrist, hand) may touch a caged or held object: they hold it.
WRIST_JOINT = "wam_j5"
#: A resting or held object may sink this far into its support (or a destination surface) before
#: it counts as a collision: its frame is exactly on the top at rest, so a zero-margin test
#: would flag mere touching.
SUPPORT_SINK_TOL_M = 2e-3


def static_links(urdf: str) -> frozenset[str]:
    """Links joined to the URDF root through fixed joints only (they never move)."""
    root = ET.fromstring(urdf)
    joints = {j.find("child").get("link"): (j.find("parent").get("link"), j.get("type"))
              for j in root.iter("joint")}
    static: set[str] = set()
    for link in (ln.get("name") for ln in root.iter("link")):
        chain, fixed = link, True
        while chain in joints and fixed:
            chain, kind = joints[chain]
            fixed = kind == "fixed"
        if fixed:
            static.add(link)
    return frozenset(static)


def urdf_tree(urdf: str) -> tuple[dict[str, str], dict[str, list[str]]]:
    """(parent link of every child link, collision element names of every link in file order)."""
    root = ET.fromstring(urdf)
    parent = {j.find("child").get("link"): j.find("parent").get("link")
              for j in root.iter("joint")}
    names = {ln.get("name"): [c.get("name", "") for c in ln.findall("collision")]
             for ln in root.iter("link")}
    return parent, names


def coal_geometry(kind: str, dims: Sequence[float]) -> coal.CollisionGeometry:
    """The coal shape of a scene primitive (dims in m, as in the scene files)."""
    if kind == "box":
        return coal.Box(*dims)
    if kind == "cylinder":
        return coal.Cylinder(dims[0], dims[1])
    if kind == "capsule":
        return coal.Capsule(dims[0], dims[1])
    if kind == "sphere":
        return coal.Sphere(dims[0])
    raise ValueError(f"unknown primitive kind {kind!r}")


def _strip_part(name: str) -> str:
    # A URDF capsule is a cylinder + two end spheres: report them as one shape.
    for suffix in ("_end_a", "_end_b"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


class CollisionWorld:
    """pinocchio GeometryModel of arm + hand (full model, fingers at a preshape), furniture and
    objects, with the collision pairs of one query mode.

    ``moving_object``: ``object_name`` is moved per sample (turning on its pivot, or held); it is
    then checked against the world (its support and the destination surfaces replaced by copies
    lowered by SUPPORT_SINK_TOL_M) and against the arm links before the wrist.
    ``hand_may_touch``: links from the wrist on are not checked against ``object_name``.
    """

    def __init__(self, wam: WamModel, scene: Scene, preshape: Preshape = "open",
                 object_name: str | None = None, moving_object: bool = False,
                 hand_may_touch: bool = True) -> None:
        self.wam, self.scene, self.preshape = wam, scene, preshape
        self.model = wam.full_model
        self.data = self.model.createData()
        self.grasp_fid = self.model.getFrameId(GRASP_FRAME)
        if object_name is not None and object_name not in scene.objects:
            raise KeyError(f"unknown object {object_name!r}; scene has {sorted(scene.objects)}")
        self.object_name = object_name
        gm = pin.buildGeomFromUrdfString(self.model, wam.urdf, pin.COLLISION)
        parent, coll_names = urdf_tree(wam.urdf)
        self._name_robot_geometry(gm, parent, coll_names)
        furniture, static_objects = self._add_world_shapes(gm)
        pairs = self._world_pairs(gm, furniture, static_objects, moving_object, hand_may_touch)
        pairs |= self._self_pairs(parent, coll_names)
        for a, b in sorted(pairs):
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.gm = gm
        self.gd = pin.GeometryData(gm)
        self.pairs = [(cp.first, cp.second) for cp in gm.collisionPairs]

    def _name_robot_geometry(self, gm: pin.GeometryModel, parent: dict[str, str],
                             coll_names: dict[str, list[str]]) -> None:
        """Sets names/link_of of the robot shapes and the wrist-on and hand shape ids."""
        self.link_of: dict[int, str] = {}
        self.names: list[str] = []
        for gid, go in enumerate(gm.geometryObjects):
            link = self.model.frames[go.parentFrame].name
            # pinocchio names a link's shapes <link>_<i> in file order; show the URDF names.
            tail = go.name.rsplit("_", 1)[-1]
            idx = int(tail) if tail.isdigit() else -1
            urdf_names = coll_names.get(link, [])
            label = urdf_names[idx] if 0 <= idx < len(urdf_names) and urdf_names[idx] else go.name
            self.link_of[gid] = link
            self.names.append(f"robot/{_strip_part(label)}")
        robot = list(range(len(self.names)))
        self.robot_ids = robot
        fixed = static_links(self.wam.urdf)
        #: Robot shapes that never move (HERB's body, the right wam_base).
        self.static_ids = frozenset(g for g in robot if self.link_of[g] in fixed)
        wrist = ET.fromstring(self.wam.urdf).find(f".//joint[@name='{WRIST_JOINT}']/child")
        wrist_link = wrist.get("link")
        self.near_hand = {g for g in robot if self._descends(self.link_of[g], wrist_link, parent)}
        self.hand_ids = [g for g in robot
                         if self._descends(self.link_of[g], HAND_BASE_FRAME, parent)]

    def _add(self, gm: pin.GeometryModel, name: str, geom: coal.CollisionGeometry,
             T_world_shape: np.ndarray) -> int:
        """Adds a world-fixed shape (pose 4x4, m) and returns its geometry id."""
        gid = gm.addGeometryObject(pin.GeometryObject(name, 0, 0, pin.SE3(T_world_shape), geom))
        self.names.append(name)
        return gid

    def _add_world_shapes(self, gm: pin.GeometryModel) -> tuple[dict[str, int], list[int]]:
        """Adds furniture and objects at their initial poses; sets ``moving`` (the shapes of
        object_name). Returns (furniture id by name, ids of the other objects' shapes)."""
        furniture = {b.name: self._add(gm, f"furniture/{b.name}", coal.Box(*b.size_xyz_m),
                                       b.T_world_box)
                     for b in self.scene.furniture}
        static_objects: list[int] = []
        # Shapes of object_name: (geometry id, T_object_prim), re-placed by place().
        self.moving: list[tuple[int, np.ndarray]] = []
        for name, obj in self.scene.objects.items():
            T0 = obj.T_world_object(obj.theta_initial_rad)
            for prim in obj.geometry:
                gid = self._add(gm, f"{name}/{prim.name}", coal_geometry(prim.kind, prim.dims),
                                T0 @ prim.T_object_prim)
                if name == self.object_name:
                    self.moving.append((gid, np.asarray(prim.T_object_prim)))
                else:
                    static_objects.append(gid)
        return furniture, static_objects

    def _world_pairs(self, gm: pin.GeometryModel, furniture: dict[str, int],
                     static_objects: list[int], moving_object: bool,
                     hand_may_touch: bool) -> set[tuple[int, int]]:
        """Robot-world and robot-object pairs, plus the moving object's pairs (which adds the
        lowered copies of the surfaces it may rest on). Static robot shapes are paired with the
        object only if it moves."""
        robot = self.robot_ids
        target = [g for g, _ in self.moving]
        pairs: set[tuple[int, int]] = set()
        for r in robot:
            if r in self.static_ids:
                if moving_object:
                    pairs.update((r, t) for t in target)
                continue
            pairs.update((r, w) for w in list(furniture.values()) + static_objects)
            if not (hand_may_touch and r in self.near_hand):
                pairs.update((r, t) for t in target)
        if moving_object and self.object_name is not None:
            world = self._moving_object_world(gm, furniture, static_objects)
            for t in target:
                pairs.update((t, w) for w in world)
                pairs.update((r, t) for r in robot if r not in self.near_hand)
        return pairs

    def _moving_object_world(self, gm: pin.GeometryModel, furniture: dict[str, int],
                             static_objects: list[int]) -> list[int]:
        """Ids the moving object is checked against; adds the lowered surface copies."""
        # Surfaces the object may rest on: its support and every destination surface. The
        # object is checked against copies lowered by SUPPORT_SINK_TOL_M, so standing on
        # them is fine and sinking into them (or hitting their sides) is not.
        surfaces = {self.scene.objects[self.object_name].support} | {
            d.surface for d in self.scene.destinations.values()}
        world = static_objects + [g for n, g in furniture.items() if n not in surfaces]
        for box in self.scene.furniture:
            if box.name in surfaces:
                T = np.array(box.T_world_box)
                T[2, 3] -= SUPPORT_SINK_TOL_M
                world.append(self._add(gm, f"furniture/{box.name}", coal.Box(*box.size_xyz_m), T))
        return world

    def _self_pairs(self, parent: dict[str, str],
                    coll_names: dict[str, list[str]]) -> set[tuple[int, int]]:
        """Robot self pairs: not both static, not on adjacent links, not allowed."""
        robot = self.robot_ids
        pairs: set[tuple[int, int]] = set()
        for a in robot:
            for b in robot:
                if a < b and not (a in self.static_ids and b in self.static_ids) \
                        and not self._may_touch(self.link_of[a], self.link_of[b], parent,
                                                coll_names):
                    pairs.add((a, b))
        return pairs

    @staticmethod
    def _descends(link: str, ancestor: str, parent: dict[str, str]) -> bool:
        while link is not None:
            if link == ancestor:
                return True
            link = parent.get(link)
        return False

    @staticmethod
    def _may_touch(a: str, b: str, parent: dict[str, str], coll: dict[str, list[str]]) -> bool:
        """Same link, allowed pair, or adjacent in the URDF tree (joined through links that
        carry no collision geometry, e.g. wam_link7 -> wam_flange -> wam_ft_sensor)."""
        if a == b or frozenset((a, b)) in ALLOWED_COLLISION_PAIRS:
            return True
        for x, y in ((a, b), (b, a)):
            p = parent.get(x)
            while p is not None:
                if p == y:
                    return True
                if coll.get(p):
                    break
                p = parent.get(p)
        return False

    def place(self, q_arm: np.ndarray, T_world_object: np.ndarray | None = None,
              T_grasp_object: np.ndarray | None = None) -> np.ndarray:
        """FK at q_arm (7, rad) with the fingers at the preshape; moves object_name to
        T_world_object, or to the grasp frame @ T_grasp_object. Returns the object pose used."""
        qf = self.wam.arm_q_to_full_q(q_arm, self.preshape)
        pin.forwardKinematics(self.model, self.data, qf)
        pin.updateFramePlacement(self.model, self.data, self.grasp_fid)
        pin.updateGeometryPlacements(self.model, self.data, self.gm, self.gd)
        if T_grasp_object is not None:
            T_world_object = self.T_world_grasp() @ np.asarray(T_grasp_object, dtype=float)
        if T_world_object is not None:
            for gid, T_op in self.moving:
                self.gd.oMg[gid] = pin.SE3(T_world_object @ T_op)
        return T_world_object

    def T_world_grasp(self) -> np.ndarray:
        """Pose (4x4) of bh_grasp after :meth:`place`."""
        return self.data.oMf[self.grasp_fid].homogeneous.copy()

    def colliding_pairs(self) -> list[tuple[str, str]]:
        """Names of the colliding shape pairs at the last :meth:`place`."""
        if not pin.computeCollisions(self.gm, self.gd, False):
            # Nothing collides, the common case: reading thousands of results back through
            # the binding costs ~4 ms, most of a plan's validation.
            return []
        results = self.gd.collisionResults
        return sorted({(self.names[a], self.names[b])
                       for k, (a, b) in enumerate(self.pairs) if results[k].isCollision()})


def collision_free_at(world: CollisionWorld, q: np.ndarray) -> bool:
    """Single-configuration verdict with a prepared world (objects static)."""
    world.place(q)
    return not pin.computeCollisions(world.gm, world.gd, True)


def coal_transform(T: np.ndarray) -> coal.Transform3s:
    """A 4x4 pose as coal's rigid transform."""
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))

