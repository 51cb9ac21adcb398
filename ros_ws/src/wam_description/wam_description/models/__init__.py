"""Pinocchio model of one HERB arm: Barrett WAM 7-DoF + F/T spacer + BarrettHand BH8-282.

``load_wam()`` builds the URDF (:mod:`urdf_builder`), parses it with pinocchio, applies the
reflected motor inertia as ``armature`` (URDF has no field for it), and reduces the model to the 7
arm joints with the fingers locked at a preshape. Results are cached per (base pose, preshape),
like pyroboplan's ``models`` module: treat the returned models as read-only and create your own
``pin.Data`` from them.

Conventions: SI units; world z up, gravity (0, 0, -9.81) m/s² in world. J1 uses HERB's
range 0.5416..5.7416 rad (herb.md §4, see :mod:`.wam_parameters`); q = 0 (outside it) is the
arm straight forward (world +x for an identity base pose), horizontal at the shoulder height.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar, Mapping

import numpy as np
import pinocchio as pin

from . import wam_parameters as wp
from .collision_geometry import (ALLOWED_COLLISION_PAIRS, BODY_LINK, LEFT_ARM_LINK,
                                 LINK_COLLISION_PRIMITIVES, CollisionPrimitive,
                                 is_collision_allowed, wam_collision_primitives)
from .herb_body import BODY_COLLISION_PRIMITIVES, BODY_LINKS
from .urdf_builder import build_urdf

__all__ = [
    "WamModel", "load_wam", "build_urdf", "CollisionPrimitive", "wam_collision_primitives",
    "LINK_COLLISION_PRIMITIVES", "ALLOWED_COLLISION_PAIRS", "is_collision_allowed",
    "BODY_COLLISION_PRIMITIVES", "BODY_LINKS", "BODY_LINK", "LEFT_ARM_LINK",
    "GRASP_FRAME", "PALM_FRAME", "FLANGE_FRAME", "HAND_BASE_FRAME", "WRIST_FRAME", "SHOULDER_FRAME",
    "Q_HOME_RAD",
]

GRASP_FRAME = "bh_grasp"  # hand base + 0.12 m: grasp point, where the payload force is applied
PALM_FRAME = "bh_palm"  # hand base + 0.08 m: palm face
FLANGE_FRAME = "wam_flange"  # Barrett frame 7: wrist centre + 0.06 m
HAND_BASE_FRAME = "bh_base"  # wrist centre + 0.072 m, yaw +pi/2
WRIST_FRAME = "wam_link7"  # wrist centre (J5/J6/J7 intersection), as herb_description's wam7
SHOULDER_FRAME = "wam_shoulder"  # Barrett DH frame 0 (J1/J2 intersection)

# Home posture [rad] (our choice): the upper arm up, elbow above the right shoulder at about
# (0.08, -0.21, 1.47) m in herb_base, the grasp point in front of the chest at about
# (0.29, 0.17, 1.23), behind every table and counter edge, the hand turned as the previous home
# turned it (within 3 deg: the rotation planner tries the caging grasps nearest the hand's pose
# at home first). Clearances: >= 11 cm from the world in all four scenes, 7.5 cm from HERB's
# body; every joint >= 0.4 rad inside its limits. Found by sampling and a local search (checked
# by tests/unit/pregrasp_planner/test_collision.py and tests/unit/wam_description/
# test_robot_model.py). The arm cannot hang low any more: with the body modelled, no sampled
# configuration with the grasp point below 0.78 m is free in all four scenes (the chassis fills
# the space below the table, counters and a cabinet flank it), and the previous home (-0.19,
# -1.70, -1.24, 2.20, -0.19, -0.80, -0.20) put the hand inside the Segway base. With HERB's J1
# range this is the shoulder twin (q1 + pi, -q2, q3 + pi) of the posture found then,
# (0.11, 1.60, -2.06, ...), whose J1 lies in HERB's stop band: links 3..7 are where they were,
# only the J1/J2 housings turn half a revolution about their axes.
Q_HOME_RAD: tuple[float, ...] = (3.25, -1.60, 1.08, 2.41, -3.07, 0.34, -0.40)


def _readonly(values: object) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class WamModel:
    """Everything a planner needs about the arm. Arrays are read-only, (7,) unless stated.

    Attributes:
        full_model: pinocchio model with the 8 finger joints (nq = 15).
        model: the 7-joint arm model, fingers locked at ``hand_preshape`` (``buildReducedModel``);
            its joint order is ``arm_joint_names``.
        hand_preshape: name of the preshape ``model`` is locked at.
        q_lower, q_upper [rad]; v_max_rad_s; a_max_rad_s2 (our choice: 2x v_max per s).
        tau_peak_nm: joint-side peak torque (the URDF effort); tau_continuous_nm: joint-side
            continuous; motor_peak_nm: per-motor peak for the differential constraint.
        transmission: ratios and the joint->motor torque map of the J2/J3, J5/J6 differentials.
        armature [kg·m²]: reflected motor inertia, already applied to both models.
        collision_primitives: arm + hand shapes in ``model``'s frames (fingers frozen in bh_base).
        body_primitives: HERB's static body and resting left arm (:mod:`.herb_body`), on the
            fixed frames ``herb_body`` / ``herb_left_arm`` (= herb_base).
        allowed_collision_pairs: link pairs whose shapes may overlap.
        urdf: the full URDF text; T_world_base: 4x4 pose of herb_base in world.
        q_home [rad]: collision-free, in-limit home posture; gravity (3,) [m/s²] in world.
    """

    full_model: pin.Model
    model: pin.Model
    arm_joint_names: tuple[str, ...]
    hand_joint_names: tuple[str, ...]
    hand_preshape: str
    hand_preshapes: Mapping[str, Mapping[str, float]]
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max_rad_s: np.ndarray
    a_max_rad_s2: np.ndarray
    tau_peak_nm: np.ndarray
    tau_continuous_nm: np.ndarray
    motor_peak_nm: np.ndarray
    transmission: wp.Transmission
    armature: np.ndarray
    collision_primitives: tuple[CollisionPrimitive, ...]
    body_primitives: tuple[CollisionPrimitive, ...]
    allowed_collision_pairs: frozenset[frozenset[str]]
    urdf: str
    T_world_base: np.ndarray
    q_home: np.ndarray
    gravity: np.ndarray

    GRASP_FRAME: ClassVar[str] = GRASP_FRAME
    PALM_FRAME: ClassVar[str] = PALM_FRAME
    FLANGE_FRAME: ClassVar[str] = FLANGE_FRAME
    HAND_BASE_FRAME: ClassVar[str] = HAND_BASE_FRAME
    WRIST_FRAME: ClassVar[str] = WRIST_FRAME
    SHOULDER_FRAME: ClassVar[str] = SHOULDER_FRAME

    def hand_q(self, preshape: str | Mapping[str, float] | None = None) -> dict[str, float]:
        """Finger joint angles [rad] of a preshape name or mapping (default: ``hand_preshape``)."""
        shape = self.hand_preshape if preshape is None else preshape
        angles = self.hand_preshapes[shape] if isinstance(shape, str) else shape
        unknown = set(angles) - set(self.hand_joint_names)
        if unknown:
            raise KeyError(f"unknown hand joints {sorted(unknown)}")
        return {n: float(angles.get(n, 0.0)) for n in self.hand_joint_names}

    def arm_q_to_full_q(self, q_arm: np.ndarray,
                        preshape: str | Mapping[str, float] | None = None) -> np.ndarray:
        """Configuration (nq = 15) of ``full_model`` from 7 arm angles [rad] and a hand preshape."""
        q_arm = np.asarray(q_arm, dtype=float).reshape(len(self.arm_joint_names))
        angles = dict(zip(self.arm_joint_names, q_arm)) | self.hand_q(preshape)
        return _full_q(self.full_model, angles)

    def full_q_to_arm_q(self, q_full: np.ndarray) -> np.ndarray:
        """The 7 arm angles [rad] out of a ``full_model`` configuration."""
        q_full = np.asarray(q_full, dtype=float)
        return np.array([q_full[self.full_model.joints[self.full_model.getJointId(n)].idx_q]
                         for n in self.arm_joint_names])

    def frame_id(self, name: str) -> int:
        """Frame index in ``model``; raises ``KeyError`` for an unknown frame."""
        if not self.model.existFrame(name):
            raise KeyError(name)
        return self.model.getFrameId(name)


def _full_q(model: pin.Model, angles: Mapping[str, float]) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in angles.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def _apply_armature(model: pin.Model, names: tuple[str, ...]) -> None:
    # URDF cannot carry rotor inertia; without it the joint-space inertia of J1/J2 is ~30% low.
    armature = np.array(model.armature, dtype=float)
    for name, value in zip(names, wp.ARMATURE_KGM2):
        armature[model.joints[model.getJointId(name)].idx_v] = value
    model.armature = armature


@functools.lru_cache(maxsize=32)
def _load_cached(T_key: tuple[float, ...], hand_preshape: str) -> WamModel:
    T = np.array(T_key, dtype=float).reshape(4, 4)
    urdf = build_urdf(T)
    full = pin.buildModelFromXML(urdf)
    gravity = pin.Motion(np.array(wp.GRAVITY_WORLD_M_S2), np.zeros(3))
    full.gravity = gravity
    _apply_armature(full, wp.ARM_JOINT_NAMES)
    q_ref = _full_q(full, dict(wp.HAND_PRESHAPES[hand_preshape]))
    lock = [full.getJointId(n) for n in wp.HAND_JOINT_NAMES]
    reduced = pin.buildReducedModel(full, lock, q_ref)
    reduced.gravity = gravity
    _apply_armature(reduced, wp.ARM_JOINT_NAMES)
    if tuple(reduced.names[1:]) != wp.ARM_JOINT_NAMES:
        raise RuntimeError(f"unexpected joint order {tuple(reduced.names)}")
    q_home = _readonly(Q_HOME_RAD)
    return WamModel(
        full_model=full, model=reduced,
        arm_joint_names=wp.ARM_JOINT_NAMES, hand_joint_names=wp.HAND_JOINT_NAMES,
        hand_preshape=hand_preshape, hand_preshapes=wp.HAND_PRESHAPES,
        q_lower=_readonly(wp.Q_LOWER_RAD), q_upper=_readonly(wp.Q_UPPER_RAD),
        v_max_rad_s=_readonly(wp.V_MAX_RAD_S), a_max_rad_s2=_readonly(wp.A_MAX_RAD_S2),
        tau_peak_nm=_readonly(wp.TAU_PEAK_NM), tau_continuous_nm=_readonly(wp.TAU_CONTINUOUS_NM),
        motor_peak_nm=_readonly(wp.MOTOR_PEAK_NM), transmission=wp.TRANSMISSION,
        armature=_readonly(wp.ARMATURE_KGM2),
        collision_primitives=wam_collision_primitives(hand_preshape),
        body_primitives=BODY_COLLISION_PRIMITIVES,
        allowed_collision_pairs=ALLOWED_COLLISION_PAIRS,
        urdf=urdf, T_world_base=_readonly(T), q_home=q_home,
        gravity=_readonly(wp.GRAVITY_WORLD_M_S2),
    )


def load_wam(T_world_base: np.ndarray | None = None, hand_preshape: str = "open") -> WamModel:
    """Load (cached) the WAM + hand with ``herb_base`` at ``T_world_base`` (4x4, default identity).

    ``hand_preshape`` is a key of ``wam_parameters.HAND_PRESHAPES`` ('open', 'cage', 'closed');
    the reduced ``model`` has the fingers locked there. Equal poses share one cached ``WamModel``.
    """
    if hand_preshape not in wp.HAND_PRESHAPES:
        raise KeyError(f"unknown hand preshape {hand_preshape!r}; have {sorted(wp.HAND_PRESHAPES)}")
    T = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float)
    if T.shape != (4, 4):
        raise ValueError("T_world_base must be 4x4")
    return _load_cached(tuple(float(v) for v in T.ravel()), hand_preshape)
