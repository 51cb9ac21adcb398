"""The simulator's world as RViz/Foxglove markers and poses as geometry_msgs (m, world frame).

The furniture is drawn as boxes and every object primitive at its live pose, colored by its
coupling (free, caged, fixtured). Every marker's namespace is the name the scene file gives it:
``furniture/<box>`` and ``object/<object>/<primitive>``. There is no capsule marker type, so a
capsule is a cylinder plus two end spheres (ids 0, 1, 2 in its namespace).
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
from geometry_msgs.msg import Pose
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

# The frame of every marker and of /objects: the root link of the simulator's URDF, so the
# root of its tf tree (wam_sim.tf_frames; the node checks they agree at start-up).
WORLD_FRAME = "world"
_COLORS = {"furniture": (0.6, 0.55, 0.5, 1.0), "free": (0.2, 0.45, 0.85, 1.0),
           "caged": (0.95, 0.6, 0.1, 1.0), "fixtured": (0.2, 0.75, 0.3, 1.0)}


def quat_from_matrix(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) unit quaternion of a rotation matrix (Shepperd's method, stable)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        s = 2.0 * math.sqrt(t + 1.0)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        v = [0.0, 0.0, 0.0]
        v[i], v[j], v[k] = 0.25 * s, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
        q = (v[0], v[1], v[2], (R[k, j] - R[j, k]) / s)
    n = math.sqrt(sum(c * c for c in q))
    return q[0] / n, q[1] / n, q[2] / n, q[3] / n


def pose_msg(T: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a 4x4 pose (m)."""
    p = Pose()
    p.position.x, p.position.y, p.position.z = (float(v) for v in T[:3, 3])
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = quat_from_matrix(T[:3, :3])
    return p


def scene_markers(scene: Any, object_poses: Mapping[str, tuple[np.ndarray, str]],
                  stamp: Any) -> MarkerArray:
    """DELETEALL, then the furniture and every object primitive of `scene` at its pose in
    `object_poses` (name -> (T_world_object, coupling))."""
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id, clear.header.stamp = WORLD_FRAME, stamp
    markers = [clear]
    for box in scene.furniture:
        markers += _marker(f"furniture/{box.name}", 0, "box", box.size_xyz_m, box.T_world_box,
                           _COLORS["furniture"], stamp)
    for name, (T, coupling) in object_poses.items():
        for prim in scene.objects[name].geometry:
            markers += _marker(f"object/{name}/{prim.name}", 0, prim.kind, prim.dims,
                               T @ prim.T_object_prim, _COLORS[coupling], stamp)
    return MarkerArray(markers=markers)


def _marker(ns: str, mid: int, kind: str, dims: Sequence[float], T: np.ndarray,
            color: tuple[float, float, float, float], stamp: Any) -> list[Marker]:
    m = Marker(ns=ns, id=mid, action=Marker.ADD, pose=pose_msg(T), color=ColorRGBA(
        r=color[0], g=color[1], b=color[2], a=color[3]))
    m.header.frame_id, m.header.stamp = WORLD_FRAME, stamp
    if kind == "box":
        m.type = Marker.CUBE
        m.scale.x, m.scale.y, m.scale.z = (float(d) for d in dims)
        return [m]
    if kind == "sphere":
        m.type = Marker.SPHERE
        m.scale.x = m.scale.y = m.scale.z = 2.0 * float(dims[0])
        return [m]
    m.type = Marker.CYLINDER
    m.scale.x = m.scale.y = 2.0 * float(dims[0])
    m.scale.z = float(dims[1])
    if kind != "capsule":
        return [m]
    out = [m]   # no capsule marker type: a cylinder plus two end spheres
    for k, sign in ((1, 1.0), (2, -1.0)):
        cap = np.eye(4)
        cap[2, 3] = sign * 0.5 * float(dims[1])
        out += _marker(ns, mid + k, "sphere", dims[:1], T @ cap, color, stamp)
    return out
