"""The robot of /robot_description: its moving joints and the world poses of its links.

yourdfpy parses the URDF string (the same object viser's ViserUrdf draws). Poses are 4x4
homogeneous transforms of each link frame in the URDF's root frame (`world`) [m].
"""
from __future__ import annotations

import io
from typing import Mapping

import numpy as np
import yourdfpy

__all__ = ["RobotModel", "HAND_LINK"]

#: The link whose path a planned trajectory is drawn as: the grasp point (hand base + 0.12 m),
#: where the payload force of c(q) acts.
HAND_LINK = "bh_grasp"


class RobotModel:
    """A URDF and its forward kinematics (yourdfpy). Not thread-safe: FK keeps state."""

    def __init__(self, urdf_xml: str) -> None:
        self.urdf_xml = urdf_xml
        # build_scene_graph/load_meshes: the visual geometry ViserUrdf draws (the URDF's
        # primitives: boxes, cylinders, spheres; no mesh files).
        self.urdf = yourdfpy.URDF.load(io.StringIO(urdf_xml), build_scene_graph=True,
                                       load_meshes=True)
        self.joint_names: tuple[str, ...] = tuple(self.urdf.actuated_joint_names)
        self.root_link: str = self.urdf.base_link

    def configuration(self, positions: Mapping[str, float],
                      default: np.ndarray | None = None) -> np.ndarray:
        """(len(joint_names),) positions in the URDF's actuated-joint order; a joint missing
        from `positions` keeps `default`'s value (zeros when None) [rad]."""
        q = np.zeros(len(self.joint_names)) if default is None else np.array(default, float)
        for i, name in enumerate(self.joint_names):
            if name in positions:
                q[i] = positions[name]
        return q

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every link's 4x4 pose in the root frame at configuration `q` (URDF order)."""
        self.urdf.update_cfg(np.asarray(q, dtype=float))
        return {name: np.array(self.urdf.get_transform(name, self.root_link))
                for name in self.urdf.link_map}

    def link_path(self, link: str, joint_names: tuple[str, ...], Q: np.ndarray,
                  base: Mapping[str, float] | None = None) -> np.ndarray:
        """(K, 3) positions [m] of `link`'s origin along the K rows of `Q` (columns named by
        `joint_names`; every other joint at `base`, else 0)."""
        q0 = self.configuration(base or {})
        idx = [self.joint_names.index(n) for n in joint_names]
        out = np.empty((len(Q), 3))
        for k, row in enumerate(np.asarray(Q, dtype=float)):
            q = q0.copy()
            q[idx] = row
            self.urdf.update_cfg(q)
            out[k] = np.asarray(self.urdf.get_transform(link, self.root_link))[:3, 3]
        return out
