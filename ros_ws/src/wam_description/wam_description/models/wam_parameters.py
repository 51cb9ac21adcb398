"""Reference numbers of the Barrett WAM 7-DoF + BarrettHand BH8-282 in the HERB configuration.

Every number here is copied from ``shared/reference/wam.md`` (cited as "wam.md §N") unless the
comment says "our choice" or "derived". SI units throughout: m, rad, kg, N·m, kg·m², s. Units are
also carried in the names (``_m``, ``_rad``, ``_rad_s``, ``_nm``, ``_kg``).

Joint conventions: Barrett standard (Spong) DH, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``,
theta offsets 0, q = 0 is the arm straight along the wam_base z axis (wam.md §1). J1 uses HERB's
range 0.5416..5.7416 rad (herb.md §4: the manual's ±2.6 shifted by +pi), because our chain is
herb_description's with the same zero: herb.md's computed poses (``vertical`` at J1 = pi,
``relaxed_home`` at 5.73 / 0.55) come out of it with HERB's J1 values unchanged (see
:mod:`.herb_body`). On HERB q1 = 0 points the arm straight forward, and the J1 stop sits around
there: J1 within 0.54 rad of 0 is out of reach. (The manual's symmetric ±2.6, used here before,
put the stop around pi instead: it allowed the real arm's stop band and forbade 2.6..3.68,
where herbpy's ``vertical`` and ``carry_pose`` are.)

Nothing in this module imports pinocchio, so planners and tests can read the numbers cheaply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np

# ---------------------------------------------------------------------------------------------
# §1 Kinematics
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DHRow:
    """One standard-DH row: ``T = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (wam.md §1)."""

    a_m: float
    alpha_rad: float
    d_m: float
    theta_offset_rad: float = 0.0


HALF_PI = math.pi / 2.0

# wam.md §1 table (Barrett wiki / manual AH.00 Table 5). Row 7 ends at the tool flange; we use the
# manual's 0.060 m, not libbarrett's 0.0609 (herb_description and OpenRAVE agree on 0.060).
DH_TABLE: tuple[DHRow, ...] = (
    DHRow(0.0, -HALF_PI, 0.0),
    DHRow(0.0, HALF_PI, 0.0),
    DHRow(0.045, -HALF_PI, 0.55),
    DHRow(-0.045, HALF_PI, 0.0),
    DHRow(0.0, -HALF_PI, 0.30),
    DHRow(0.0, HALF_PI, 0.0),
    DHRow(0.0, 0.0, 0.060),
)

# wam.md §1: frame 0 (J1/J2 intersection, the shoulder) in the wam_base mesh frame, no rotation.
BASE_TO_FRAME0_XYZ_M: tuple[float, float, float] = (0.22, 0.14, 0.346)
# wam.md §1: the URDF wam_link7 frame is the wrist centre; the flange is 0.06 m along its z.
WRIST_TO_FLANGE_M: float = 0.060

ARM_JOINT_NAMES: tuple[str, ...] = tuple(f"wam_j{i}" for i in range(1, 8))


def arm_joint_origins() -> tuple[tuple[tuple[float, float, float], tuple[float, float, float]],
                                 ...]:
    """Origins (xyz [m], rpy [rad]) of wam_j1..wam_j7 and of the tool flange, in herb_description
    form (wam.md §1): each in its parent link frame (wam_base for j1, wam_link{i} for the next),
    joint axes +z. j1 sits at frame 0 (no rotation); the joint after link i sits on DH frame i,
    ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` = xyz (a_i, 0, d_i), rpy (alpha_i, 0, 0); the 8th entry (DH
    row 7) is the flange on wam_link7. The URDF builder and the static left arm of
    :mod:`.herb_body` both walk the chain through these.
    """
    zero = (0.0, 0.0, 0.0)
    return ((BASE_TO_FRAME0_XYZ_M, zero),
            *(((row.a_m, 0.0, row.d_m), (row.alpha_rad, 0.0, 0.0)) for row in DH_TABLE))
ARM_LINK_NAMES: tuple[str, ...] = tuple(f"wam_link{i}" for i in range(1, 8))

# ---------------------------------------------------------------------------------------------
# §2 Joint limits
# ---------------------------------------------------------------------------------------------

# herb.md §4 (HERB's wam_params.urdf.xacro) = wam.md §2's manual AH.00 Table 6 with J1 + pi
# (see module docstring).
J1_OFFSET_RAD: float = math.pi
Q_LOWER_RAD: tuple[float, ...] = (-2.6 + J1_OFFSET_RAD, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0)
Q_UPPER_RAD: tuple[float, ...] = (2.6 + J1_OFFSET_RAD, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0)
# wam.md §2, herb URDF / OWD 2013 defaults (what HERB actually ran with).
V_MAX_RAD_S: tuple[float, ...] = (0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5)
# Our choice (wam.md has no acceleration limits): 2x the velocity limit per second, i.e. every
# joint reaches full speed in 0.5 s. Conservative next to the WAM's torque-limited capability,
# and it keeps trajectories gentle when the hand carries a 2-3 kg object.
ACCEL_FACTOR_PER_S: float = 2.0
A_MAX_RAD_S2: tuple[float, ...] = tuple(ACCEL_FACTOR_PER_S * v for v in V_MAX_RAD_S)

# ---------------------------------------------------------------------------------------------
# §3 Torque limits and the transmission
# ---------------------------------------------------------------------------------------------

# wam.md §3 consolidated values, JOINT side. Peak = min(cable limit x ratio, OWD puck MT limit);
# continuous = motor continuous torque x ratio. (herb_description's URDF efforts are motor side.)
TAU_PEAK_NM: tuple[float, ...] = (75.0, 100.0, 60.0, 28.5, 11.5, 11.5, 2.2)
TAU_CONTINUOUS_NM: tuple[float, ...] = (62.6, 84.2, 50.1, 26.8, 6.75, 6.75, 1.36)
# wam.md §3: per-MOTOR peak torque (Barrett cable limits; M7 from the puck MT/IPNM), needed for
# the coupled constraint of the cable differentials J2/J3 and J5/J6.
MOTOR_PEAK_NM: tuple[float, ...] = (1.8, 1.8, 1.8, 1.6, 0.6, 0.6, 0.15)


@dataclass(frozen=True)
class Transmission:
    """WAM transmission (wam.md §1 "Transmission ratios", §3 "Differential coupling").

    ``ratio_n`` are motor revolutions per joint revolution (User's Manual AH.00 Table 8);
    ``n3``/``n6`` are the differential ratios. J2/J3 share motors M2/M3 and J5/J6 share M5/M6, so a
    per-joint torque box over-estimates what the pair can deliver together; use
    :meth:`joint_to_motor_torque_nm` and compare with the per-motor peak instead.
    """

    ratio_n: tuple[float, ...]
    n3: float
    n6: float
    differential_pairs_idx0: tuple[tuple[int, int], ...]

    def joint_to_motor_torque_nm(self, tau_joint_nm: np.ndarray) -> np.ndarray:
        """Map joint torques (7,) [N·m] to motor torques (7,) [N·m] (manual p.68, OWD jtrq2mtrq).

        m2 = tau2/(2 N2) - tau3 n3/(2 N3), m3 = -tau2/(2 N2) - tau3 n3/(2 N3), likewise m5/m6.
        """
        tau = np.asarray(tau_joint_nm, dtype=float).reshape(7)
        n = self.ratio_n
        m = tau / np.asarray(n)
        for (i, j), nd in zip(self.differential_pairs_idx0, (self.n3, self.n6)):
            a = tau[i] / (2.0 * n[i])
            b = tau[j] * nd / (2.0 * n[j])
            m[i] = a - b
            m[j] = -a - b
        return m


TRANSMISSION = Transmission(
    ratio_n=(42.0, 28.25, 28.25, 18.0, 9.48, 9.48, 14.93),  # wam.md §1, manual Table 8
    n3=1.68,
    n6=1.0,
    differential_pairs_idx0=((1, 2), (4, 5)),  # J2/J3 and J5/J6 (wam.md §3)
)

# wam.md §4: reflected motor inertia at the joint, used as pinocchio `armature` [kg·m²].
# J7 is given as 0.0003-0.0005; the consolidated value 0.0004 is used.
ARMATURE_KGM2: tuple[float, ...] = (0.2052, 0.1889, 0.0669, 0.0346, 0.0033, 0.0033, 0.0004)

# ---------------------------------------------------------------------------------------------
# §4 Link inertials (Barrett "WAM Inertial Specifications" AC-02)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkInertial:
    """Mass [kg], COM [m] and inertia about the COM [kg·m²], axes of the frame it is given in.

    ``inertia_kgm2`` is ordered (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) as in wam.md §4.
    """

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kgm2: tuple[float, float, float, float, float, float]


# wam.md §4: COM and tensor are expressed in Barrett DH frame i (distal end of link i). The URDF
# builder moves them into the URDF link frame with that link's constant DH transform.
ARM_LINK_INERTIALS_DH: tuple[LinkInertial, ...] = (
    LinkInertial(10.76768767, (-0.00443422, 0.12189039, -0.00066489),
                 (0.13488033, 0.11328369, 0.09046330, -0.00213041, -0.00012485, 0.00068555)),
    LinkInertial(3.87493756, (-0.00236983, 0.03105614, 0.01542114),
                 (0.02140958, 0.01377875, 0.01558906, 0.00027172, 0.00002461, -0.00181920)),
    LinkInertial(1.80228141, (-0.03825858, 0.20750770, 0.00003309),
                 (0.05911077, 0.00324550, 0.05927043, -0.00249612, 0.00000738, -0.00001767)),
    LinkInertial(2.40016804, (0.00498512, -0.00022942, 0.13271662),
                 (0.01491672, 0.01482922, 0.00294463, 0.00001741, -0.00150604, -0.00002109)),
    LinkInertial(0.12376019, (0.00008921, 0.00511217, 0.00435824),
                 (0.00005029, 0.00007582, 0.00006270, 0.00000020, -0.00000005, -0.00000359)),
    LinkInertial(0.41797364, (-0.00012262, -0.01703194, 0.02468336),
                 (0.00055516, 0.00024367, 0.00045358, 0.00000061, -0.00000074, -0.00004590)),
    LinkInertial(0.06864753, (-0.00007974, 0.00016313, -0.00323552),
                 (0.00003773, 0.00003806, 0.00007408, -0.00000019, 0.0, 0.0)),
)
# The fixed base (9.97 kg) is left out on purpose: it cannot move, so it changes neither gravity
# torques nor dynamics of a fixed-base model, and its COM frame differs between sources
# (wam.md §4).

# ---------------------------------------------------------------------------------------------
# §5 F/T spacer and BarrettHand BH8-282
# ---------------------------------------------------------------------------------------------

FT_THICKNESS_M: float = 0.012  # wam.md §5 (herb.urdf.xacro)
FT_MASS_KG: float = 0.133  # wam.md §5 (OWD uses 0.13)
# Our choice: the F/T disc radius is not in wam.md; 0.04 m only sets its (negligible, ~1e-4 kg·m²)
# inertia as a uniform disc.
FT_DISC_RADIUS_M: float = 0.04

# wam.md §5: hand base = wrist centre + 0.072 m (flange 0.060 + F/T 0.012), rotated +pi/2 about z.
WRIST_TO_HAND_BASE_M: float = WRIST_TO_FLANGE_M + FT_THICKNESS_M
HAND_BASE_YAW_RAD: float = HALF_PI

# wam.md §5 palm inertial in the hand-base frame. wam.md lists Ixx, Iyy, Izz, Iyz; Ixy and Ixz are
# below 1e-6 in the source and are taken as 0.
PALM_INERTIAL = LinkInertial(0.60858, (5.0e-5, -0.00446, 0.03727),
                             (6.99e-4, 5.04e-4, 6.23e-4, 0.0, 0.0, -6.44e-5))
SPREAD_LINK_MASS_KG: float = 0.14109  # wam.md §5, one per F1/F2
PROXIMAL_LINK_MASS_KG: float = 0.062139  # wam.md §5, one per finger
DISTAL_LINK_MASS_KG: float = 0.04166  # wam.md §5, one per finger
HAND_MASS_KG: float = (PALM_INERTIAL.mass_kg + 2 * SPREAD_LINK_MASS_KG
                       + 3 * (PROXIMAL_LINK_MASS_KG + DISTAL_LINK_MASS_KG))  # derived, 1.202 kg

# wam.md §5 finger geometry (hand-base frame: z = palm normal, F3 on +y, F1/F2 spread pivots on x).
SPREAD_PIVOT_X_M: float = 0.025  # F1 at -x, F2 at +x
F3_KNUCKLE_Y_M: float = 0.05
KNUCKLE_HEIGHT_M: float = 0.0754  # proximal joint axes above the hand base
SPREAD_LINK_LENGTH_M: float = 0.050  # spread pivot -> proximal joint axis
PROXIMAL_LINK_LENGTH_M: float = 0.070
DISTAL_LINK_LENGTH_M: float = 0.050  # distal joint -> fingertip (approximate, wam.md §5)
# wam.md §5: fixed distal bend of 40 deg (herb URDF; OWD 39.56 deg). The 2.46 deg proximal offset
# of OWD's finger DH is not applied: the herb and jhu URDFs, which define the 0 posture, do not
# use it.
DISTAL_FIXED_OFFSET_RAD: float = math.radians(40.0)
SPREAD_RANGE_RAD: tuple[float, float] = (0.0, math.pi)
PROXIMAL_RANGE_RAD: tuple[float, float] = (0.0, math.radians(140.0))  # 2.443 rad
DISTAL_RANGE_RAD: tuple[float, float] = (0.0, math.radians(48.0))  # 0.838 rad
DISTAL_COUPLING: float = 0.321428571429  # distal/proximal when closing freely (wam.md §5)
# Not in wam.md: finger joint speed for the URDF <limit>; 2.0 rad/s as in herb_description bh282.
FINGER_V_MAX_RAD_S: float = 2.0
# Our approximation: wam.md gives finger masses but no finger COMs or tensors, so each finger
# link is modelled as a uniform box (centre xyz [m], size xyz [m]) in its own link frame. At
# < 0.15 kg per link, a 1 cm COM error costs about 0.014 N*m of gravity torque, far inside every
# joint limit.
SPREAD_LINK_BOX_M = ((0.025, 0.0, -0.015), (0.075, 0.025, 0.05))
PROXIMAL_LINK_BOX_M = ((0.035, 0.0, 0.0), (0.07, 0.02, 0.02))
DISTAL_LINK_BOX_M = ((0.025, 0.0, 0.0), (0.05, 0.02, 0.02))

# wam.md §5: palm face 0.08 m and grasp point 0.12 m above the hand base (jhu barrett_model).
PALM_FACE_FROM_HAND_BASE_M: float = 0.08
GRASP_POINT_FROM_HAND_BASE_M: float = 0.12


@dataclass(frozen=True)
class HandJoint:
    """One BarrettHand joint: origin (xyz [m], rpy [rad]) in its parent link, axis, limits [rad]."""

    name: str
    parent: str
    child: str
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower_rad: float
    upper_rad: float


def _finger(k: int, parent: str, xyz: tuple[float, float, float],
            rpy: tuple[float, float, float]) -> tuple[HandJoint, ...]:
    """Proximal + distal joints of finger ``k``; the proximal joint sits at ``xyz``/``rpy``.

    Link frames have x along the link (radially outward at q = 0: the BH fingers open flat) and z
    along the flexion axis, so a positive angle curls the finger up over the palm.
    """
    return (
        HandJoint(f"bh_j{k}2", parent, f"bh_link{k}2", xyz, rpy, (0.0, 0.0, 1.0),
                  *PROXIMAL_RANGE_RAD),
        HandJoint(f"bh_j{k}3", f"bh_link{k}2", f"bh_link{k}3", (PROXIMAL_LINK_LENGTH_M, 0.0, 0.0),
                  (0.0, 0.0, DISTAL_FIXED_OFFSET_RAD), (0.0, 0.0, 1.0), *DISTAL_RANGE_RAD),
    )


# Structure as herb_description bh282.urdf.xacro (F1/F2 spread frames yawed -pi/2 so their x points
# at -y, i.e. opposite F3, at spread 0; F1 turns about -z and F2 about +z so a positive spread
# opens both symmetrically), numbers from wam.md §5.
_KNUCKLE_XYZ = (SPREAD_LINK_LENGTH_M, 0.0, 0.0)
HAND_JOINTS: tuple[HandJoint, ...] = (
    HandJoint("bh_j11", "bh_base", "bh_link11", (-SPREAD_PIVOT_X_M, 0.0, KNUCKLE_HEIGHT_M),
              (0.0, 0.0, -HALF_PI), (0.0, 0.0, -1.0), *SPREAD_RANGE_RAD),
    *_finger(1, "bh_link11", _KNUCKLE_XYZ, (HALF_PI, 0.0, 0.0)),
    HandJoint("bh_j21", "bh_base", "bh_link21", (SPREAD_PIVOT_X_M, 0.0, KNUCKLE_HEIGHT_M),
              (0.0, 0.0, -HALF_PI), (0.0, 0.0, 1.0), *SPREAD_RANGE_RAD),
    *_finger(2, "bh_link21", _KNUCKLE_XYZ, (HALF_PI, 0.0, 0.0)),
    # F3 has no spread joint: its knuckle is fixed on the palm at +y, link x pointing along +y.
    *_finger(3, "bh_base", (0.0, F3_KNUCKLE_Y_M, KNUCKLE_HEIGHT_M), (HALF_PI, 0.0, HALF_PI)),
)
HAND_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in HAND_JOINTS)


def _preshape(spread: float, proximal: float, distal: float) -> Mapping[str, float]:
    """All eight hand joint angles [rad] for one symmetric posture."""
    return MappingProxyType({
        "bh_j11": spread, "bh_j21": spread,
        "bh_j12": proximal, "bh_j22": proximal, "bh_j32": proximal,
        "bh_j13": distal, "bh_j23": distal, "bh_j33": distal,
    })


# Hand preshapes (our choice; angles within the wam.md §5 ranges). Spread 0 puts F1/F2 side by side
# opposite F3, the configuration for hooking a handle between the two sides.
# - open:   every joint 0 (BH "fully open": fingers flat, radially outward).
# - cage:   proximal 1.45 rad, distal at the free-closing coupling (0.32 x 1.45 = 0.466). The tips
#           curl in to 0.015 m either side of the palm axis at 0.17 m above the hand base
#           (opposing tips 0.03 m apart centre to centre, ~1 cm free gap), so a handle >= 1.5 cm
#           thick at the grasp point (0.12 m) sits loosely inside, with centimetres of play, but
#           cannot slip out: caged, not squeezed, as the paper's pivoting rotation needs.
# - closed: proximal 1.75 rad, distal 0.5625 (coupled): the tips pass the palm axis (F3 between F1
#           and F2) just above the grasp point, a power grasp on a ~3 cm handle at 0.12 m.
# - spread_cage: spread pi/2 turns F1 and F2 to face each other across the palm along the hand's
#           x axis (the BarrettHand's spread range is 0..pi, wam.md §5), curled as in 'cage'
#           (tips 0.04 m either side of the palm axis, 0.05 m above the grasp point); F3 stays
#           open, flat in the palm plane, so a bar lying along the hand's y axis (through
#           F3's side of the palm) is held between F1, F2 and the palm: the second caging
#           preshape (the bar across the other axis of the hand), e.g. around a vertical grip.
# - pre_cage / pre_spread_cage: half way from 'open' to the cage on the fingers' free-closing
#           line (proximal 0.725 rad, distal coupled; the spread already at pi/2): the shape the
#           hand approaches a caging grasp in and closes from. Flat open fingers reach 0.14 m
#           sideways and hit the object's body or the table at most caging poses; the full cage
#           would have to hook around the handle on the way in.
HAND_PRESHAPES: Mapping[str, Mapping[str, float]] = MappingProxyType({
    "open": _preshape(0.0, 0.0, 0.0),
    "cage": _preshape(0.0, 1.45, DISTAL_COUPLING * 1.45),
    "closed": _preshape(0.0, 1.75, DISTAL_COUPLING * 1.75),
    "spread_cage": MappingProxyType({**_preshape(HALF_PI, 1.45, DISTAL_COUPLING * 1.45),
                                     "bh_j32": 0.0, "bh_j33": 0.0}),
    "pre_cage": _preshape(0.0, 0.725, DISTAL_COUPLING * 0.725),
    "pre_spread_cage": MappingProxyType({**_preshape(HALF_PI, 0.725, DISTAL_COUPLING * 0.725),
                                         "bh_j32": 0.0, "bh_j33": 0.0}),
})

# ---------------------------------------------------------------------------------------------
# §6 HERB mount (right arm, HERB2)
# ---------------------------------------------------------------------------------------------

# wam.md §6: herb_base -> wam_base rotation rpy (0, -pi/2, pi) = [[0,0,1],[0,-1,0],[1,0,0]]:
# wam_base z (J1 axis) points forward (+x), wam_base x points up, so gravity is along -x_base.
HERB_MOUNT_RPY_RAD: tuple[float, float, float] = (0.0, -HALF_PI, math.pi)
# wam.md §6: HERB2 right shoulder (J1/J2 intersection) in herb_base.
HERB_RIGHT_SHOULDER_XYZ_M: tuple[float, float, float] = (0.079, -0.189, 0.915)

GRAVITY_WORLD_M_S2: tuple[float, float, float] = (0.0, 0.0, -9.81)


def box_inertial(mass_kg: float, box: tuple[tuple[float, float, float], tuple[float, float, float]]
                 ) -> LinkInertial:
    """Uniform solid box of ``mass_kg`` given as (centre [m], size [m]): its COM and tensor."""
    (cx, cy, cz), (sx, sy, sz) = box
    k = mass_kg / 12.0
    return LinkInertial(mass_kg, (cx, cy, cz),
                        (k * (sy**2 + sz**2), k * (sx**2 + sz**2), k * (sx**2 + sy**2),
                         0.0, 0.0, 0.0))


def rpy_to_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to a rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def herb_mount_xyz_m() -> tuple[float, float, float]:
    """Origin of wam_base in herb_base [m], derived so that frame 0 lands on the right shoulder."""
    rot = rpy_to_matrix(HERB_MOUNT_RPY_RAD)
    # Rounded to 1e-12 m so the URDF text reads -0.267, -0.049, 0.695 rather than float noise.
    xyz = np.asarray(HERB_RIGHT_SHOULDER_XYZ_M) - rot @ np.asarray(BASE_TO_FRAME0_XYZ_M)
    return tuple(round(float(v), 12) for v in xyz)  # type: ignore[return-value]
