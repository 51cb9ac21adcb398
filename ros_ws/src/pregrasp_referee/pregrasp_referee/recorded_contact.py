"""Contact checks of a recorded fetch from its MCAP file alone (issue 13, items 1 and 2): the
robot's collision geometry from the URDF on /robot_description (pinocchio, coal), its motion
from /joint_states, the objects' shapes from /scene_markers (``object/<name>/<primitive>``)
placed by their poses on /objects, the furniture from /scene_markers (``furniture/<name>``).

- `hand_in_free_object`: item 1. While an object is free and the fingers are still, no hand
  link may be inside it: the approach, the reach, the moments before the hand closes and after
  it opened.
- `held_clearance`: item 4. The held (fixtured) object's distance to the furniture, once it
  has risen HELD_CLEARANCE_M above where it was grasped: from then on it keeps that
  clearance; below it (the vertical lift off its support) it may not penetrate anything.
- `finger_sweep_contacts`: the world half of item 2. While the fingers move (a grasp closing,
  a release opening, the cage closing and opening), the hand's penetration of the furniture
  and of the object it is not yet holding.

The robot's root link is taken to be the world frame (every scene puts herb_base there).
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from mcap_ros2.reader import read_ros2_messages

__all__ = ["ContactFinding", "HeldClearance", "hand_in_free_object", "finger_sweep_contacts",
           "held_clearance"]

#: Penetration [m] below which a contact is float noise of the recorded poses.
PENETRATION_TOL_M = 1e-4
HAND_LINK_PREFIX = "bh_"
#: The carried object's stated clearance [m] (issue 13 item 4: "for example 5 mm").
HELD_CLEARANCE_M = 0.005
#: What the clearance may lack [m]: distances are exact at the recorded samples; this is the
#: float noise of the recorded poses.
HELD_CLEARANCE_TOL_M = 1e-5
CUBE, SPHERE, CYLINDER, DELETEALL = 1, 2, 3, 3   # visualization_msgs/Marker type / action


@dataclass(frozen=True)
class ContactFinding:
    """The deepest penetration of one hand link into one shape over a spell of samples."""

    what: str            # "hand in free kettle", "finger sweep into furniture/table_top"
    link: str
    depth_m: float
    t_s: float           # seconds from the first joint state

    def __str__(self) -> str:
        return f"{self.what}: {self.link} {1000 * self.depth_m:.1f} mm deep at t = {self.t_s:.2f} s"


def _pose(msg) -> np.ndarray:
    q = msg.orientation
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(q.w, q.x, q.y, q.z).toRotationMatrix()
    T[:3, 3] = [msg.position.x, msg.position.y, msg.position.z]
    return T


def _shape(marker):
    sx, sy, sz = marker.scale.x, marker.scale.y, marker.scale.z
    if marker.type == CUBE:
        return coal.Box(sx, sy, sz)
    if marker.type == SPHERE:
        return coal.Sphere(sx / 2.0)
    if marker.type == CYLINDER:
        return coal.Cylinder(sx / 2.0, sz)
    raise ValueError(f"marker {marker.ns}/{marker.id}: type {marker.type} is not a primitive")


class _Recording:
    def __init__(self, path: Path) -> None:
        topics = ["/robot_description", "/joint_states", "/objects", "/scene_markers"]
        self.stamps_ns, self.q, self.names = [], [], None
        self.objects: list[tuple[int, dict[str, tuple[np.ndarray, str]]]] = []
        self.furniture: dict[str, tuple[object, np.ndarray]] = {}
        object_markers: dict[str, list] = {}
        urdf = None
        for m in read_ros2_messages(str(path), topics=topics):
            msg, topic = m.ros_msg, m.channel.topic
            if topic == "/robot_description":
                urdf = msg.data
            elif topic == "/joint_states":
                self.names = self.names or list(msg.name)
                self.stamps_ns.append(msg.header.stamp.sec * 1_000_000_000
                                      + msg.header.stamp.nanosec)
                self.q.append(dict(zip(msg.name, msg.position)))
            elif topic == "/objects":
                self.objects.append((m.log_time_ns, {s.name: (_pose(s.pose), s.coupling)
                                                     for s in msg.objects}))
            else:
                for marker in msg.markers:
                    if marker.action == DELETEALL or "/" not in marker.ns:
                        continue
                    kind, name = marker.ns.split("/", 1)
                    if kind == "furniture" and name not in self.furniture:
                        self.furniture[name] = (_shape(marker), _pose(marker.pose))
                    elif kind == "object":
                        object_markers.setdefault(name.split("/")[0], []).append(
                            (m.log_time_ns, marker))
        if urdf is None:
            raise ValueError(f"{path}: no /robot_description")
        self.object_times_ns = [t for t, _ in self.objects]
        self.model = pin.buildModelFromXML(urdf)
        self.data = self.model.createData()
        geom = pin.buildGeomFromUrdfString(self.model, urdf, pin.GeometryType.COLLISION)
        self.hand = [g for g in geom.geometryObjects
                     if self.model.frames[g.parentFrame].name.startswith(HAND_LINK_PREFIX)]
        self.hand_names = [self.model.frames[g.parentFrame].name for g in self.hand]
        self.finger_joints = [n for n in (self.names or []) if n.startswith(HAND_LINK_PREFIX)]
        self.object_shapes = {name: self._object_shapes(name, ms)
                              for name, ms in object_markers.items()}

    def _object_shapes(self, name: str, markers: list) -> list[tuple[object, np.ndarray]]:
        """Each primitive's shape and pose in the object frame, from the first markers."""
        log_ns, _ = markers[0]
        T_world_object = self.object_pose(name, log_ns)[0]
        first = [mk for t, mk in markers if t == log_ns]
        return [(_shape(mk), np.linalg.inv(T_world_object) @ _pose(mk.pose)) for mk in first]

    def object_pose(self, name: str, t_ns: int) -> tuple[np.ndarray, str]:
        """The latest /objects state of `name` at or before `t_ns` (the first one before)."""
        k = max(0, bisect.bisect_right(self.object_times_ns, t_ns) - 1)
        return self.objects[k][1][name]

    def hand_poses(self, k: int) -> list[np.ndarray]:
        q = pin.neutral(self.model)
        for j in range(1, self.model.njoints):
            name = self.model.names[j]
            if name in self.q[k]:
                q[self.model.joints[j].idx_q] = self.q[k][name]
        pin.forwardKinematics(self.model, self.data, q)
        # A geometry's placement is in its parent *joint's* frame (bh_base hangs off J7
        # through fixed joints: its link frame is not that joint's).
        return [(self.data.oMi[g.parentJoint] * g.placement).homogeneous for g in self.hand]


