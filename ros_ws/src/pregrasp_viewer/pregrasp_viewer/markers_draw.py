"""visualization_msgs markers (CUBE, SPHERE, CYLINDER; ADD and DELETEALL) as viser primitives.

A `MarkerLayer` keeps one viser node per (namespace, id) under its root, so a new array of
the same markers (the simulator's /scene_markers at up to 20 Hz while an object moves) only
moves and recolours them. A marker's pose is its frame in `header.frame_id`, which for
/scene_markers is the world; scale is the full size [m]; a cylinder's axis is its z.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import viser

__all__ = ["MarkerLayer", "CUBE", "SPHERE", "CYLINDER", "DELETEALL"]

CUBE, SPHERE, CYLINDER = 1, 2, 3      # visualization_msgs/Marker.type
ADD, DELETEALL = 0, 3                 # visualization_msgs/Marker.action


def _rgb(marker: Any) -> tuple[int, int, int]:
    c = marker.color
    return (int(round(c.r * 255)), int(round(c.g * 255)), int(round(c.b * 255)))


def _pose(marker: Any) -> tuple[np.ndarray, np.ndarray]:
    """(wxyz, position [m]) of a marker's pose."""
    o, p = marker.pose.orientation, marker.pose.position
    wxyz = np.array([o.w, o.x, o.y, o.z], float)
    n = np.linalg.norm(wxyz)
    return (wxyz / n if n > 0 else np.array([1.0, 0, 0, 0])), np.array([p.x, p.y, p.z], float)


def _shape_key(marker: Any) -> tuple:
    """What cannot change without a new node: type and size (rounded to 0.1 mm)."""
    s = marker.scale
    return (int(marker.type), round(s.x, 4), round(s.y, 4), round(s.z, 4))


class MarkerLayer:
    """The markers of one topic under the viser node `root`."""

    def __init__(self, server: viser.ViserServer, root: str) -> None:
        self._server = server
        self._root = root.rstrip("/")
        self._nodes: dict[tuple[str, int], tuple[tuple, Any]] = {}

    def node_names(self) -> list[str]:
        """The viser names of the markers now drawn."""
        return sorted(h.name for _, h in self._nodes.values())

    def show(self, markers: Any | None) -> None:
        """Draw MarkerArray `markers` (None: nothing): its last DELETEALL clears what came
        before it; markers of an unsupported type are skipped."""
        wanted: dict[tuple[str, int], Any] = {}
        for m in (markers.markers if markers is not None else []):
            if m.action == DELETEALL:
                wanted.clear()
            elif m.action == ADD and m.type in (CUBE, SPHERE, CYLINDER):
                wanted[(m.ns, int(m.id))] = m
        for key in [k for k in self._nodes if k not in wanted]:
            self._nodes.pop(key)[1].remove()
        for key, m in wanted.items():
            shape, rgb = _shape_key(m), _rgb(m)
            wxyz, position = _pose(m)
            if key in self._nodes and self._nodes[key][0] == shape:
                handle = self._nodes[key][1]
                handle.wxyz, handle.position = wxyz, position
                if tuple(handle.color) != rgb:
                    handle.color = rgb
                continue
            if key in self._nodes:
                self._nodes.pop(key)[1].remove()
            self._nodes[key] = (shape, self._add(key, m, rgb, wxyz, position))

    def _add(self, key: tuple[str, int], m: Any, rgb: tuple[int, int, int],
             wxyz: np.ndarray, position: np.ndarray) -> Any:
        name = f"{self._root}/{key[0]}/{key[1]}"
        opacity = float(m.color.a) if m.color.a < 0.999 else None
        scene = self._server.scene
        if m.type == CUBE:
            return scene.add_box(name, color=rgb, dimensions=(m.scale.x, m.scale.y, m.scale.z),
                                 wxyz=wxyz, position=position, opacity=opacity)
        if m.type == SPHERE:
            return scene.add_icosphere(name, radius=0.5 * m.scale.x, color=rgb, wxyz=wxyz,
                                       position=position, opacity=opacity)
        return scene.add_cylinder(name, radius=0.5 * m.scale.x, height=m.scale.z, color=rgb,
                                  wxyz=wxyz, position=position, opacity=opacity)
