"""The rotation's object path: where the object's primitives go as it turns on its pivot.

A scene object's frame lies on its vertical pivot axis (wam_description's ObjectModel:
T_world_object(theta) = Trans(pivot) @ Rz(theta)), so turning it from theta0 to theta moves
every point x of it to Trans(p) Rz(theta - theta0) Trans(-p) x, p the object frame's origin.
The primitives come from the /scene_markers markers `object/<name>/<primitive>` and the pose
from /objects, both taken while the object still stands at theta0. World frame, metres.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["object_marker_poses", "turned", "arcs"]

OBJECT_PREFIX = "object/"


def _T(marker_pose: Any) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    o, p = marker_pose.orientation, marker_pose.position
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix()
    T[:3, 3] = (p.x, p.y, p.z)
    return T


def object_marker_poses(markers: Any, object_name: str) -> list[tuple[Any, np.ndarray]]:
    """(marker, 4x4 world pose) of every marker of `object_name` in a MarkerArray."""
    prefix = f"{OBJECT_PREFIX}{object_name}/"
    return [(m, _T(m.pose)) for m in markers.markers if m.ns.startswith(prefix)]


def _Rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def turned(T_world_x: np.ndarray, pivot_world: np.ndarray, delta_rad: float) -> np.ndarray:
    """The pose `T_world_x` turned by `delta_rad` about the vertical axis through
    `pivot_world` (3,) [m]."""
    to, back = np.eye(4), np.eye(4)
    to[:3, 3], back[:3, 3] = np.asarray(pivot_world, float), -np.asarray(pivot_world, float)
    return to @ _Rz(delta_rad) @ back @ T_world_x


def arcs(primitive_poses: list[np.ndarray], pivot_world: np.ndarray, theta0_rad: float,
         thetas_rad: np.ndarray) -> np.ndarray:
    """(P, K, 3) centre of each of P primitives at each of the K yaws `thetas_rad` [m]."""
    out = np.empty((len(primitive_poses), len(thetas_rad), 3))
    for k, theta in enumerate(np.asarray(thetas_rad, float)):
        for i, T in enumerate(primitive_poses):
            out[i, k] = turned(T, pivot_world, theta - theta0_rad)[:3, 3]
    return out
