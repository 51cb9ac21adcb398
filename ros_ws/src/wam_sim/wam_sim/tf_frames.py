"""The simulator's tf tree: what robot_state_publisher would publish for the URDF the simulator
puts on ``/robot_description``, plus one frame per scene object.

Units: m, rad. Frames: every URDF link is a tf frame; the tree's root is the URDF's root link
("world" for the simulator's URDF: the frame of ``/objects`` and ``/scene_markers`` too). A
joint from link ``parent`` to link ``child`` gives

    T_parent_child = T_parent_origin(xyz, rpy) @ M(q)

with ``rpy`` the URDF's fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) and M(q)
a rotation by q [rad] about the joint's unit ``axis`` (revolute, continuous) or a translation
by q [m] along it (prismatic), the axis given in the joint frame (= the child's frame at q = 0).
Fixed joints go once to ``/tf_static`` (all in one TFMessage, as robot_state_publisher sends
them), moving joints to ``/tf`` at every joint state, with that joint state's stamp. Each scene
object is a frame named as the object, child of the root, on ``/tf`` with the same stamp.

The URDF is parsed here (xml.etree), not taken from pinocchio, so that a test can check these
transforms against pinocchio's forward kinematics of the same URDF as an independent model.

Cost (issue 14: an idle graph stays cheap): the origins are turned into quaternions once; a
tick is a few vector operations for all moving joints, written straight into the serialized
(CDR) message, whose frame names never change: about 0.05 ms a tick, where building and
converting the same TFMessage (15 joints, an object) in rclpy took about 0.3 ms (1.5 % of a
core at 50 Hz).
"""
from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from geometry_msgs.msg import TransformStamped
from numpy.typing import NDArray
from rclpy.serialization import serialize_message
from tf2_msgs.msg import TFMessage

from wam_sim.markers import quat_from_matrix

FloatArray = NDArray[np.float64]

__all__ = ["UrdfJoint", "RobotTf", "SerializedTfMessage", "parse_urdf_joints", "quat_from_rpy",
           "quat_multiply"]

