"""Payload cost metric (pregrasp_planner.kinematics.payload), Eqs. (1)-(3), against independent expectations:
closed forms of a planar 2-link arm, RNEA + bisection on the WAM, finite differences, motor-torque map."""
from __future__ import annotations

import types
import warnings

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.kinematics.payload import PayloadConfig, PayloadModel

G0 = 9.81
L1, L2, M1, M2 = 0.5, 0.3, 2.0, 1.0


# ----------------------------------------------------------------------------------------- planar arm
def planar_arm(t1: float, t2: float) -> types.SimpleNamespace:
    """Two links in the world x-z plane, both joints about +y, link i along its x; tip frame 'tip'."""
    model = pin.Model()
    inertia = np.diag([1e-4, 1e-4, 1e-4])
    j1 = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(M1, np.array([L1 / 2, 0, 0]), inertia), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([L1, 0, 0])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(M2, np.array([L2 / 2, 0, 0]), inertia), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", j2, pin.SE3(np.eye(3), np.array([L2, 0, 0])), pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion(np.array([0, 0, -G0]), np.zeros(3))
    return types.SimpleNamespace(model=model, tau_peak_nm=np.array([t1, t2]), tau_continuous_nm=np.array([t1, t2]))


def planar_expected(q: np.ndarray, t: np.ndarray, subtract_gravity: bool) -> float:
    """Closed form: a rotation about +y moves a point at horizontal offset x by dz/dq = -x, so the unit
    downward force gives tau_hat_j = x_tip - x_joint_j; gravity holding torque g_j = -g0 * sum m x_com."""
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    x_elbow, x_tip = L1 * c1, L1 * c1 + L2 * c12
    tau_hat = np.array([x_tip, x_tip - x_elbow])
    g = np.zeros(2)
    if subtract_gravity:
        g = -G0 * np.array([M1 * L1 / 2 * c1 + M2 * (x_elbow + L2 / 2 * c12), M2 * L2 / 2 * c12])
    if np.any(np.abs(g) > t):
        return 0.0
    p = [max(0.0, (t[j] + np.sign(tau_hat[j]) * g[j]) / abs(tau_hat[j])) for j in range(2) if abs(tau_hat[j]) > 1e-12]
    return min(p, default=np.inf)


def test_planar_horizontal_closed_form():
    arm = planar_arm(20.0, 5.0)
    pm = PayloadModel(arm, PayloadConfig(grasp_frame="tip"))
    np.testing.assert_allclose(pm.tau_hat(np.zeros(2)), [L1 + L2, L2], atol=1e-12)
    assert pm.payload_n(np.zeros(2)) == pytest.approx(min(20.0 / (L1 + L2), 5.0 / L2), rel=1e-12)
    assert pm.cost(np.zeros(2)) == pytest.approx(1.0 / min(20.0 / 0.8, 5.0 / 0.3), rel=1e-12)


