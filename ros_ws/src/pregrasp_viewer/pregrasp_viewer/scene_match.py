"""Which packaged scene a recording shows, from its /scene_markers furniture alone.

The simulator names each furniture marker `furniture/<box name>` (wam_sim.markers) with the
box's centre pose and full size. A packaged scene (wam_description/scenes/*.yaml) matches when
it has exactly those boxes and objects (`object/<name>/...`), the boxes each within 1 mm in position and size and 1e-6 in quaternion.
The recording does not name its scene; the view needs it only to recompute s(theta).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from wam_description.scene.loader import DEFAULT_POINTER, SCENES_DIR, load_scene

__all__ = ["furniture_of", "match_scene", "packaged_scenes"]

POSITION_TOL_M = 1e-3
QUAT_TOL = 1e-6
FURNITURE_PREFIX = "furniture/"
OBJECT_PREFIX = "object/"


def packaged_scenes() -> list[str]:
    """The names of the packaged scenes (the default pointer file excluded)."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml") if p.stem != DEFAULT_POINTER)


def furniture_of(markers: Any) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """box name -> (centre [m], quaternion xyzw up to sign, full size [m]) of a MarkerArray's
    furniture markers."""
    out = {}
    for m in markers.markers:
        if m.ns.startswith(FURNITURE_PREFIX):
            o, p, s = m.pose.orientation, m.pose.position, m.scale
            out[m.ns[len(FURNITURE_PREFIX):]] = (np.array([p.x, p.y, p.z]),
                                                 np.array([o.x, o.y, o.z, o.w]),
                                                 np.array([s.x, s.y, s.z]))
    return out


def objects_of(markers: Any) -> set[str]:
    """The object names of a MarkerArray's `object/<name>/<primitive>` markers."""
    return {m.ns.split("/")[1] for m in markers.markers if m.ns.startswith(OBJECT_PREFIX)}


def _same_box(marker: tuple[np.ndarray, np.ndarray, np.ndarray], box: Any) -> bool:
    from scipy.spatial.transform import Rotation
    centre, quat, size = marker
    q_box = Rotation.from_matrix(box.T_world_box[:3, :3]).as_quat()
    return (np.allclose(centre, box.T_world_box[:3, 3], atol=POSITION_TOL_M)
            and np.allclose(size, box.size_xyz_m, atol=POSITION_TOL_M)
            and min(np.abs(quat - q_box).max(), np.abs(quat + q_box).max()) <= QUAT_TOL)


def match_scene(markers: Any) -> str | None:
    """The packaged scene whose furniture and objects the MarkerArray `markers` draws, or
    None."""
    seen, objects = furniture_of(markers), objects_of(markers)
    if not seen:
        return None
    for name in packaged_scenes():
        scene = load_scene(name)
        boxes = {b.name: b for b in scene.furniture}
        if (boxes.keys() == seen.keys() and set(scene.objects) == objects
                and all(_same_box(seen[k], boxes[k]) for k in boxes)):
            return name
    return None