def _distance(shape_a, T_a: np.ndarray, shape_b, T_b: np.ndarray) -> float:
    """Signed distance [m] of two shapes (negative: penetration depth)."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    return coal.distance(shape_a, coal.Transform3s(T_a[:3, :3], T_a[:3, 3]),
                         shape_b, coal.Transform3s(T_b[:3, :3], T_b[:3, 3]), request, result)


def _depth(shape_a, T_a: np.ndarray, shape_b, T_b: np.ndarray) -> float:
    """Penetration depth [m] of two shapes (0 when apart)."""
    return max(0.0, -_distance(shape_a, T_a, shape_b, T_b))


def _scan(rec: _Recording, sweeping: bool) -> list[ContactFinding]:
    deepest: dict[tuple[str, str], ContactFinding] = {}
    t0 = rec.stamps_ns[0] if rec.stamps_ns else 0
    for k in range(1, len(rec.q)):
        moving = any(abs(rec.q[k][j] - rec.q[k - 1][j]) > 1e-9 for j in rec.finger_joints)
        if moving != sweeping:
            continue
        targets = []
        for name, shapes in rec.object_shapes.items():
            T_world_object, coupling = rec.object_pose(name, rec.stamps_ns[k])
            if coupling == "free":
                targets += [(f"free {name}", s, T_world_object @ T) for s, T in shapes]
        if sweeping:
            targets += [(f"furniture/{n}", s, T) for n, (s, T) in rec.furniture.items()]
        if not targets:
            continue
        for g, link, T_hand in zip(rec.hand, rec.hand_names, rec.hand_poses(k)):
            for what, shape, T in targets:
                depth = _depth(g.geometry, T_hand, shape, T)
                key = (what, link)
                if depth > PENETRATION_TOL_M and (key not in deepest
                                                  or depth > deepest[key].depth_m):
                    label = ("finger sweep into " if sweeping else "hand in ") + what
                    deepest[key] = ContactFinding(label, link, depth,
                                                  (rec.stamps_ns[k] - t0) / 1e9)
    return sorted(deepest.values(), key=lambda f: -f.depth_m)


def hand_in_free_object(path: Path) -> list[ContactFinding]:
    """Item 1: hand links inside a free object while the fingers are still."""
    return _scan(_Recording(path), sweeping=False)


def finger_sweep_contacts(path: Path) -> list[ContactFinding]:
    """Item 2's world half: the hand's penetrations while its fingers move."""
    return _scan(_Recording(path), sweeping=True)


@dataclass(frozen=True)
class HeldClearance:
    """The carried object's smallest distance to the world after the lift, and where."""

    min_clearance_m: float      # inf when nothing was carried
    closest: str                # "skillet/handle to furniture/table_top"
    t_s: float
    violations: tuple[str, ...]


def held_clearance(path: Path) -> HeldClearance:
    """Item 4 on every joint-state sample while an object is fixtured."""
    rec = _Recording(path)
    t0 = rec.stamps_ns[0] if rec.stamps_ns else 0
    best = (np.inf, "", 0.0)
    violations: list[str] = []
    grasp_z: dict[str, float] = {}
    for k in range(len(rec.q)):
        for name, shapes in rec.object_shapes.items():
            T_world_object, coupling = rec.object_pose(name, rec.stamps_ns[k])
            if coupling != "fixtured":
                grasp_z.pop(name, None)
                continue
            z0 = grasp_z.setdefault(name, float(T_world_object[2, 3]))
            lifted = T_world_object[2, 3] - z0 >= HELD_CLEARANCE_M
            others = [(f"furniture/{n}", sh, T) for n, (sh, T) in rec.furniture.items()]
            for other, other_shapes in rec.object_shapes.items():
                if other != name:
                    T_other = rec.object_pose(other, rec.stamps_ns[k])[0]
                    others += [(other, sh, T_other @ T) for sh, T in other_shapes]
            t_s = (rec.stamps_ns[k] - t0) / 1e9
            for shape, T_object_shape in shapes:
                T = T_world_object @ T_object_shape
                for what, other_shape, T_other in others:
                    d = _distance(shape, T, other_shape, T_other)
                    need = HELD_CLEARANCE_M if lifted else 0.0
                    if lifted and d < best[0]:
                        best = (d, f"{name} to {what}", t_s)
                    if d < need - HELD_CLEARANCE_TOL_M:
                        violations.append(f"held {name} {1000 * d:.2f} mm from {what} at "
                                          f"t = {t_s:.2f} s ({'after' if lifted else 'in'} "
                                          "the lift)")
    return HeldClearance(best[0], best[1], best[2], tuple(violations[:20]))