@pytest.mark.parametrize("subtract_gravity", [False, True])
def test_planar_random_closed_form(subtract_gravity):
    t = np.array([30.0, 8.0])
    pm = PayloadModel(planar_arm(*t), PayloadConfig(grasp_frame="tip", subtract_gravity=subtract_gravity))
    rng = np.random.default_rng(1)
    Q = rng.uniform(-np.pi, np.pi, size=(200, 2))
    expected = np.array([planar_expected(q, t, subtract_gravity) for q in Q])
    np.testing.assert_allclose(pm.payloads_n(Q), expected, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose([pm.payload_n(q) for q in Q[:10]], expected[:10], rtol=1e-10)


def test_planar_limiting_joint():
    pm = PayloadModel(planar_arm(20.0, 5.0), PayloadConfig(grasp_frame="tip"))
    assert pm.limiting_joint(np.zeros(2)) == 1  # 5/0.3 = 16.7 N < 20/0.8 = 25 N
    pm = PayloadModel(planar_arm(10.0, 5.0), PayloadConfig(grasp_frame="tip"))
    assert pm.limiting_joint(np.zeros(2)) == 0  # 12.5 N < 16.7 N


def test_zero_payload_and_unloaded_joints_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pm = PayloadModel(planar_arm(0.0, 5.0), PayloadConfig(grasp_frame="tip"))
        assert pm.payload_n(np.zeros(2)) == 0.0
        assert pm.cost(np.zeros(2)) == np.inf
        assert np.all(pm.costs(np.zeros((3, 2))) == np.inf)
        # Link 2 hanging straight down: tau_hat_2 = 0, so a tiny J2 limit does not matter.
        pm = PayloadModel(planar_arm(20.0, 1e-9), PayloadConfig(grasp_frame="tip"))
        q = np.array([0.0, np.pi / 2])  # +y rotation by pi/2 turns +x into -z
        np.testing.assert_allclose(pm.tau_hat(q), [L1, 0.0], atol=1e-12)
        assert pm.payload_n(q) == pytest.approx(20.0 / L1, rel=1e-12)
        assert pm.limiting_joint(q) == 0
        # Whole arm hanging down: nothing limits.
        q = np.array([np.pi / 2, 0.0])
        assert pm.payload_n(q) == np.inf and pm.cost(q) == 0.0
        assert pm.limiting_joint(q) is None
        # Gravity alone exceeds a limit: p = 0.
        pm = PayloadModel(planar_arm(1.0, 5.0), PayloadConfig(grasp_frame="tip", subtract_gravity=True))
        assert pm.payload_n(np.zeros(2)) == 0.0 and pm.cost(np.zeros(2)) == np.inf


# ----------------------------------------------------------------------------------------- the WAM
wam_models = pytest.importorskip("wam_description.models")


@pytest.fixture(scope="module")
def wam():
    return wam_models.load_wam()


@pytest.fixture(scope="module")
def random_q(wam):
    rng = np.random.default_rng(2024)
    return rng.uniform(wam.q_lower, wam.q_upper, size=(40, 7))


def static_torque(model: pin.Model, data: pin.Data, frame: str, q: np.ndarray, weight_n: float) -> np.ndarray:
    """RNEA joint torque holding the arm (model gravity) and a weight [N] hanging at ``frame``."""
    fid = model.getFrameId(frame)
    jid = model.frames[fid].parentJoint
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    oMi, p = data.oMi[jid], data.oMf[fid].translation
    F = np.array([0.0, 0.0, -weight_n])  # world force on the robot at p
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    # Wrench expressed in the joint frame, about the joint origin.
    fext[jid] = pin.Force(oMi.rotation.T @ F, oMi.rotation.T @ np.cross(p - oMi.translation, F))
    zero = np.zeros(model.nv)
    return np.array(pin.rnea(model, data, q, zero, zero, fext))


def bisect_payload(feasible, hi: float = 1e4, iters: int = 80) -> float:
    if not feasible(0.0):
        return 0.0
    if feasible(hi):
        return np.inf
    lo = 0.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("limits", ["peak", "continuous"])
@pytest.mark.parametrize("subtract_gravity", [True, False])
def test_wam_matches_rnea_bisection(wam, random_q, limits, subtract_gravity):
    model = pin.Model(wam.model)
    if not subtract_gravity:
        model.gravity = pin.Motion.Zero()  # the paper's metric ignores the arm's own weight
    data = model.createData()
    tmax = np.asarray(wam.tau_peak_nm if limits == "peak" else wam.tau_continuous_nm)
    pm = PayloadModel(wam, PayloadConfig(torque_limits=limits, subtract_gravity=subtract_gravity))
    got = pm.payloads_n(random_q)
    for q, p in zip(random_q, got):
        ref = bisect_payload(lambda w: bool(np.all(np.abs(static_torque(model, data, wam.GRASP_FRAME, q, w))
                                                   <= tmax)))
        assert p == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_wam_tau_hat_is_minus_dz_dq(wam, random_q):
    """tau = J^T f with f = (0, 0, -1): tau_j = -dz_grasp/dq_j (central differences of pinocchio FK)."""
    pm = PayloadModel(wam)
    model, data = wam.model, wam.model.createData()
    fid = model.getFrameId(wam.GRASP_FRAME)

    def z(q: np.ndarray) -> float:
        pin.framesForwardKinematics(model, data, q)
        return float(data.oMf[fid].translation[2])

    h = 1e-6
    for q in random_q[:10]:
        fd = np.array([-(z(q + h * e) - z(q - h * e)) / (2 * h) for e in np.eye(7)])
        np.testing.assert_allclose(pm.tau_hat(q), fd, atol=1e-8)


def test_wam_coupling_never_increases_payload_and_matches_motor_map(wam):
    rng = np.random.default_rng(5)
    Q = rng.uniform(wam.q_lower, wam.q_upper, size=(2000, 7))
    for limits in ("peak", "continuous"):
        for sg in (False, True):
            base = PayloadConfig(torque_limits=limits, subtract_gravity=sg)
            off = PayloadModel(wam, base).payloads_n(Q)
            on = PayloadModel(wam, PayloadConfig(torque_limits=limits, subtract_gravity=sg,
                                                 differential_coupling=True)).payloads_n(Q)
            assert np.all(on <= off)
            assert np.mean(on < off - 1e-9) > 0.05  # the coupling actually binds somewhere
    # Independent check: bisection on the joint->motor torque map of the transmission (peak, gravity on).
    pm = PayloadModel(wam, PayloadConfig(subtract_gravity=True, differential_coupling=True))
    data = wam.model.createData()
    motor_lim = np.asarray(wam.motor_peak_nm)
    pair_motors = [k for pair in wam.transmission.differential_pairs_idx0 for k in pair]

    def feasible(q: np.ndarray, w: float) -> bool:
        tau = static_torque(wam.model, data, wam.GRASP_FRAME, q, w)
        m = wam.transmission.joint_to_motor_torque_nm(tau)
        return bool(np.all(np.abs(tau) <= wam.tau_peak_nm) and np.all(np.abs(m[pair_motors]) <= motor_lim[pair_motors]))

    for q in Q[:40]:
        assert pm.payload_n(q) == pytest.approx(bisect_payload(lambda w: feasible(q, w)), rel=1e-9, abs=1e-9)


def test_wam_horizontal_extension_matches_reference(wam):
    """q = 0 on HERB's sideways mount: arm straight forward, horizontal, J2/J4/J6 against gravity.

    wam.md §7 (load 0.12 m past the flange, FT + hand 1.33 kg, gravity subtracted): 3.85 kg peak (J4 binds),
    2.95 kg continuous (J6 binds). Our grasp point sits 0.132 m past the flange, so slightly less."""
    total_mass = sum(wam.model.inertias[i].mass for i in range(1, wam.model.njoints))
    assert total_mass == pytest.approx(19.46 + 0.133 + 1.202, abs=0.01)  # hand + FT included
    q0 = np.zeros(7)
    peak = PayloadModel(wam, PayloadConfig(subtract_gravity=True))
    cont = PayloadModel(wam, PayloadConfig(subtract_gravity=True, torque_limits="continuous"))
    bd = peak.breakdown(q0)
    np.testing.assert_allclose(np.abs(bd.tau_hat[[1, 3, 5]]), [0.55 + 0.3 + 0.06 + 0.132, 0.492, 0.192], atol=1e-9)
    assert 38.0 < bd.tau_gravity_hold[1] < 43.0 and 9.0 < bd.tau_gravity_hold[3] < 12.0  # wam.md: ~40, ~10 N·m
    assert peak.limiting_joint(q0) == 3 and cont.limiting_joint(q0) == 5
    assert 3.5 < peak.payload_kg(q0) < 3.85 and 2.5 < cont.payload_kg(q0) < 2.95  # lever 0.492 m, not 0.48 m
    # wam.md's exact case: a frame 0.12 m past the flange on a copy of the model.
    model = pin.Model(wam.model)
    flange = model.frames[model.getFrameId(wam.FLANGE_FRAME)]
    model.addFrame(pin.Frame("load_012", flange.parentJoint,
                             flange.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.12])), pin.FrameType.OP_FRAME))
    stub = types.SimpleNamespace(model=model, tau_peak_nm=wam.tau_peak_nm, tau_continuous_nm=wam.tau_continuous_nm)
    peak_012 = PayloadModel(stub, PayloadConfig(grasp_frame="load_012", subtract_gravity=True))
    cont_012 = PayloadModel(stub, PayloadConfig(grasp_frame="load_012", subtract_gravity=True,
                                                torque_limits="continuous"))
    assert peak_012.payload_kg(q0) == pytest.approx(3.85, rel=0.03) and peak_012.limiting_joint(q0) == 3
    assert cont_012.payload_kg(q0) == pytest.approx(2.95, rel=0.05) and cont_012.limiting_joint(q0) == 5
    # Without gravity subtraction (the paper's metric) J4 still binds: 28.5 N·m / 0.492 m.
    assert PayloadModel(wam).payload_n(q0) == pytest.approx(28.5 / 0.492, rel=1e-9)


def test_wam_vectorised_costs_equal_the_per_configuration_costs(wam):
    # Speed is scripts/bench_selection's business (a timed assertion here failed whenever the
    # shared machine was loaded); what must hold is that the batch equals the one-by-one cost.
    rng = np.random.default_rng(8)
    Q = rng.uniform(wam.q_lower, wam.q_upper, size=(2000, 7))
    for cfg in (PayloadConfig(), PayloadConfig(subtract_gravity=True, differential_coupling=True)):
        pm = PayloadModel(wam, cfg)
        c = pm.costs(Q)
        assert c.shape == (len(Q),)
        np.testing.assert_array_equal(c[::10], [pm.cost(q) for q in Q[::10]])
        assert np.all(c >= 0.0)
