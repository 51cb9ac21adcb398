"""The simulator's scene objects: where each is, its pivot axis and handle, and how it moves
with the hand in each coupling (``free``, ``caged``, ``fixtured``; the rules are in
:mod:`wam_sim.sim_state`'s docstring). Units: rad, m; poses 4x4 ``T_a_b``, world z up."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wam_description.scene.geometry import wrap_angle

FloatArray = NDArray[np.float64]

__all__ = ["FREE", "CAGED", "FIXTURED", "ObjectSpec", "ObjectState", "handle_ends"]

FREE, CAGED, FIXTURED = "free", "caged", "fixtured"
_AXIS_EPS_M = 1e-4              # grasp point this close to the pivot axis: angle undefined


def _rot_about_z_axis(xy: FloatArray, angle: float) -> FloatArray:
    """World transform rotating by ``angle`` (rad) about the vertical line through ``xy`` (m)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = xy - T[:2, :2] @ xy
    return T


# ----------------------------------------------------------------------------- objects

@dataclass(frozen=True)
class ObjectSpec:
    """A scene object at start-up: its pose (world) and the pivot axis through it.

    ``pivot_xy_world`` (m) is where the vertical pivot axis meets the world xy plane;
    ``theta_rad`` is the object's yaw about that axis in ``T_world_object``;
    ``handle_ends_in_object`` (2, 3) (m, object frame) are the ends of the handle's axis.
    """

    name: str
    T_world_object: FloatArray
    pivot_xy_world: FloatArray
    theta_rad: float
    handle_ends_in_object: FloatArray


@dataclass
class ObjectState:
    """Live state of one object (see the module docstring for the coupling rules)."""

    name: str
    T_world_object: FloatArray
    theta_rad: float
    pivot_in_object: FloatArray          # a point of the pivot axis, object frame (m)
    handle_ends_in_object: FloatArray    # (2, 3) ends of the handle's axis, object frame (m)
    coupling: str = FREE
    _T_ref: FloatArray = field(default_factory=lambda: np.eye(4))   # pose when coupling began
    _theta_ref: float = 0.0
    _phi_prev: float | None = None       # caged: last grasp-point angle about the axis (rad)
    _delta: float = 0.0                  # caged: unwrapped angle change since caging (rad)
    _T_hand_object: FloatArray = field(default_factory=lambda: np.eye(4))
    planned: bool = False                # caged: the yaw follows a planned path, not the hand

    def pivot_xy_world(self) -> FloatArray:
        """Where the pivot axis currently is (m, world xy)."""
        return (self.T_world_object @ np.append(self.pivot_in_object, 1.0))[:2]

    def hand_to_handle_m(self, T_world_hand: FloatArray, theta_rad: float | None = None
                         ) -> float:
        """Distance (m) from the grasp frame's origin to the handle's axis segment, with the
        object where it is or, given ``theta_rad``, turned about its pivot to that yaw."""
        T_wo = self.T_world_object if theta_rad is None else self.pose_at(theta_rad)
        p = (np.linalg.inv(T_wo) @ np.append(T_world_hand[:3, 3], 1.0))[:3]
        a, b = self.handle_ends_in_object
        ab = b - a
        s = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
        return float(np.linalg.norm(p - (a + s * ab)))

    def _hand_angle(self, T_world_hand: FloatArray) -> float | None:
        """atan2 angle (rad) of the hand position about the pivot axis; None on the axis."""
        rel = T_world_hand[:2, 3] - self.pivot_xy_world()
        return math.atan2(rel[1], rel[0]) if math.hypot(rel[0], rel[1]) >= _AXIS_EPS_M else None

    def couple(self, coupling: str, T_world_hand: FloatArray) -> None:
        """Switch coupling, capturing the references the new coupling measures from."""
        self.coupling = coupling
        self._T_ref = self.T_world_object.copy()
        self._theta_ref = self.theta_rad
        self._delta = 0.0
        self._phi_prev = None
        self.planned = False
        if coupling == CAGED:
            self._phi_prev = self._hand_angle(T_world_hand)
        elif coupling == FIXTURED:
            self._T_hand_object = np.linalg.inv(T_world_hand) @ self.T_world_object

    def turn_to(self, theta_rad: float) -> None:
        """Caged on a planned path: turn about the pivot to yaw ``theta_rad`` (continuous)."""
        delta = theta_rad - self._theta_ref
        pivot = (self._T_ref @ np.append(self.pivot_in_object, 1.0))[:2]
        self.T_world_object = _rot_about_z_axis(pivot, delta) @ self._T_ref
        self.theta_rad = float(theta_rad)

    def pose_at(self, theta_rad: float) -> FloatArray:
        """The pose this object would have turned about its pivot to yaw ``theta_rad``."""
        pivot = self.pivot_xy_world()
        return _rot_about_z_axis(pivot, theta_rad - self.theta_rad) @ self.T_world_object

    def follow(self, T_world_hand: FloatArray) -> bool:
        """Move with the hand according to the coupling; True if the pose changed."""
        if self.coupling == CAGED and self.planned:
            return False  # SimState turns it along the plan
        if self.coupling == CAGED:
            phi, prev = self._hand_angle(T_world_hand), self._phi_prev
            self._phi_prev = phi
            # on the axis the angle is undefined: restart measuring once the hand is off it
            if phi is None or prev is None or phi == prev:
                return False
            self._delta += float(wrap_angle(phi - prev))
            pivot = (self._T_ref @ np.append(self.pivot_in_object, 1.0))[:2]
            self.T_world_object = _rot_about_z_axis(pivot, self._delta) @ self._T_ref
            self.theta_rad = self._theta_ref + self._delta
            return True
        if self.coupling == FIXTURED:
            T = T_world_hand @ self._T_hand_object
            changed = not np.array_equal(T, self.T_world_object)
            # theta = world yaw of the object x axis (as for T_world_object(theta)), unwrapped
            self.theta_rad += float(wrap_angle(math.atan2(T[1, 0], T[0, 0]) - self.theta_rad))
            self.T_world_object = T
            return changed
        return False


def handle_ends(handle: Any) -> FloatArray:
    """(2, 3) ends (m, object frame) of a handle primitive's axis: its z for a cylinder or
    capsule, its longest side for a box, its centre (twice) for a sphere."""
    T = handle.T_object_prim
    if handle.kind in ("cylinder", "capsule"):
        half = 0.5 * handle.length * T[:3, 2]
    elif handle.kind == "box":
        k = int(np.argmax(handle.dims))
        half = 0.5 * handle.dims[k] * T[:3, k]
    else:
        half = np.zeros(3)
    return np.array([T[:3, 3] - half, T[:3, 3] + half])
