"""Collision primitives of the WAM + BarrettHand: the single source of truth.

The URDF builder writes its ``<collision>``/``<visual>`` elements from
:data:`LINK_COLLISION_PRIMITIVES` and the fcl checker builds its shapes from
:func:`wam_collision_primitives`. Shape conventions
(all lengths in m, all shapes centred on their frame):

- ``capsule``: dims (radius, length); axis along shape z, ``length`` is the straight segment between
  the two hemisphere centres (``fcl.Capsule(radius, length)``); total extent length + 2 radius.
- ``cylinder``: dims (radius, length) along shape z (``fcl.Cylinder``).
- ``box``: dims (size_x, size_y, size_z), full edge lengths (``fcl.Box``).
- ``sphere``: dims (radius,).

Sizes: the arm shapes cover the links with about 1 cm of margin (upper arm r = 0.06 m as in
herb_description's CHOMP spheres, forearm r = 0.05 m, wrist sphere r = 0.06 m; housings from the
boxes fitted in herb_description ``config/collision_primitives.json``, rounded up). Finger shapes
carry only 3-5 mm of margin, because fingers must get close to a handle to cage it. These are our
approximations of the real shells: wam.md has no geometry beyond the kinematics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Literal, Mapping

import numpy as np

from . import wam_parameters as wp

PrimitiveKind = Literal["capsule", "cylinder", "box", "sphere"]
_DIM_COUNT = {"capsule": 2, "cylinder": 2, "box": 3, "sphere": 1}


@dataclass(frozen=True)
class CollisionPrimitive:
    """One convex shape rigidly attached to a frame.

    Attributes:
        name: unique shape name, e.g. ``"wam_link3_upper_arm"``.
        parent: pinocchio frame the pose is expressed in (a link frame, or ``bh_base`` for finger
            shapes frozen at a preshape, see :func:`wam_collision_primitives`).
        kind: ``capsule`` | ``cylinder`` | ``box`` | ``sphere`` (conventions in the module doc).
        dims: shape dimensions [m].
        T_link_shape: 4x4 pose of the shape centre in ``parent`` (read-only array).
        link: the physical link the shape belongs to; :data:`ALLOWED_COLLISION_PAIRS` refers to it.
    """

    name: str
    parent: str
    kind: PrimitiveKind
    dims: tuple[float, ...]
    T_link_shape: np.ndarray = field(compare=False, repr=False)
    link: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _DIM_COUNT or len(self.dims) != _DIM_COUNT[self.kind]:
            raise ValueError(f"{self.name}: bad kind/dims {self.kind} {self.dims}")
        if any(d <= 0.0 for d in self.dims):
            raise ValueError(f"{self.name}: dims must be positive, got {self.dims}")
        T = np.array(self.T_link_shape, dtype=float).reshape(4, 4)
        T.setflags(write=False)
        object.__setattr__(self, "T_link_shape", T)
        object.__setattr__(self, "dims", tuple(float(d) for d in self.dims))
        if not self.link:
            object.__setattr__(self, "link", self.parent)


def transform(xyz: Iterable[float] = (0.0, 0.0, 0.0),
              rpy: Iterable[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous 4x4 from a translation [m] and URDF roll-pitch-yaw [rad]."""
    T = np.eye(4)
    T[:3, :3] = wp.rpy_to_matrix(tuple(rpy))  # type: ignore[arg-type]
    T[:3, 3] = tuple(xyz)
    return T


