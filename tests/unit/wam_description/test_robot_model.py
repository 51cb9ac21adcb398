"""The WAM + BarrettHand model (wam_description.models) against the raw numbers of reference/wam.md.

The kinematic and inertial reference computations below are written from the wam.md tables
directly (typed in here), NOT from wam_description.models.wam_parameters, so a typo in either place fails.
"""
from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import fcl
import numpy as np
import pinocchio as pin
import pytest

from wam_description.models import (GRASP_FRAME, LINK_COLLISION_PRIMITIVES, CollisionPrimitive,
                                    WamModel, build_urdf, is_collision_allowed, load_wam)

URDF_FILE = (Path(__file__).resolve().parents[3] / "ros_ws" / "src" / "wam_description"
             / "wam_description" / "models" / "wam_bh282.urdf")

# ---- raw wam.md numbers --------------------------------------------------------------------
# §1 DH table: (a, alpha, d), theta offsets 0; row 7 ends at the tool flange.
DH = [(0.0, -math.pi / 2, 0.0), (0.0, math.pi / 2, 0.0), (0.045, -math.pi / 2, 0.55),
      (-0.045, math.pi / 2, 0.0), (0.0, -math.pi / 2, 0.30), (0.0, math.pi / 2, 0.0),
      (0.0, 0.0, 0.060)]
BASE_TO_FRAME0 = np.array([0.22, 0.14, 0.346])
# §6 HERB2 right shoulder in herb_base; herb_base -> wam_base rotation.
SHOULDER = np.array([0.079, -0.189, 0.915])
R_MOUNT = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
# herb.md §4: HERB's position limits (J1 0.5416..5.7416, the rest the manual's), velocity limits.
LOWER = np.array([0.54159265359, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0])
UPPER = np.array([5.74159265359, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0])
VEL = np.array([0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5])
# §3 consolidated joint-side torque limits.
PEAK = np.array([75.0, 100.0, 60.0, 28.5, 11.5, 11.5, 2.2])
CONT = np.array([62.6, 84.2, 50.1, 26.8, 6.75, 6.75, 1.36])
ARMATURE = np.array([0.2052, 0.1889, 0.0669, 0.0346, 0.0033, 0.0033, 0.0004])
# §4 AC-02: mass, COM in DH frame i, (Ixx, Iyy, Izz, Ixy, Ixz, Iyz).
LINKS = [
    (10.76768767, (-0.00443422, 0.12189039, -0.00066489),
     (0.13488033, 0.11328369, 0.09046330, -0.00213041, -0.00012485, 0.00068555)),
    (3.87493756, (-0.00236983, 0.03105614, 0.01542114),
     (0.02140958, 0.01377875, 0.01558906, 0.00027172, 0.00002461, -0.00181920)),
    (1.80228141, (-0.03825858, 0.20750770, 0.00003309),
     (0.05911077, 0.00324550, 0.05927043, -0.00249612, 0.00000738, -0.00001767)),
    (2.40016804, (0.00498512, -0.00022942, 0.13271662),
     (0.01491672, 0.01482922, 0.00294463, 0.00001741, -0.00150604, -0.00002109)),
    (0.12376019, (0.00008921, 0.00511217, 0.00435824),
     (0.00005029, 0.00007582, 0.00006270, 0.00000020, -0.00000005, -0.00000359)),
    (0.41797364, (-0.00012262, -0.01703194, 0.02468336),
     (0.00055516, 0.00024367, 0.00045358, 0.00000061, -0.00000074, -0.00004590)),
    (0.06864753, (-0.00007974, 0.00016313, -0.00323552),
     (0.00003773, 0.00003806, 0.00007408, -0.00000019, 0.0, 0.0)),
]
FT_MASS, FT_THICK = 0.133, 0.012
PALM_MASS, PALM_COM = 0.60858, np.array([5.0e-5, -0.00446, 0.03727])  # hand-base frame
HAND_MASS = 0.60858 + 2 * 0.14109 + 3 * 0.062139 + 3 * 0.04166


