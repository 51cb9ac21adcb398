"""Generate the URDF of one HERB right arm: WAM 7-DoF + F/T spacer + BarrettHand BH8-282.

Tree::

    world -(scene base pose)-> herb_base -(HERB2 right mount)-> wam_base -wam_j1..wam_j7->
    wam_link7 (wrist centre) -> wam_flange (+0.06 z) -> wam_ft_sensor (0.012 m) -> bh_base
    (+0.072 from the wrist centre, yaw +pi/2) -> bh_j11/bh_j21 spread, bh_jk2 proximal,
    bh_jk3 distal; fixed frames wam_shoulder (DH frame 0), bh_palm, bh_grasp, bh_fingerk_tip;
    herb_base -(identity)-> herb_body (Segway base, wheels, torso, head) and herb_left_arm (the
    resting left arm), fixed links carrying HERB's body shapes (:mod:`herb_body`).

Joint origins follow the herb_description form of wam.md §1, which equals the standard DH chain:
joint i+1 sits at ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` of link i. AC-02 inertials (given in DH frame i)
are placed at that same transform, so they land where Barrett measured them. Numbers come from
:mod:`wam_parameters`, shapes from :mod:`collision_geometry`. Floats are written with ``repr``
(shortest exact round trip) so the parsed model reproduces the DH chain to machine precision.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from . import wam_parameters as wp
from .collision_geometry import (BODY_LINK, LEFT_ARM_LINK, LINK_COLLISION_PRIMITIVES,
                                 CollisionPrimitive)
from .herb_body import BODY_COLLISION_PRIMITIVES

__all__ = ["build_urdf", "matrix_to_rpy"]


def _f(v: float) -> str:
    """Shortest exact text for a float; no ``-0``."""
    v = float(v)
    if v == 0.0:
        return "0"
    return repr(v)


def _v(vals: Iterable[float]) -> str:
    return " ".join(_f(v) for v in vals)


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Rotation matrix -> URDF (roll, pitch, yaw) [rad] with ``R = Rz(y) Ry(p) Rx(r)``.

    At pitch = ±pi/2 the yaw is set to 0 and the whole rotation goes into roll.
    """
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-12:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    if R[2, 0] < 0:  # pitch = +pi/2
        return math.atan2(R[0, 1], R[1, 1]), pitch, 0.0
    return math.atan2(-R[0, 1], R[1, 1]), pitch, 0.0


