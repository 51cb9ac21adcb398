"""Analytic WAM IK (pregrasp_planner.kinematics.ik), checked against PINOCCHIO forward kinematics of the real model."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.kinematics.ik import (
    DEFAULT_FREE_STEP_RAD,
    MIN_SEPARATION_RAD,
    WAM_DH,
    IkSolver,
    WamIkParameters,
    dh_forward_kinematics,
    solve_ik,
    solve_ik_batch,
)

wam_models = pytest.importorskip("wam_description.models")

TOL = 1e-6  # m and rad, against pinocchio


@pytest.fixture(scope="module")
def wam():
    return wam_models.load_wam()


@pytest.fixture(scope="module")
def params(wam):
    return WamIkParameters.from_model(wam, wam_models.GRASP_FRAME)


@pytest.fixture(scope="module")
def solver(params):
    return IkSolver(params)


class PinFk:
    """Independent FK: pinocchio on load_wam().model."""

    def __init__(self, wam, frame: str = wam_models.GRASP_FRAME) -> None:
        self.model, self.data = wam.model, wam.model.createData()
        self.fid = self.model.getFrameId(frame)

    def __call__(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.fid].copy()

    def errors(self, q: np.ndarray, T_target: np.ndarray) -> tuple[float, float]:
        M = self(q)
        err_p = float(np.linalg.norm(M.translation - T_target[:3, 3]))
        err_r = float(np.linalg.norm(pin.log3(M.rotation.T @ T_target[:3, :3])))
        return err_p, err_r


def random_targets(wam, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    qs = rng.uniform(wam.q_lower, wam.q_upper, size=(n, 7))
    fk = PinFk(wam)
    return qs, np.array([fk(q).homogeneous for q in qs])


def check_solutions(wam, fk: PinFk, sols: np.ndarray, T_target: np.ndarray) -> None:
    assert sols.ndim == 2 and sols.shape[1] == 7
    assert np.all(np.isfinite(sols))
    assert np.all(sols >= wam.q_lower) and np.all(sols <= wam.q_upper)
    for q in sols:
        err_p, err_r = fk.errors(q, T_target)
        assert err_p <= TOL and err_r <= TOL, (q, err_p, err_r)
    if len(sols) > 1:
        d = np.max(np.abs(sols[:, None, :] - sols[None, :, :]), axis=-1)
        np.fill_diagonal(d, np.inf)
        assert d.min() >= MIN_SEPARATION_RAD - 1e-9


def test_from_model_frames_agree_with_pinocchio(wam, params):
    """Frame 0 is the model's shoulder frame; the DH chain + tool offset reproduces pinocchio FK."""
    data = wam.model.createData()
    pin.framesForwardKinematics(wam.model, data, np.zeros(7))
    T_shoulder = data.oMf[wam.model.getFrameId(wam_models.SHOULDER_FRAME)].homogeneous
    np.testing.assert_allclose(params.T_world_frame0, T_shoulder, atol=1e-12)
    fk = PinFk(wam)
    rng = np.random.default_rng(3)
    for q in rng.uniform(wam.q_lower, wam.q_upper, size=(50, 7)):
        T = params.T_world_frame0 @ dh_forward_kinematics(q[None], params.dh)[0] @ params.T_flange_tool
        np.testing.assert_allclose(T, fk(q).homogeneous, atol=1e-12)
    # Flange tool: identity offset from DH frame 7.
    p_flange = WamIkParameters.from_model(wam, wam_models.FLANGE_FRAME)
    np.testing.assert_allclose(p_flange.T_flange_tool, np.eye(4), atol=1e-12)


def test_random_poses_success_and_recovery(wam, solver):
    """500 poses from random in-limit configurations, default step: >= 95 % solved, >= 80 % recovered."""
    n = 500
    qs, targets = random_targets(wam, n, seed=20260)
    fk = PinFk(wam)
    results = [solver.solve(T) for T in targets]
    batch = solver.solve_batch(targets)
    solved = recovered = 0
    counts = []
    for q_gen, T, sols, sols_b in zip(qs, targets, results, batch):
        np.testing.assert_array_equal(sols, sols_b)
        check_solutions(wam, fk, sols, T)
        counts.append(len(sols))
        if len(sols):
            solved += 1
            recovered += bool(np.min(np.max(np.abs(sols - q_gen), axis=1)) <= 0.1)
    print(f"\nIK step {DEFAULT_FREE_STEP_RAD}: success {solved / n:.3f}, recovery {recovered / n:.3f}, "
          f"mean {np.mean(counts):.0f} solutions/pose")
    assert solved / n >= 0.95
    assert recovered / n >= 0.80


def test_fine_step_recovers_more(wam, solver):
    n = 100
    qs, targets = random_targets(wam, n, seed=7)
    fk = PinFk(wam)
    sols_all = solver.solve_batch(targets, free_step_rad=0.05)
    rec = 0
    for q_gen, T, sols in zip(qs, targets, sols_all):
        check_solutions(wam, fk, sols, T)
        rec += bool(len(sols)) and bool(np.min(np.max(np.abs(sols - q_gen), axis=1)) <= 0.1)
    print(f"\nIK step 0.05: recovery {rec / n:.3f}")
    assert rec / n >= 0.9