def dh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard (Spong) DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def T_herb_frame0() -> np.ndarray:
    """Shoulder frame 0 in herb_base: mount rotation, origin on the HERB2 right shoulder."""
    T = np.eye(4)
    T[:3, :3] = R_MOUNT
    T[:3, 3] = SHOULDER
    return T


def dh_chain(q: np.ndarray, upto: int = 7) -> np.ndarray:
    """Frame ``upto`` in frame 0."""
    T = np.eye(4)
    for (a, alpha, d), qi in zip(DH[:upto], q[:upto]):
        T = T @ dh(a, alpha, d, qi)
    return T


def random_pose(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.exp3(rng.normal(size=3))
    T[:3, 3] = rng.uniform(-2.0, 2.0, size=3)
    return T


def fk(model: pin.Model, q: np.ndarray, frame: str) -> pin.SE3:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame)]


@pytest.fixture(scope="module")
def wam() -> WamModel:
    return load_wam()


# ---- kinematics ----------------------------------------------------------------------------


def test_committed_urdf_equals_builder() -> None:
    assert URDF_FILE.read_text() == build_urdf()
    assert load_wam().urdf == build_urdf()


@pytest.mark.parametrize("base", ["identity", "random"])
def test_fk_matches_independent_dh(base: str) -> None:
    rng = np.random.default_rng(7)
    T_wb = np.eye(4) if base == "identity" else random_pose(rng)
    w = load_wam(T_wb)
    data = w.model.createData()
    f_sh, f_fl = w.model.getFrameId("wam_shoulder"), w.model.getFrameId("wam_flange")
    # Base mount checked independently: wam_base origin = shoulder - R (0.22, 0.14, 0.346).
    T_herb_base = np.eye(4)
    T_herb_base[:3, :3] = R_MOUNT
    T_herb_base[:3, 3] = SHOULDER - R_MOUNT @ BASE_TO_FRAME0
    T_base_frame0 = np.eye(4)
    T_base_frame0[:3, 3] = BASE_TO_FRAME0
    for _ in range(200):
        q = rng.uniform(LOWER, UPPER)
        pin.framesForwardKinematics(w.model, data, q)
        rel = data.oMf[f_sh].actInv(data.oMf[f_fl]).homogeneous
        np.testing.assert_allclose(rel, dh_chain(q), atol=1e-9)
        world = T_wb @ T_herb_base @ T_base_frame0 @ dh_chain(q)
        np.testing.assert_allclose(data.oMf[f_fl].homogeneous, world, atol=1e-9)


def test_q_zero_points_forward_at_shoulder_height(wam: WamModel) -> None:
    q = np.zeros(7)
    np.testing.assert_allclose(fk(wam.model, q, "wam_shoulder").translation, SHOULDER, atol=1e-12)
    x = np.array([1.0, 0.0, 0.0])
    # Arm straight: 0.55 + 0.30 to the wrist, +0.06 flange; the two 0.045 elbow offsets cancel.
    np.testing.assert_allclose(fk(wam.model, q, "wam_link7").translation, SHOULDER + 0.85 * x,
                               atol=1e-12)
    np.testing.assert_allclose(fk(wam.model, q, "wam_flange").translation,
                               SHOULDER + (0.55 + 0.30 + 0.06) * x, atol=1e-12)
    grasp = fk(wam.model, q, GRASP_FRAME)
    np.testing.assert_allclose(grasp.translation, SHOULDER + (0.91 + FT_THICK + 0.12) * x,
                               atol=1e-12)
    np.testing.assert_allclose(grasp.rotation[:, 2], x, atol=1e-12)  # approach = forward
    # J1 axis is horizontal pointing forward; gravity is world -z.
    np.testing.assert_allclose(fk(wam.model, q, "wam_link1").rotation[:, 2], x, atol=1e-12)
    np.testing.assert_allclose(wam.model.gravity.linear, [0.0, 0.0, -9.81])
    np.testing.assert_allclose(wam.full_model.gravity.linear, [0.0, 0.0, -9.81])