def axis_rotation(axis: Iterable[float], angle_rad: float) -> np.ndarray:
    """4x4 rotation by ``angle_rad`` about a (unit) ``axis`` (Rodrigues)."""
    k = np.asarray(tuple(axis), dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(angle_rad) * K + (1.0 - math.cos(angle_rad)) * (K @ K)
    return T


_ALONG_X = (0.0, math.pi / 2, 0.0)  # shape z -> link x
_ALONG_Y = (-math.pi / 2, 0.0, 0.0)  # shape z -> link y


def _p(name: str, link: str, kind: PrimitiveKind, dims: tuple[float, ...],
       xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
       ) -> CollisionPrimitive:
    return CollisionPrimitive(name, link, kind, dims, transform(xyz, rpy))


def _finger_shapes(k: int) -> list[CollisionPrimitive]:
    """Proximal and distal capsules of finger ``k`` in their own link frames (x along the link)."""
    return [
        # Proximal: 0.07 m link, shell about 0.028 x 0.021 m across: r 0.016 covers x -0.015..0.081.
        _p(f"bh_link{k}2_proximal", f"bh_link{k}2", "capsule", (0.016, 0.064), (0.033, 0.0, 0.0),
           _ALONG_X),
        # Distal: 0.05 m to the tip, shell about 0.021 x 0.024 m: r 0.014 covers x -0.008..0.060.
        _p(f"bh_link{k}3_distal", f"bh_link{k}3", "capsule", (0.014, 0.040), (0.026, 0.0, 0.0),
           _ALONG_X),
    ]


def _build_link_primitives() -> tuple[CollisionPrimitive, ...]:
    prims = [
        # Base housing (motors M1-M4), behind the shoulder: herb fit (0.372, 0.292, 0.168) + margin
        # (top face 7 mm above the fit, so the upper arm at J2 = -2.0 still clears it by ~6 mm).
        _p("wam_base_housing", "wam_base", "box", (0.39, 0.31, 0.185), (0.18, 0.14, 0.0825)),
        # J1 housing with the J2 bearing lobes, hanging from the shoulder toward the base
        # (frame 0 = link 1 origin); herb fit (0.288, 0.354, 0.288) centred 0.046 m below.
        _p("wam_link1_shoulder", "wam_link1", "box", (0.29, 0.36, 0.29), (0.0, 0.0, -0.045)),
        # J2 pitch housing around the shoulder centre; herb fit (0.132, 0.176, 0.125).
        _p("wam_link2_shoulder_pitch", "wam_link2", "box", (0.14, 0.18, 0.13), (0.0, -0.02, 0.0)),
        # Upper arm tube along link 3 z, 0.06..0.56 m from the shoulder, r 0.06.
        _p("wam_link3_upper_arm", "wam_link3", "capsule", (0.06, 0.38), (0.0, 0.0, 0.31)),
        # Elbow housing around the J4 axis (0.045 m off the tube axis, 0.55 m out).
        _p("wam_link3_elbow", "wam_link3", "sphere", (0.06,), (0.045, 0.0, 0.55)),
        # Forearm + wrist base along link 4 -y at x = -0.045, stopping 0.05 m short of the wrist
        # centre so J6 can reach its limits without touching it (herb fit 0.092 x 0.116 across).
        _p("wam_link4_forearm", "wam_link4", "capsule", (0.05, 0.17), (-0.045, -0.115, 0.0),
           _ALONG_Y),
        # Wrist differential housing: a sphere about the wrist centre (J5/J6/J7 intersection), so
        # it is exact for any J5..J7 and can live on link 5.
        _p("wam_link5_wrist", "wam_link5", "sphere", (0.06,), (0.0, 0.0, 0.30)),
        # Wrist pitch output / J7 motor, along the tool axis (link 6 -y) 0.035..0.055 m out.
        _p("wam_link6_wrist_pitch", "wam_link6", "cylinder", (0.045, 0.02), (0.0, -0.045, 0.0),
           _ALONG_Y),
        # Tool flange disc, 0.045..0.060 m from the wrist centre.
        _p("wam_link7_flange", "wam_link7", "cylinder", (0.045, 0.015), (0.0, 0.0, 0.0525)),
        # F/T spacer, 12 mm thick (wam.md §5), radius 0.04 + 5 mm.
        _p("wam_ft_sensor_disc", "wam_ft_sensor", "cylinder", (0.045, wp.FT_THICKNESS_M),
           (0.0, 0.0, wp.FT_THICKNESS_M / 2)),
        # Palm: BH8 palm ~0.1 m across; z 0..0.085 (palm face at 0.08), y -0.05..0.06 to cover the
        # F3 knuckle at y = 0.05.
        _p("bh_base_palm", "bh_base", "box", (0.10, 0.11, 0.085), (0.0, 0.005, 0.0425)),
    ]
    for k in (1, 2):
        # Spread link + knuckle housing (herb fit 0.079 x 0.025 x 0.055, below the knuckle axis).
        prims.append(_p(f"bh_link{k}1_spread", f"bh_link{k}1", "box", (0.085, 0.035, 0.06),
                        (0.025, 0.0, -0.015)))
        prims.extend(_finger_shapes(k))
    prims.extend(_finger_shapes(3))
    names = [p.name for p in prims]
    assert len(set(names)) == len(names), "primitive names must be unique"
    return tuple(prims)


#: Every primitive in its own link frame (what the URDF and the full, fingered model use).
LINK_COLLISION_PRIMITIVES: tuple[CollisionPrimitive, ...] = _build_link_primitives()

HAND_LINKS: tuple[str, ...] = ("bh_base",) + tuple(j.child for j in wp.HAND_JOINTS)

#: HERB's static body (chassis, wheels, torso, head) and resting left arm: fixed links of
#: herb_base whose shapes :mod:`.herb_body` defines. Named here so the pairs below can cite them.
BODY_LINK = "herb_body"
LEFT_ARM_LINK = "herb_left_arm"

_ARM_CHAIN = ("wam_base", *wp.ARM_LINK_NAMES, "wam_ft_sensor", "bh_base")
_WRIST_STACK = ("wam_link5", "wam_link6", "wam_link7", "wam_ft_sensor", "bh_base")


def _pairs(pairs: Iterable[tuple[str, str]]) -> frozenset[frozenset[str]]:
    return frozenset(frozenset(p) for p in pairs)


#: Link pairs whose shapes may overlap (checkers skip them), by physical link name.
ALLOWED_COLLISION_PAIRS: frozenset[frozenset[str]] = _pairs([
    # Neighbours along the arm (their shells meet at each joint). wam_link7 -> wam_ft_sensor ->
    # bh_base are rigidly stacked.
    *zip(_ARM_CHAIN[:-1], _ARM_CHAIN[1:]),
    # Shoulder: J1, J2 and J3 axes meet at one point, so the link 1 housing always contains the
    # root of the upper arm tube.
    ("wam_link1", "wam_link3"),
    # Wrist stack: the link 5 shape is a sphere about the wrist centre (invariant under J6/J7) and
    # the link 6/7, F/T and palm shapes are coaxial with J7, so their mutual distances (0 to 17 mm)
    # never change with q. They cannot collide for real; checking them only trips padded checkers.
    *((a, b) for i, a in enumerate(_WRIST_STACK) for b in _WRIST_STACK[i + 1:]),
    # Inside the hand: palm vs fingers and finger vs finger (herb.srdf disables the same pairs;
    # at spread 0 F3 closes between F1 and F2 and their capsules interleave).
    *((a, b) for i, a in enumerate(HAND_LINKS) for b in HAND_LINKS[i + 1:]),
    # HERB's body (herb_body.py). Static against static: the right wam_base, the body and the
    # left arm never move relative to each other, so checking them can only report the fixed
    # overlaps of their margin-padded boxes (the right wam_base housing sits inside the torso box
    # and touches the mast's foot; the two mounts' housings and the left J1 housing meet at their
    # corners between the shoulders).
    ("wam_base", BODY_LINK), ("wam_base", LEFT_ARM_LINK), (BODY_LINK, LEFT_ARM_LINK),
    # The right J1 housing turns about J1 in front of its mount plate and reaches 3.8 cm into the
    # torso box's front face (x -0.111 < -0.073) at every J1, as the real housing sits on the
    # torso; and its square box (corner radius 0.23 m about J1) meets the left arm's mount and J1
    # housing boxes at some J1, although the real housings turn about J1 axes 0.38 m apart. The
    # rest of the body and of the left arm stays about 5 cm (>= 4 cm) from it at every J1
    # (tests/unit/pregrasp_planner/test_body_collision.py sweeps it).
    ("wam_link1", BODY_LINK), ("wam_link1", LEFT_ARM_LINK),
])


def is_collision_allowed(a: CollisionPrimitive, b: CollisionPrimitive) -> bool:
    """True if ``a`` and ``b`` may overlap: same link or a pair in ALLOWED_COLLISION_PAIRS."""
    return a.link == b.link or frozenset((a.link, b.link)) in ALLOWED_COLLISION_PAIRS


def hand_link_poses(joint_angles_rad: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Pose (4x4) of every hand link frame in ``bh_base`` for the given finger joint angles [rad].

    Uses the same joint origins as the URDF (``wam_parameters.HAND_JOINTS``); missing joints are 0.
    """
    poses: dict[str, np.ndarray] = {"bh_base": np.eye(4)}
    for j in wp.HAND_JOINTS:  # parents precede children in HAND_JOINTS
        q = float(joint_angles_rad.get(j.name, 0.0))
        poses[j.child] = poses[j.parent] @ transform(j.xyz_m, j.rpy_rad) @ axis_rotation(j.axis, q)
    return poses


def wam_collision_primitives(hand_preshape: str | Mapping[str, float]
                             ) -> tuple[CollisionPrimitive, ...]:
    """Arm + hand primitives for the reduced (7-joint) model with the fingers locked.

    Arm, F/T and palm shapes keep their link frames. Finger shapes are re-expressed in ``bh_base``
    at the given preshape (a name of ``wam_parameters.HAND_PRESHAPES`` or joint angles [rad]), so
    every ``parent`` is a frame that moves only with the arm joints; ``link`` still names the finger
    link for :func:`is_collision_allowed`.
    """
    angles = wp.HAND_PRESHAPES[hand_preshape] if isinstance(hand_preshape, str) else hand_preshape
    poses = hand_link_poses(angles)
    out = []
    for p in LINK_COLLISION_PRIMITIVES:
        if p.link in poses and p.link != "bh_base":
            out.append(CollisionPrimitive(p.name, "bh_base", p.kind, p.dims,
                                          poses[p.link] @ p.T_link_shape, link=p.link))
        else:
            out.append(p)
    return tuple(out)