def test_seed_is_recovered_first_and_max_solutions(wam, solver):
    qs, targets = random_targets(wam, 20, seed=11)
    for q_gen, T in zip(qs, targets):
        sols = solver.solve(T, q_seed=q_gen)
        # The J3 grid passes through the seed's q3, so the generating configuration itself is found.
        np.testing.assert_allclose(sols[0], q_gen, atol=1e-7)
        d = np.linalg.norm(sols - q_gen, axis=1)
        assert np.all(np.diff(d) >= 0.0)
        assert len(solver.solve(T, q_seed=q_gen, max_solutions=3)) == min(3, len(sols))


def test_functional_api_matches_solver(wam, params, solver):
    _, targets = random_targets(wam, 5, seed=5)
    for T, sols in zip(targets, solve_ik_batch(params, targets, free_step_rad=0.1)):
        np.testing.assert_array_equal(solve_ik(params, T, free_step_rad=0.1), sols)
        np.testing.assert_array_equal(solver.solve(T), sols)


@pytest.mark.parametrize(
    "q_gen",
    [
        (3.4, 0.5, 0.2, 1.2, 0.3, 0.0, 0.5),  # wrist singular: J5 and J7 aligned
        (3.4, 0.0, 0.2, 0.0, 0.3, 0.5, 0.5),  # arm straight along J1: shoulder + elbow singular
        (math.pi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # both (J1 at the centre of HERB's range)
        (1.0, 1.2, -0.4, -0.9, 0.2, 1.6, 3.0),  # on joint limits
    ],
)
def test_singular_and_boundary_poses(wam, solver, q_gen):
    fk = PinFk(wam)
    T = fk(np.array(q_gen)).homogeneous
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for kwargs in ({}, {"q_seed": np.array(q_gen)}, {"free_step_rad": 0.05}):
            sols = solver.solve(T, **kwargs)
            assert len(sols) > 0
            check_solutions(wam, fk, sols, T)
        sols = solver.solve(T, q_seed=np.array(q_gen))
        # An equivalent configuration (same pose) is always at the top; for the wrist singularity with
        # the seed the seed's own q5 is used, so the generating configuration comes back exactly.
        if q_gen[5] == 0.0 and q_gen[1] != 0.0:
            np.testing.assert_allclose(sols[0], q_gen, atol=1e-7)


def test_unreachable_pose_gives_empty(wam, solver):
    T = np.eye(4)
    T[:3, 3] = solver.params.T_world_frame0[:3, 3] + np.array([2.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sols = solver.solve(T)
    assert sols.shape == (0, 7)


def test_wraps_into_shifted_limits(wam, params):
    """HERB's re-zeroed J1 range (0.54 .. 5.74 rad, herb.md §4, the model's) needs the 2 pi wrap:
    atan2 gives J1 in (-pi, pi]."""
    lo, hi = params.q_lower.copy(), params.q_upper.copy()
    assert (lo[0], hi[0]) == pytest.approx((0.5416, 5.7416), abs=1e-4)
    shifted = params
    q_gen = np.array([4.0, 0.5, 0.3, 1.0, -0.5, 0.7, 0.2])
    fk = PinFk(wam)
    T = fk(q_gen).homogeneous  # pinocchio ignores limits; q1 = 4.0 is within the shifted range
    sols = IkSolver(shifted).solve(T, q_seed=q_gen)
    assert np.all(sols[:, 0] >= lo[0]) and np.all(sols[:, 0] <= hi[0])
    np.testing.assert_allclose(sols[0], q_gen, atol=1e-7)
    for q in sols[:20]:
        assert max(fk.errors(q, T)) <= TOL


def test_selection_sized_batch_equals_smaller_batches(wam, solver):
    """A selection-sized batch (200 poses) gives each pose the solutions it gets in a batch of
    7: poses of one batch do not interact, and every solution reaches its pose. The batch's
    speed is measured by scripts/bench_selection (IK sol/s), not asserted here."""
    n = 200
    _, targets = random_targets(wam, n, seed=99)
    whole = solver.solve_batch(targets)
    chunked = [sols for i in range(0, n, 7) for sols in solver.solve_batch(targets[i:i + 7])]
    assert len(whole) == len(chunked) == n
    fk = PinFk(wam)
    for T, sols, sols_chunked in zip(targets, whole, chunked):
        np.testing.assert_array_equal(sols, sols_chunked)
        check_solutions(wam, fk, sols, T)
    assert sum(len(sols) > 0 for sols in whole) >= 0.95 * n


def test_rejects_non_wam_dh():
    bad = list(WAM_DH)
    bad[1] = (0.1, bad[1][1], 0.0)
    with pytest.raises(ValueError):
        WamIkParameters(np.eye(4), np.eye(4), tuple(bad))