def test_base_pose_moves_the_whole_robot() -> None:
    T = random_pose(np.random.default_rng(3))
    w = load_wam(T)
    np.testing.assert_allclose(w.T_world_base, T)
    np.testing.assert_allclose(fk(w.model, np.zeros(7), "herb_base").homogeneous, T, atol=1e-12)
    np.testing.assert_allclose(fk(w.model, np.zeros(7), "wam_shoulder").translation,
                               T[:3, :3] @ SHOULDER + T[:3, 3], atol=1e-12)


def test_grasp_jacobian_matches_finite_differences(wam: WamModel) -> None:
    rng = np.random.default_rng(11)
    m, data = wam.model, wam.model.createData()
    fid, h = m.getFrameId(GRASP_FRAME), 1e-6
    for _ in range(20):
        q = rng.uniform(LOWER + 1e-3, UPPER - 1e-3)
        J = pin.computeFrameJacobian(m, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        J_fd = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            plus, minus = fk(m, q + dq, GRASP_FRAME), fk(m, q - dq, GRASP_FRAME)
            J_fd[:3, i] = (plus.translation - minus.translation) / (2 * h)
            J_fd[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)


# ---- inertials -----------------------------------------------------------------------------


def test_total_moving_mass(wam: WamModel) -> None:
    expected = sum(link[0] for link in LINKS) + FT_MASS + HAND_MASS
    for model in (wam.full_model, wam.model):
        total = sum(inertia.mass for inertia in model.inertias)
        assert total == pytest.approx(expected, abs=1e-9)
    # The rounded sums quoted in wam.md: arm 19.46 + F/T 0.133 + hand 1.202.
    assert expected == pytest.approx(19.46 + 0.133 + 1.202, abs=5e-3)
    assert pin.computeTotalMass(wam.full_model) == pytest.approx(expected, abs=1e-9)


def test_link_inertials_in_world_at_q0(wam: WamModel) -> None:
    m, data, q = wam.full_model, wam.full_model.createData(), wam.arm_q_to_full_q(np.zeros(7))
    pin.forwardKinematics(m, data, q)
    T0 = T_herb_frame0()
    for i, (mass, com, (ixx, iyy, izz, ixy, ixz, iyz)) in enumerate(LINKS[:6], start=1):
        T_dh = T0 @ dh_chain(np.zeros(7), i)  # DH frame i in world
        body = m.inertias[m.getJointId(f"wam_j{i}")]
        oMi = data.oMi[m.getJointId(f"wam_j{i}")]
        assert body.mass == pytest.approx(mass, abs=1e-12)
        np.testing.assert_allclose(oMi.act(body.lever), T_dh[:3, :3] @ com + T_dh[:3, 3],
                                   atol=1e-12)
        I_dh = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        np.testing.assert_allclose(oMi.rotation @ body.inertia @ oMi.rotation.T,
                                   T_dh[:3, :3] @ I_dh @ T_dh[:3, :3].T, atol=1e-12)
    # Body 7 carries link 7 + F/T spacer + palm (fixed links merge into their parent joint).
    T7 = T0 @ dh_chain(np.zeros(7), 7)  # DH frame 7 = flange
    mass7, com7, _ = LINKS[6]
    T_hand = T7.copy()
    T_hand[:3, 3] += T7[:3, 2] * FT_THICK
    yaw = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # +pi/2 about z
    parts = [(mass7, T7[:3, :3] @ com7 + T7[:3, 3]),
             (FT_MASS, T7[:3, 3] + T7[:3, 2] * FT_THICK / 2),
             (PALM_MASS, T_hand[:3, :3] @ yaw @ PALM_COM + T_hand[:3, 3])]
    body7, oM7 = m.inertias[m.getJointId("wam_j7")], data.oMi[m.getJointId("wam_j7")]
    assert body7.mass == pytest.approx(sum(p[0] for p in parts), abs=1e-12)
    np.testing.assert_allclose(oM7.act(body7.lever),
                               sum(p[0] * p[1] for p in parts) / sum(p[0] for p in parts),
                               atol=1e-12)


def test_armature_applied(wam: WamModel) -> None:
    np.testing.assert_allclose(wam.model.armature, ARMATURE)
    full = wam.full_model
    arm_v = [full.joints[full.getJointId(n)].idx_v for n in wam.arm_joint_names]
    np.testing.assert_allclose(full.armature[arm_v], ARMATURE)
    np.testing.assert_allclose(wam.armature, ARMATURE)


# ---- limits --------------------------------------------------------------------------------


def test_urdf_limits_are_joint_side_table_values(wam: WamModel) -> None:
    root = ET.fromstring(wam.urdf)
    joints = {j.get("name"): j for j in root.iter("joint")}
    for i, name in enumerate(wam.arm_joint_names):
        lim = joints[name].find("limit")
        assert lim is not None
        assert float(lim.get("effort")) == PEAK[i]
        # herb.md quotes J1's limits to 11 decimals (the xacro's 2.6 +- pi)
        assert float(lim.get("lower")) == pytest.approx(LOWER[i], abs=1e-10)
        assert float(lim.get("upper")) == pytest.approx(UPPER[i], abs=1e-10)
        assert float(lim.get("velocity")) == VEL[i]
    efforts = [float(joints[n].find("limit").get("effort")) for n in wam.arm_joint_names]
    # Joint side, not herb_description's motor-side 1.8/1.8/1.8/1.6/0.6/0.6/0.174.
    assert efforts[1] > 50.0 and efforts[0] > 50.0 and efforts[3] > 20.0 and min(efforts) > 2.0
    np.testing.assert_allclose(wam.model.effortLimit, PEAK)
    np.testing.assert_allclose(wam.model.lowerPositionLimit, LOWER)
    np.testing.assert_allclose(wam.model.upperPositionLimit, UPPER)
    np.testing.assert_allclose(wam.model.velocityLimit, VEL)
    np.testing.assert_allclose(wam.tau_peak_nm, PEAK)
    np.testing.assert_allclose(wam.tau_continuous_nm, CONT)
    np.testing.assert_allclose(wam.q_lower, LOWER)
    np.testing.assert_allclose(wam.q_upper, UPPER)
    np.testing.assert_allclose(wam.v_max_rad_s, VEL)
    assert np.all(wam.a_max_rad_s2 > 0)
    np.testing.assert_allclose(wam.motor_peak_nm, [1.8, 1.8, 1.8, 1.6, 0.6, 0.6, 0.15])


def test_differential_torque_map(wam: WamModel) -> None:
    tr = wam.transmission
    m = tr.joint_to_motor_torque_nm(np.array([42.0, 10.0, 5.0, 18.0, 3.0, 2.0, 14.93]))
    # m2 = t2/(2 N2) - t3 n3/(2 N3), m3 = -t2/(2 N2) - t3 n3/(2 N3); n6 = 1 (wam.md §1/§3).
    np.testing.assert_allclose(m, [1.0, 10 / 56.5 - 5 * 1.68 / 56.5, -10 / 56.5 - 5 * 1.68 / 56.5,
                                   1.0, 3 / 18.96 - 2 / 18.96, -3 / 18.96 - 2 / 18.96, 1.0])


def test_hand_preshapes_within_limits(wam: WamModel) -> None:
    full = wam.full_model
    assert set(wam.hand_preshapes) >= {"open", "cage", "closed", "spread_cage"}
    for name in wam.hand_preshapes:
        q = wam.arm_q_to_full_q(wam.q_home, name)
        assert np.all(q >= full.lowerPositionLimit - 1e-12)
        assert np.all(q <= full.upperPositionLimit + 1e-12)


def test_reduced_model_matches_full_model_at_preshape() -> None:
    rng = np.random.default_rng(5)
    for preshape in ("open", "cage", "closed", "spread_cage"):
        w = load_wam(hand_preshape=preshape)
        assert w.model.nq == 7 and w.full_model.nq == 15
        assert tuple(w.model.names[1:]) == w.arm_joint_names
        q = rng.uniform(LOWER, UPPER)
        q_full = w.arm_q_to_full_q(q)
        np.testing.assert_allclose(w.full_q_to_arm_q(q_full), q)
        for frame in ("bh_grasp", "bh_finger1_tip", "bh_finger3_tip", "bh_link22"):
            np.testing.assert_allclose(fk(w.model, q, frame).homogeneous,
                                       fk(w.full_model, q_full, frame).homogeneous, atol=1e-12)


def test_load_wam_is_cached() -> None:
    assert load_wam() is load_wam(np.eye(4), "open")
    assert load_wam(hand_preshape="cage") is not load_wam()
    with pytest.raises(KeyError):
        load_wam(hand_preshape="fist")


# ---- collision table and home --------------------------------------------------------------


@pytest.mark.parametrize("preshape", ["open", "cage", "closed", "spread_cage"])
def test_collision_primitives_are_well_formed(preshape: str) -> None:
    w = load_wam(hand_preshape=preshape)
    assert len({p.name for p in w.collision_primitives}) == len(w.collision_primitives)
    links = {p.link for p in w.collision_primitives}
    assert {"wam_base", *(f"wam_link{i}" for i in range(1, 8)), "bh_base", "bh_link33"} <= links
    for p in w.collision_primitives:
        assert w.model.existFrame(p.parent), p.parent
        assert all(d > 0 for d in p.dims)
        R = p.T_link_shape[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    # Finger shapes frozen in bh_base land where the full model's finger links put them.
    rng = np.random.default_rng(2)
    q = rng.uniform(LOWER, UPPER)
    local = {p.name: p for p in LINK_COLLISION_PRIMITIVES}
    for p in w.collision_primitives:
        world_reduced = fk(w.model, q, p.parent).homogeneous @ p.T_link_shape
        lp = local[p.name]
        world_full = fk(w.full_model, w.arm_q_to_full_q(q), lp.parent).homogeneous @ lp.T_link_shape
        np.testing.assert_allclose(world_reduced, world_full, atol=1e-12)


def _fcl_shape(p: CollisionPrimitive) -> fcl.CollisionGeometry:
    kinds = {"capsule": fcl.Capsule, "cylinder": fcl.Cylinder, "box": fcl.Box,
             "sphere": fcl.Sphere}
    return kinds[p.kind](*p.dims)


def _self_clearance(w: WamModel, q: np.ndarray) -> float:
    """Smallest distance [m] between shapes of pairs that are not allowed to touch, HERB's
    static body included."""
    data = w.model.createData()
    pin.framesForwardKinematics(w.model, data, q)
    objs = []
    for p in w.collision_primitives + w.body_primitives:
        T = data.oMf[w.model.getFrameId(p.parent)].homogeneous @ p.T_link_shape
        objs.append((p, fcl.CollisionObject(_fcl_shape(p), fcl.Transform(T[:3, :3], T[:3, 3]))))
    return min(fcl.distance(oa, ob, fcl.DistanceRequest(), fcl.DistanceResult())
               for (a, oa), (b, ob) in itertools.combinations(objs, 2)
               if not is_collision_allowed(a, b))


@pytest.mark.parametrize("preshape", ["open", "cage", "closed", "spread_cage"])
def test_q_home_in_limits_and_self_collision_free(preshape: str) -> None:
    w = load_wam(hand_preshape=preshape)
    assert np.all(w.q_home >= LOWER + 0.3) and np.all(w.q_home <= UPPER - 0.3)
    assert _self_clearance(w, w.q_home) > 0.02
    assert _self_clearance(w, np.zeros(7)) > 0.0  # the straight arm is free too
