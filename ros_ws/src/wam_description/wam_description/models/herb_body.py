"""HERB's body as collision primitives: Segway base, wheels, torso, head, and the resting left arm.

Everything here is fixed in ``herb_base`` (x forward, y left, z up, origin on the floor below the
wheel axle, herb.md §0 and §5) and is static: the planners check it against the right arm's
moving links and a held object, never against the world (it cannot move relative to it).

Numbers are from ``shared/reference/herb.md`` (the Segway-era "HERB 2.5", herb_description
``fcecf0b``), cited as "herb.md §N". herb.md §2 already gives the JSON primitives in
``herb_base`` with URDF conventions, which is what :data:`BODY_COLLISION_PRIMITIVES` uses. Its
two traps are handled there, not here: ``collision_primitives.json`` stores HALF radii and
lengths (the repo's own consumer doubles them) and a cylinder axis along local +y (OpenRAVE),
so the wheels below are r 0.23828 / L 0.09542 (doubled) with their axis along herb_base y.

The body, link ``herb_body`` (fixed to ``herb_base`` at identity):

- ``herb_body_segway_base``: box A, the Segway base and chassis (herb.md §2 row 1).
- ``herb_body_torso``: box B, the torso / arm-mount frame; top raised 7 mm for HERB 2.5 (the
  2014 mesh's torso top is 6.5 mm above the 2013 one the JSON was fitted to, herb.md §2).
- ``herb_body_head_mast``: the mast cylinder, raised 7 mm for HERB 2.5 (mesh mast top
  1.2273 -> 1.2341, herb.md §2).
- ``herb_body_wheel_left`` / ``_right``: the wheels, lifted 7 mm so they do not reach below the
  floor (their fitted bottom is 6.7 mm below z = 0, herb.md §2 last note); this also covers the
  tyre squash herb.md suspects, conservatively.
- ``herb_body_head_pan``: /head/wam1, the box herb.md marks "mesh, preferred".
- ``herb_body_head``: /head/wam2, the final 2014 head mesh as a box, tilted 0.3 rad down
  (fixed since 1ec9732, herb.md §1 row 13).

Not modelled here: the right /right/wam_base box of herb.md §2, because the right arm's own
``wam_base_housing`` (:mod:`.collision_geometry`, the same JSON fit plus margin) already covers
it; the optional widening of box B to y +-0.348 at the 0.66 m shoulder plate (herb.md §2
"if you want to be conservative"): that plate is behind the arm mounts (x = -0.2845).

The left arm, link ``herb_left_arm`` (fixed to ``herb_base``): every WAM + hand primitive of
:data:`.collision_geometry.LINK_COLLISION_PRIMITIVES` (wam_base housing included), placed by
forward kinematics from the left mount (herb.md §1 row 2) at herbpy's ``relaxed_home``, HERB's
default simulation pose (herb.md §3), fingers at our ``closed`` preshape (herbpy's commented-out
hand values for relaxed_home are "3.14 x 3", fingers closed). The kinematic chain is the URDF's
(:func:`.wam_parameters.arm_joint_origins`).

J1's zero: herb.md §4's "+180 degree offset" lives in HERB's J1 *limits* (0.5416..5.7416), not
in its kinematics. herb_description's j1 origin has rpy ~0 and the same mount and DH as our
chain, and herb.md's computed poses come out of our chain with HERB's J1 values unchanged:
J1 = pi, J2 = -pi/2 points up (elbow z 1.465, herb.md §1), and relaxed_home with J1 = 0.64 puts
the left elbow at (0.019, 0.511, 0.468) (herb.md §3), whereas 0.64 - pi would hold the arm up
over the head (elbow z 1.36). So HERB's angles are ours, and so are its J1 limits
(:data:`.wam_parameters.Q_LOWER_RAD`).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from . import wam_parameters as wp
from .collision_geometry import (BODY_LINK, LEFT_ARM_LINK, LINK_COLLISION_PRIMITIVES,
                                 CollisionPrimitive, axis_rotation, hand_link_poses, transform)

__all__ = ["BODY_LINK", "LEFT_ARM_LINK", "BODY_LINKS", "HERB_LEFT_MOUNT_XYZ_M",
           "LEFT_ARM_Q_RAD", "LEFT_ARM_HAND_PRESHAPE",
           "HERB_2_5_RAISE_M", "arm_link_poses", "BODY_COLLISION_PRIMITIVES"]

# BODY_LINK (chassis, wheels, torso, head) and LEFT_ARM_LINK (the resting left arm) are fixed
# children of herb_base at identity; their names live in collision_geometry with the pairs.
BODY_LINKS: tuple[str, ...] = (BODY_LINK, LEFT_ARM_LINK)

#: herb.md §1 row 2: /herb_base -> /left/wam_base, rpy (0, -pi/2, pi) as the right mount.
HERB_LEFT_MOUNT_XYZ_M: tuple[float, float, float] = (-0.266700, 0.332276, 0.694588)
#: herb.md §3, herbpy configurations.yaml relaxed_home, left arm J1..J7 [rad]: the same angles in
#: our convention (see the module docstring on J1's zero), every one inside our limits.
LEFT_ARM_Q_RAD: tuple[float, ...] = (0.64, -1.76, 0.26, 1.96, 1.16, 0.87, 1.43)
LEFT_ARM_HAND_PRESHAPE = "closed"
#: herb.md §2 "I": raise box B's top and the mast by about 7 mm for HERB 2.5; the same 7 mm
#: lifts the wheels off the floor (their fitted bottom is 6.7 mm below it).
HERB_2_5_RAISE_M = 0.007

_WHEEL_Z_M = 0.23159 + HERB_2_5_RAISE_M  # herb.md §2 wheel centre z, lifted
_AXIS_ALONG_Y = (math.pi / 2, 0.0, 0.0)  # URDF cylinder z -> herb_base -y (an axis along y)


def _body(name: str, kind: str, dims: tuple[float, ...], xyz: tuple[float, float, float],
          rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> CollisionPrimitive:
    return CollisionPrimitive(f"herb_body_{name}", BODY_LINK, kind,  # type: ignore[arg-type]
                              dims, transform(xyz, rpy))


def _body_primitives() -> tuple[CollisionPrimitive, ...]:
    return (
        # herb.md §2 box A: x -0.3924..0.2500, y +-0.2512, z 0.0542..0.5633.
        _body("segway_base", "box", (0.64249, 0.50248, 0.50910), (-0.07120, 0.0, 0.30878)),
        # herb.md §2 box B: x -0.3924..-0.0732, y +-0.3346, z 0.5609..1.0497; the top raised
        # 7 mm (bottom kept): 7 mm taller, centre 3.5 mm higher.
        _body("torso", "box", (0.31917, 0.66927, 0.48888 + HERB_2_5_RAISE_M),
              (-0.23281, 0.0, 0.80530 + 0.5 * HERB_2_5_RAISE_M)),
        # herb.md §2 mast: r 0.0372, L 0.18222 (doubled), vertical, z 1.0456..1.2278; +7 mm.
        _body("head_mast", "cylinder", (0.03720, 0.18222),
              (-0.21915, 0.0, 1.13672 + HERB_2_5_RAISE_M)),
        # herb.md §2 wheels: r 0.23828, L 0.09542 (doubled), axis along y, y 0.2306..0.3260.
        _body("wheel_left", "cylinder", (0.23828, 0.09542), (0.0, 0.27832, _WHEEL_Z_M),
              _AXIS_ALONG_Y),
        _body("wheel_right", "cylinder", (0.23828, 0.09542), (0.0, -0.27832, _WHEEL_Z_M),
              _AXIS_ALONG_Y),
        # herb.md §2 /head/wam1, box from the mesh (preferred), aligned with the base.
        _body("head_pan", "box", (0.09300, 0.20053, 0.08393), (-0.21904, -0.00345, 1.27526)),
        # herb.md §2 /head/wam2, final 2014 head mesh as a box, rpy (pi/2, 0.3, 0) in the base.
        _body("head", "box", (0.2559, 0.2141, 0.2691), (-0.17813, -0.00635, 1.33575),
              (math.pi / 2, 0.3, 0.0)),
    )


def arm_link_poses(T_herb_base_wam_base: np.ndarray, q_arm: tuple[float, ...],
                   hand_angles_rad: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Pose (4x4, in herb_base) of every link frame of one WAM + hand whose ``wam_base`` is at
    ``T_herb_base_wam_base``, at arm angles ``q_arm`` (7, rad, our J1 zero) and finger angles
    ``hand_angles_rad``. The chain is the URDF's: :func:`.wam_parameters.arm_joint_origins`,
    then the flange, the F/T spacer (identity), the hand base (+FT_THICKNESS_M, yaw +pi/2) and
    the finger joints (:func:`.collision_geometry.hand_link_poses`).
    """
    origins = wp.arm_joint_origins()
    poses = {"wam_base": np.asarray(T_herb_base_wam_base, dtype=float)}
    T = poses["wam_base"]
    for (xyz, rpy), link, q in zip(origins, wp.ARM_LINK_NAMES, q_arm):
        T = T @ transform(xyz, rpy) @ axis_rotation((0.0, 0.0, 1.0), float(q))
        poses[link] = T
    poses["wam_flange"] = T @ transform(*origins[7])
    poses["wam_ft_sensor"] = poses["wam_flange"]
    T_hand = poses["wam_ft_sensor"] @ transform((0.0, 0.0, wp.FT_THICKNESS_M),
                                                (0.0, 0.0, wp.HAND_BASE_YAW_RAD))
    for link, T_bh_link in hand_link_poses(hand_angles_rad).items():
        poses[link] = T_hand @ T_bh_link
    return poses


def _left_arm_primitives() -> tuple[CollisionPrimitive, ...]:
    """The arm + hand primitives at relaxed_home from the left mount, fixed in herb_base."""
    T_mount = transform(HERB_LEFT_MOUNT_XYZ_M, wp.HERB_MOUNT_RPY_RAD)
    poses = arm_link_poses(T_mount, LEFT_ARM_Q_RAD, wp.HAND_PRESHAPES[LEFT_ARM_HAND_PRESHAPE])
    return tuple(CollisionPrimitive(f"left_{p.name}", LEFT_ARM_LINK, p.kind, p.dims,
                                    poses[p.parent] @ p.T_link_shape)
                 for p in LINK_COLLISION_PRIMITIVES)


#: HERB's body and resting left arm, every shape in its link frame (= herb_base).
BODY_COLLISION_PRIMITIVES: tuple[CollisionPrimitive, ...] = (_body_primitives()
                                                             + _left_arm_primitives())