def _origin(xyz: Iterable[float], rpy: Iterable[float] = (0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def _origin_T(T: np.ndarray) -> str:
    return _origin(T[:3, 3], matrix_to_rpy(T[:3, :3]))


def _inertial(inertial: wp.LinkInertial, T_link_frame: np.ndarray | None = None) -> list[str]:
    """``<inertial>`` for COM/tensor given in a frame at ``T_link_frame`` of the link frame."""
    T = np.eye(4) if T_link_frame is None else T_link_frame
    com = T[:3, :3] @ np.asarray(inertial.com_m) + T[:3, 3]
    # The tensor keeps the axes of the frame it was given in; the rpy of the origin says which.
    ixx, iyy, izz, ixy, ixz, iyz = inertial.inertia_kgm2
    return [
        "    <inertial>",
        f"      {_origin(com, matrix_to_rpy(T[:3, :3]))}",
        f'      <mass value="{_f(inertial.mass_kg)}"/>',
        f'      <inertia ixx="{_f(ixx)}" iyy="{_f(iyy)}" izz="{_f(izz)}" ixy="{_f(ixy)}" '
        f'ixz="{_f(ixz)}" iyz="{_f(iyz)}"/>',
        "    </inertial>",
    ]


def _geometry_elements(prim: CollisionPrimitive, material: str) -> list[str]:
    """``<collision>`` + ``<visual>`` for one primitive; a capsule becomes cylinder + 2 spheres."""
    parts: list[tuple[str, np.ndarray, str]] = []
    T = prim.T_link_shape
    if prim.kind == "capsule":
        r, length = prim.dims
        parts.append((prim.name, T, f'<cylinder radius="{_f(r)}" length="{_f(length)}"/>'))
        for sign, tag in ((1.0, "end_a"), (-1.0, "end_b")):
            Ts = T.copy()
            Ts[:3, 3] = T[:3, 3] + sign * 0.5 * length * T[:3, 2]
            parts.append((f"{prim.name}_{tag}", Ts, f'<sphere radius="{_f(r)}"/>'))
    elif prim.kind == "cylinder":
        r, length = prim.dims
        parts.append((prim.name, T, f'<cylinder radius="{_f(r)}" length="{_f(length)}"/>'))
    elif prim.kind == "box":
        parts.append((prim.name, T, f'<box size="{_v(prim.dims)}"/>'))
    else:
        parts.append((prim.name, T, f'<sphere radius="{_f(prim.dims[0])}"/>'))
    out: list[str] = []
    for name, Tp, geom in parts:
        out += [f'    <collision name="{name}">', f"      {_origin_T(Tp)}",
                f"      <geometry>{geom}</geometry>", "    </collision>",
                f'    <visual name="{name}">', f"      {_origin_T(Tp)}",
                f"      <geometry>{geom}</geometry>", f'      <material name="{material}"/>',
                "    </visual>"]
    return out


def _link(name: str, inertial: list[str] | None = None, material: str = "wam_grey") -> list[str]:
    shapes = [p for p in LINK_COLLISION_PRIMITIVES + BODY_COLLISION_PRIMITIVES
              if p.parent == name]
    body = (inertial or []) + [line for p in shapes for line in _geometry_elements(p, material)]
    if not body:
        return [f'  <link name="{name}"/>']
    return [f'  <link name="{name}">', *body, "  </link>"]


def _fixed(name: str, parent: str, child: str, origin: str) -> list[str]:
    return [f'  <joint name="{name}" type="fixed">', f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>', f"    {origin}", "  </joint>"]


def _revolute(name: str, parent: str, child: str, origin: str, axis: Iterable[float],
              lower: float, upper: float, effort: float, velocity: float) -> list[str]:
    return [f'  <joint name="{name}" type="revolute">', f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>', f"    {origin}", f'    <axis xyz="{_v(axis)}"/>',
            f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" effort="{_f(effort)}" '
            f'velocity="{_f(velocity)}"/>', "  </joint>"]


def _dh_transform(row: wp.DHRow) -> np.ndarray:
    """Constant part ``Tz(d) Tx(a) Rx(alpha)`` of a DH row (theta = 0)."""
    T = np.eye(4)
    ca, sa = math.cos(row.alpha_rad), math.sin(row.alpha_rad)
    T[:3, :3] = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
    T[:3, 3] = (row.a_m, 0.0, row.d_m)
    return T


def _arm() -> list[str]:
    out: list[str] = []
    origins = wp.arm_joint_origins()
    parent = "wam_base"
    for i, (row, inertial) in enumerate(zip(wp.DH_TABLE, wp.ARM_LINK_INERTIALS_DH)):
        link = wp.ARM_LINK_NAMES[i]
        out += _revolute(wp.ARM_JOINT_NAMES[i], parent, link, _origin(*origins[i]),
                         (0.0, 0.0, 1.0), wp.Q_LOWER_RAD[i], wp.Q_UPPER_RAD[i],
                         wp.TAU_PEAK_NM[i], wp.V_MAX_RAD_S[i])
        # AC-02 gives link i's COM/tensor in DH frame i = link frame * Tz(d) Tx(a) Rx(alpha),
        # where the next joint sits too.
        out += _link(link, _inertial(inertial, _dh_transform(row)))
        parent = link
    # The last origin is DH row 7 (+0.06 z): the tool flange, Barrett frame 7.
    out += _fixed("wam_flange_joint", "wam_link7", "wam_flange", _origin(*origins[7])) \
        + _link("wam_flange")
    return out


def _hand() -> list[str]:
    ft = wp.LinkInertial(wp.FT_MASS_KG, (0.0, 0.0, wp.FT_THICKNESS_M / 2),
                         (wp.FT_MASS_KG * (3 * wp.FT_DISC_RADIUS_M**2 + wp.FT_THICKNESS_M**2) / 12,
                          wp.FT_MASS_KG * (3 * wp.FT_DISC_RADIUS_M**2 + wp.FT_THICKNESS_M**2) / 12,
                          wp.FT_MASS_KG * wp.FT_DISC_RADIUS_M**2 / 2, 0.0, 0.0, 0.0))
    out = _fixed("wam_ft_mount", "wam_flange", "wam_ft_sensor", _origin((0.0, 0.0, 0.0)))
    out += _link("wam_ft_sensor", _inertial(ft), "ft_black")
    out += _fixed("bh_mount", "wam_ft_sensor", "bh_base",
                  _origin((0.0, 0.0, wp.FT_THICKNESS_M), (0.0, 0.0, wp.HAND_BASE_YAW_RAD)))
    out += _link("bh_base", _inertial(wp.PALM_INERTIAL), "bh_white")
    out += _fixed("bh_palm_joint", "bh_base", "bh_palm",
                  _origin((0.0, 0.0, wp.PALM_FACE_FROM_HAND_BASE_M))) + _link("bh_palm")
    out += _fixed("bh_grasp_joint", "bh_base", "bh_grasp",
                  _origin((0.0, 0.0, wp.GRASP_POINT_FROM_HAND_BASE_M))) + _link("bh_grasp")
    boxes = {"1": (wp.SPREAD_LINK_MASS_KG, wp.SPREAD_LINK_BOX_M),
             "2": (wp.PROXIMAL_LINK_MASS_KG, wp.PROXIMAL_LINK_BOX_M),
             "3": (wp.DISTAL_LINK_MASS_KG, wp.DISTAL_LINK_BOX_M)}
    for j in wp.HAND_JOINTS:
        # Finger efforts are not in wam.md and the fingers are never torque-checked: effort 0.
        out += _revolute(j.name, j.parent, j.child, _origin(j.xyz_m, j.rpy_rad), j.axis,
                         j.lower_rad, j.upper_rad, 0.0, wp.FINGER_V_MAX_RAD_S)
        out += _link(j.child, _inertial(wp.box_inertial(*boxes[j.child[-1]])), "bh_white")
        if j.child.endswith("3"):
            k = j.child[-2]
            out += _fixed(f"bh_finger{k}_tip_joint", j.child, f"bh_finger{k}_tip",
                          _origin((wp.DISTAL_LINK_LENGTH_M, 0.0, 0.0))) + _link(f"bh_finger{k}_tip")
    return out


_HEADER_COMMENT = """\
  <!-- Generated by wam_description.models.urdf_builder.build_urdf(); do not edit by hand.
       Barrett WAM 7-DoF + 12 mm F/T spacer + BarrettHand BH8-282, HERB2 right arm.
       Numbers: shared/reference/wam.md (see wam_description/models/wam_parameters.py).
       Joint <limit effort> = JOINT-side PEAK torque [N*m] (wam.md section 3), not the motor-side
       cable limits herb_description uses. The continuous joint torques, the per-motor peaks of
       the J2/J3 and J5/J6 cable differentials and the reflected motor inertia (armature) have no
       URDF field: they live in wam_parameters.py and the loader applies the armature.
       J1 uses HERB's range 0.5416..5.7416 (herb.md section 4; q = 0: arm straight forward).
       herb_body and herb_left_arm: HERB 2.5's body and its left arm at relaxed_home as
       collision primitives (shared/reference/herb.md; wam_description/models/herb_body.py). -->"""


def build_urdf(T_world_base: np.ndarray | None = None) -> str:
    """URDF text of the arm + hand and HERB's static body, ``herb_base`` placed at
    ``T_world_base`` (4x4) in ``world``.

    ``None`` means identity. Raises ``ValueError`` if the pose is not a rigid transform.
    """
    T = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=float)
    if T.shape != (4, 4) or not np.allclose(T[3], (0, 0, 0, 1)) \
            or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9) \
            or np.linalg.det(T[:3, :3]) < 0:
        raise ValueError("T_world_base must be a 4x4 rigid transform")
    lines = ['<?xml version="1.0"?>', '<robot name="wam_bh282">', _HEADER_COMMENT,
             '  <material name="wam_grey"><color rgba="0.75 0.75 0.78 1"/></material>',
             '  <material name="ft_black"><color rgba="0.15 0.15 0.15 1"/></material>',
             '  <material name="bh_white"><color rgba="0.92 0.92 0.9 1"/></material>',
             '  <material name="herb_body_dark"><color rgba="0.3 0.3 0.33 1"/></material>',
             '  <link name="world"/>']
    lines += _fixed("world_to_herb_base", "world", "herb_base", _origin_T(T)) + _link("herb_base")
    # HERB's static body: fixed links at identity, shapes expressed in herb_base (herb_body.py).
    lines += _fixed("herb_body_mount", "herb_base", BODY_LINK, _origin((0.0, 0.0, 0.0)))
    lines += _link(BODY_LINK, material="herb_body_dark")
    lines += _fixed("herb_left_arm_mount", "herb_base", LEFT_ARM_LINK, _origin((0.0, 0.0, 0.0)))
    lines += _link(LEFT_ARM_LINK)
    lines += _fixed("herb_right_arm_mount", "herb_base", "wam_base",
                    _origin(wp.herb_mount_xyz_m(), wp.HERB_MOUNT_RPY_RAD))
    # wam_base is fixed to the robot: no inertial (see wam_parameters), only its housing shape.
    lines += _link("wam_base")
    lines += _fixed("wam_shoulder_joint", "wam_base", "wam_shoulder",
                    _origin(wp.BASE_TO_FRAME0_XYZ_M)) + _link("wam_shoulder")
    lines += _arm() + _hand() + ["</robot>", ""]
    return "\n".join(lines)