MOVING_KINDS = ("revolute", "continuous", "prismatic")


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> FloatArray:
    """(x, y, z, w) of the URDF rotation Rz(yaw) @ Ry(pitch) @ Rx(roll) (angles in rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton products a ⊗ b of (..., 4) arrays of (x, y, z, w): the rotation a then b in a's
    frame (R(a ⊗ b) = R(a) @ R(b))."""
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _rotate(q: FloatArray, v: FloatArray) -> FloatArray:
    """Vectors v (..., 3) rotated by unit quaternions q (..., 4) (x, y, z, w)."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: ``kind`` (fixed, revolute, continuous, prismatic), the parent and child
    link names, the origin ``xyz`` [m] and ``quat_xyzw`` of T_parent_origin, the unit ``axis``
    in the joint frame ((1, 0, 0), URDF's default, when the file gives none)."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: FloatArray
    quat_xyzw: FloatArray
    axis: FloatArray


def _floats(text: str | None, default: str, what: str) -> list[float]:
    values = [float(v) for v in (text or default).split()]
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: expected 3 finite numbers, got {text!r}")
    return values


def parse_urdf_joints(urdf: str) -> tuple[list[UrdfJoint], str]:
    """The joints of a URDF (document order) and its root link. Raises ``ValueError`` on what
    robot_state_publisher could not place either (floating/planar joints, mimic joints, a link
    with two parents, not exactly one root)."""
    robot = ET.fromstring(urdf)
    links = [link.get("name") for link in robot.findall("link")]
    joints: list[UrdfJoint] = []
    for j in robot.findall("joint"):
        name, kind = j.get("name", ""), j.get("type", "")
        if kind not in ("fixed",) + MOVING_KINDS:
            raise ValueError(f"joint {name!r}: type {kind!r} is not supported (only fixed, "
                             f"{', '.join(MOVING_KINDS)})")
        if j.find("mimic") is not None:
            raise ValueError(f"joint {name!r}: mimic joints are not supported")
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise ValueError(f"joint {name!r} needs a parent and a child link")
        origin = j.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, "0 0 0",
                      f"joint {name!r} origin xyz")
        rpy = _floats(origin.get("rpy") if origin is not None else None, "0 0 0",
                      f"joint {name!r} origin rpy")
        axis_el = j.find("axis")
        axis = np.array(_floats(axis_el.get("xyz") if axis_el is not None else None, "1 0 0",
                                f"joint {name!r} axis"))
        if kind != "fixed":
            norm = float(np.linalg.norm(axis))
            if norm < 1e-12:
                raise ValueError(f"joint {name!r}: zero axis")
            axis = axis / norm
        joints.append(UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""),
                                np.array(xyz), quat_from_rpy(*rpy), axis))
    children = [j.child for j in joints]
    twice = sorted({c for c in children if children.count(c) > 1})
    if twice:
        raise ValueError(f"links with more than one parent joint: {twice}")
    roots = [link for link in links if link not in set(children)]
    if len(roots) != 1:
        raise ValueError(f"a URDF tree has one root link, this one has {roots}")
    return joints, roots[0]


def _set_transform(ts: TransformStamped, xyz: Sequence[float], quat: Sequence[float]) -> None:
    t, r = ts.transform.translation, ts.transform.rotation
    t.x, t.y, t.z = xyz
    r.x, r.y, r.z, r.w = quat


def _stamped(parent: str, child: str) -> TransformStamped:
    ts = TransformStamped(child_frame_id=child)
    ts.header.frame_id = parent
    return ts


class SerializedTfMessage:
    """A TFMessage of fixed (parent, child) frames kept serialized: each call writes only the
    stamp and each transform's 7 numbers into the CDR bytes.

    The byte offsets are found, not computed: a template whose stamps and numbers are
    distinct marker values is serialized by rclpy, and each marker must occur exactly once
    (else ``RuntimeError``), so the layout is rclpy's own, alignment and all.
    """

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        msg = TFMessage(transforms=[_stamped(parent, child) for parent, child in frames])
        markers = []
        for j, ts in enumerate(msg.transforms):
            ts.header.stamp.sec, ts.header.stamp.nanosec = 0x5A5A0000 + j, 0x3A5A0000 + j
            # Finite doubles with a bit pattern no name or stamp byte makes.
            values = [struct.unpack("<d", struct.pack("<Q", 0x7FE1234567890000 + 8 * j + k))[0]
                      for k in range(7)]
            _set_transform(ts, values[:3], values[3:])
            markers.append((struct.pack("<iI", ts.header.stamp.sec, ts.header.stamp.nanosec),
                            struct.pack("<7d", *values)))
        data = serialize_message(msg)
        if data[:2] != b"\x00\x01":   # CDR little endian, as the markers were packed
            raise RuntimeError(f"unexpected CDR encapsulation {data[:2]!r}")
        stamp_idx, value_idx = [], []
        for stamp, values in markers:
            if data.count(stamp) != 1 or data.count(values) != 1:
                raise RuntimeError("TFMessage layout not found in its serialization")
            stamp_idx.append(data.index(stamp) + np.arange(8))
            value_idx.append(data.index(values) + np.arange(56))
        self.size = len(frames)
        self._buf = np.frombuffer(data, dtype=np.uint8).copy()
        self._stamp_idx = np.concatenate(stamp_idx) if frames else np.zeros(0, dtype=int)
        self._value_idx = np.concatenate(value_idx) if frames else np.zeros(0, dtype=int)

    def serialize(self, sec: int, nanosec: int, values: FloatArray) -> bytes:
        """The message with every stamp (sec, nanosec) and transform j's translation [m] and
        rotation (x, y, z, w) from ``values[j]`` = (tx, ty, tz, qx, qy, qz, qw)."""
        numbers = np.ascontiguousarray(values, dtype="<f8").reshape(self.size, 7)
        self._buf[self._value_idx] = numbers.view(np.uint8).ravel()
        stamp = np.frombuffer(struct.pack("<iI", sec, nanosec), dtype=np.uint8)
        self._buf[self._stamp_idx] = np.tile(stamp, self.size)
        return self._buf.tobytes()


class RobotTf:
    """The transforms of one URDF for joint states in the order ``joint_names``.

    Every moving joint of the URDF must be in ``joint_names`` (a frame left without a transform
    would break the tree); other names (none in the simulator) are ignored. ``object_names``
    become frames under the root; a name that is also a link is refused (``ValueError``).
    Not thread-safe: :meth:`dynamic_cdr` reuses one buffer.
    """

    def __init__(self, urdf: str, joint_names: Sequence[str],
                 object_names: Sequence[str] = ()) -> None:
        joints, self.root_frame = parse_urdf_joints(urdf)
        self.link_names = [self.root_frame] + [j.child for j in joints]
        clash = sorted(set(object_names) & set(self.link_names))
        if clash:
            raise ValueError(f"objects named as robot links cannot be tf frames: {clash}")
        self.fixed_joints = [j for j in joints if j.kind == "fixed"]
        self.moving_joints = [j for j in joints if j.kind != "fixed"]
        names = list(joint_names)
        missing = [j.name for j in self.moving_joints if j.name not in names]
        if missing:
            raise ValueError(f"moving URDF joints missing from the joint states: {missing}")
        mj = self.moving_joints
        self._index = np.array([names.index(j.name) for j in mj], dtype=int)
        quat0 = np.array([j.quat_xyzw for j in mj]).reshape(-1, 4)
        axis = np.array([j.axis for j in mj]).reshape(-1, 3)
        prismatic = np.array([j.kind == "prismatic" for j in mj], dtype=float)
        # Precomputed so a tick is a few vector operations: with s, c = sin(q/2), cos(q/2),
        # quat0 ⊗ (axis s, c) = (quat0 ⊗ (axis, 0)) s + quat0 c, and a prismatic joint's
        # child sits at xyz + R(quat0) axis q. The masks zero the other kind's motion.
        self._quat0 = quat0
        self._quat_axis = quat_multiply(quat0, np.concatenate([axis, np.zeros((len(mj), 1))], 1))
        self._half_mask = 0.5 * (1.0 - prismatic)
        self._xyz0 = np.array([j.xyz for j in mj]).reshape(-1, 3)
        self._slide = _rotate(quat0, axis) * prismatic[:, None]
        self._any_prismatic = bool(prismatic.any())
        self.object_names = list(object_names)
        self._dynamic = SerializedTfMessage([(j.parent, j.child) for j in mj] + [
            (self.root_frame, n) for n in self.object_names])
        self._values = np.zeros((len(mj) + len(self.object_names), 7))

    def moving_transforms(self, positions: FloatArray) -> tuple[FloatArray, FloatArray]:
        """T_parent_child of every moving joint (``moving_joints`` order) at joint
        ``positions`` (rad or m, ``joint_names`` order): translations (n, 3) [m] and unit
        quaternions (n, 4) (x, y, z, w)."""
        q = np.asarray(positions, dtype=float)[self._index]
        half = q * self._half_mask
        quat = self._quat_axis * np.sin(half)[:, None] + self._quat0 * np.cos(half)[:, None]
        xyz = self._xyz0 + self._slide * q[:, None] if self._any_prismatic else self._xyz0
        return xyz, quat

    def static_message(self, stamp: Any) -> TFMessage:
        """Every fixed joint's T_parent_child in one message, for ``/tf_static``."""
        out = []
        for j in self.fixed_joints:
            ts = _stamped(j.parent, j.child)
            ts.header.stamp = stamp
            _set_transform(ts, j.xyz.tolist(), j.quat_xyzw.tolist())
            out.append(ts)
        return TFMessage(transforms=out)

    def dynamic_cdr(self, stamp: Any, positions: FloatArray,
                    T_world_objects: Mapping[str, FloatArray]) -> bytes:
        """The serialized TFMessage for ``/tf``: the moving joints at ``positions`` (as in
        :meth:`moving_transforms`) and every object at its pose T_root_object (4x4), all
        stamped ``stamp`` (builtin_interfaces/Time). rclpy publishes the bytes as they are."""
        n = len(self.moving_joints)
        self._values[:n, :3], self._values[:n, 3:] = self.moving_transforms(positions)
        for k, name in enumerate(self.object_names, start=n):
            T = T_world_objects[name]
            self._values[k, :3], self._values[k, 3:] = T[:3, 3], quat_from_matrix(T[:3, :3])
        return self._dynamic.serialize(stamp.sec, stamp.nanosec, self._values)
