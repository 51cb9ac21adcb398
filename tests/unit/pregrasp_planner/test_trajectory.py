"""Path resampling, the path cost integral of Section V-A, and time parameterization."""
from __future__ import annotations

import logging
import math
import warnings

import numpy as np
import pytest

from pregrasp_planner import trajectory as path_mod
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.trajectory import (evaluate_path, path_length_rad, resample, time_parameterize)
from wam_description.models import load_wam

WAM = load_wam()
V_MAX = np.array(WAM.v_max_rad_s)
A_MAX = np.array(WAM.a_max_rad_s2)


class ConstantCost:
    """Stub payload model: c(q) = value everywhere."""

    def __init__(self, value: float) -> None:
        self.value = value

    def costs(self, Q: np.ndarray) -> np.ndarray:
        return np.full(len(Q), self.value)


class LinearCost:
    """Stub payload model: c(q) = a + b * u . (q - q0), linear along the unit direction u."""

    def __init__(self, a: float, b: float, q0: np.ndarray, u: np.ndarray) -> None:
        self.a, self.b, self.q0, self.u = a, b, q0, u / np.linalg.norm(u)

    def costs(self, Q: np.ndarray) -> np.ndarray:
        return self.a + self.b * (np.asarray(Q) - self.q0) @ self.u


class TableCost:
    """Stub payload model: looks each row up in a table of (q, c) pairs (exact match)."""

    def __init__(self, pairs: list[tuple[np.ndarray, float]], default: float = 1.0) -> None:
        self.pairs, self.default = pairs, default

    def costs(self, Q: np.ndarray) -> np.ndarray:
        out = np.full(len(Q), self.default)
        for i, q in enumerate(Q):
            for p, c in self.pairs:
                if np.array_equal(q, p):
                    out[i] = c
        return out


def _random_path(rng: np.random.Generator, n: int, scale: float = 0.5) -> np.ndarray:
    centre = 0.5 * (WAM.q_lower + WAM.q_upper)
    return centre + scale * rng.uniform(-1, 1, (n, 7)) * 0.5 * (WAM.q_upper - WAM.q_lower)


# ----------------------------------------------------------------------------- resample

@pytest.mark.parametrize("step", [0.01, 0.05, 0.3])
def test_resample_bounds_steps_and_keeps_every_vertex(step: float) -> None:
    rng = np.random.default_rng(3)
    P = _random_path(rng, 6)
    P[3] = P[2]  # a duplicate vertex is kept too
    P[4] = P[3] + step * np.eye(7)[0]  # a segment of exactly one step stays one step
    R = resample(P, step)
    seg = np.linalg.norm(np.diff(R, axis=0), axis=1)
    assert np.all(seg <= step * (1 + 1e-9))
    # Every original vertex appears, in order, exactly (not a rounded copy).
    k = 0
    for v in P:
        while not np.array_equal(R[k], v):
            k += 1
        k += 1
    assert np.array_equal(R[0], P[0]) and np.array_equal(R[-1], P[-1])
    assert path_length_rad(R) == pytest.approx(path_length_rad(P), rel=1e-12)
    assert np.count_nonzero(np.all(np.diff(R, axis=0) == 0, axis=1)) == 1
    i = int(np.flatnonzero(np.all(R == P[3], axis=1))[-1])
    assert np.array_equal(R[i + 1], P[4])  # the exact one-step segment was not split


def test_resample_points_lie_on_the_polyline_equally_spaced() -> None:
    a, b = np.zeros(7), np.linspace(0.1, 0.7, 7)
    R = resample(np.stack([a, b]), 0.1)
    n = math.ceil(np.linalg.norm(b - a) / 0.1)
    assert len(R) == n + 1
    np.testing.assert_allclose(R, a + np.linspace(0, 1, n + 1)[:, None] * (b - a), atol=1e-15)


def test_resample_edge_cases() -> None:
    one = np.ones((1, 7))
    assert np.array_equal(resample(one, 0.1), one)
    for bad_step in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(PlanningError) as err:
            resample(np.zeros((2, 7)), bad_step)
        assert err.value.code == ErrorCode.INVALID_TRAJECTORY
    with pytest.raises(PlanningError):
        resample(np.full((2, 7), math.nan), 0.1)
    with pytest.raises(PlanningError):
        resample(np.zeros((0, 7)), 0.1)


# ----------------------------------------------------------------------------- path cost

def test_cost_of_a_straight_path_in_a_constant_cost_region_is_c_times_length() -> None:
    q0, q1 = np.zeros(7), np.array([0.3, -0.2, 0.5, 0.1, 0.0, 0.4, -0.6])
    c = 0.0137
    ev = evaluate_path(np.stack([q0, q1]), ConstantCost(c), step_rad=0.01)
    L = float(np.linalg.norm(q1 - q0))
    assert ev.cost == pytest.approx(c * L, rel=1e-12)
    assert ev.length_rad == pytest.approx(L, rel=1e-12)
    assert ev.min_payload_n == pytest.approx(1.0 / c, rel=1e-12)
    assert ev.costs_along.shape == ev.arc_length_rad.shape == (math.ceil(L / 0.01) + 1,)
    assert ev.arc_length_rad[0] == 0.0 and ev.arc_length_rad[-1] == pytest.approx(L)
    assert np.all(np.diff(ev.arc_length_rad) > 0)


def test_cost_with_linearly_varying_cost_matches_the_analytic_sum_and_the_integral() -> None:
    q0 = np.full(7, 0.1)
    u = np.array([1.0, 2.0, -1.0, 0.5, 0.0, 1.0, -2.0])
    u /= np.linalg.norm(u)
    L, h, a, b = 1.0, 0.01, 0.02, 0.05  # c goes from a at q0 to a + b L at the end
    model = LinearCost(a, b, q0, u)
    ev = evaluate_path(np.stack([q0, q0 + L * u]), model, step_rad=h)
    n = round(L / h)
    # Right Riemann sum of (a + b s) ds on n equal steps: a L + b h^2 n (n + 1) / 2.
    assert ev.cost == pytest.approx(a * L + b * h * h * n * (n + 1) / 2, rel=1e-9)
    integral = a * L + b * L * L / 2
    assert abs(ev.cost - integral) <= b * L * h / 2 + 1e-12
    # Finer resampling converges to the integral.
    fine = evaluate_path(np.stack([q0, q0 + L * u]), model, step_rad=h / 10)
    assert abs(fine.cost - integral) < abs(ev.cost - integral)
    assert ev.min_payload_n == pytest.approx(1.0 / (a + b * L))


def test_inf_cost_stays_inf_without_warnings_and_duplicates_add_nothing() -> None:
    q0, q1, q2 = np.zeros(7), np.full(7, 0.01), np.full(7, 0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ev = evaluate_path(np.stack([q0, q1, q2]), TableCost([(q1, math.inf)]), step_rad=1.0)
        assert ev.cost == math.inf and ev.min_payload_n == 0.0
        # c = inf at a duplicated point: the zero-length segment adds 0 (not nan), and the
        # first point's cost is not part of the sum (k >= 1).
        ev = evaluate_path(np.stack([q0, q0, q1]), TableCost([(q0, math.inf)], 2.0), step_rad=1.0)
        assert ev.cost == pytest.approx(2.0 * np.linalg.norm(q1 - q0))
        assert ev.min_payload_n == 0.0
        ev = evaluate_path(np.stack([q0, q1]), ConstantCost(0.0), step_rad=0.01)
        assert ev.cost == 0.0 and ev.min_payload_n == math.inf


def test_evaluate_path_with_the_real_payload_model() -> None:
    from pregrasp_planner.kinematics.payload import PayloadModel

    payload = PayloadModel(WAM)
    P = np.stack([WAM.q_home, WAM.q_home + 0.3])
    ev = evaluate_path(P, payload, step_rad=0.01)
    R = resample(P, 0.01)
    np.testing.assert_allclose(ev.costs_along, payload.costs(R), rtol=1e-12)
    manual = float(np.sum(payload.costs(R)[1:] * np.linalg.norm(np.diff(R, axis=0), axis=1)))
    assert ev.cost == pytest.approx(manual, rel=1e-12) and 0 < ev.cost < math.inf


# ----------------------------------------------------------------------------- timing

def _check_timing(tp: path_mod.TimedPath, P: np.ndarray, tol: float = 0.01) -> None:
    t = tp.times_s
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert np.array_equal(tp.positions[0], P[0]) and np.array_equal(tp.positions[-1], P[-1])
    assert np.all(tp.velocities[0] == 0) and np.all(tp.velocities[-1] == 0)
    assert tp.positions.shape == tp.velocities.shape == tp.accelerations.shape == (len(t), 7)
    # Velocity limits hold exactly, up to float rounding (issue 13: an outside check of
    # /joint_states found 0.16 % overshoots); accelerations within `tol` (sampling).
    v_exact = V_MAX * (1 + 1e-12)
    assert np.all(np.abs(tp.velocities) <= v_exact)
    assert np.all(np.abs(tp.accelerations) <= (1 + tol) * A_MAX)
    # Finite differences of the sampled positions (independent of the reported derivatives).
    dt = np.diff(t)
    fv = np.diff(tp.positions, axis=0) / dt[:, None]
    assert np.all(np.abs(fv) <= v_exact)
    fa = np.diff(fv, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
    assert np.all(np.abs(fa) <= (1 + tol) * A_MAX)
    # At rest at both ends: the first and last sample intervals move at most a/2 dt^2.
    assert np.all(np.abs(tp.positions[1] - tp.positions[0]) <= 0.5 * A_MAX * dt[0] ** 2 * 1.05)
    assert np.all(np.abs(tp.positions[-1] - tp.positions[-2]) <= 0.5 * A_MAX * dt[-1] ** 2 * 1.05)
    # No trajectory is faster than the slowest joint's total travel at full speed.
    travel = np.sum(np.abs(np.diff(P, axis=0)), axis=0)
    assert tp.duration_s >= np.max(travel / V_MAX) * (1 - 1e-6)


def _rest_to_rest_minimum(d: float, v: float, a: float) -> float:
    return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)


@pytest.mark.parametrize("delta", [
    np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),  # J1 cruises at its speed limit
    np.array([0.2, -0.1, 0.8, 0.3, -1.2, 0.5, 2.0]),  # mixed joints
    np.array([0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0]),  # short: never reaches v_max
])
def test_straight_line_timing_is_near_the_analytic_minimum(delta: np.ndarray) -> None:
    P = np.stack([WAM.q_home, WAM.q_home + delta])
    tp = time_parameterize(P, V_MAX, A_MAX)
    assert tp.method == "toppra"
    _check_timing(tp, P)
    # Along a straight line the joints move in proportion: the slowest joint's rest-to-rest
    # bang-bang time is the true minimum, and TOPP-RA should come within a few percent of it.
    t_min = max(_rest_to_rest_minimum(abs(d), v, a)
                for d, v, a in zip(delta, V_MAX, A_MAX) if d != 0)
    assert t_min * (1 - 1e-3) <= tp.duration_s <= 1.05 * t_min
    R = resample(P, 1e-3)
    dev = max(np.min(np.linalg.norm(R - q, axis=1)) for q in tp.positions)
    assert dev < 1e-3  # a straight line stays straight


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_multi_segment_timing_respects_limits_and_follows_the_polyline(seed: int) -> None:
    rng = np.random.default_rng(seed)
    P = _random_path(rng, 3 + seed, scale=0.4)
    tp = time_parameterize(P, V_MAX, A_MAX)
    assert tp.method == "toppra"
    _check_timing(tp, P)
    R = resample(P, 1e-3)
    dev = max(np.min(np.linalg.norm(R - q, axis=1)) for q in tp.positions)
    assert dev < 0.01  # the spline rounds the corners by a few mrad only


def test_dense_planner_like_path_is_timed_quickly() -> None:
    rng = np.random.default_rng(7)
    P = resample(_random_path(rng, 5, scale=0.3), 0.05)
    tp = time_parameterize(P, V_MAX, A_MAX)
    _check_timing(tp, P)


def test_single_point_and_zero_length_paths_give_one_point_at_rest() -> None:
    for P in (WAM.q_home[None], np.stack([WAM.q_home, WAM.q_home, WAM.q_home])):
        tp = time_parameterize(P, V_MAX, A_MAX)
        assert tp.times_s.tolist() == [0.0] and tp.duration_s == 0.0
        assert np.array_equal(tp.positions, WAM.q_home[None])
        assert np.all(tp.velocities == 0) and np.all(tp.accelerations == 0)


def test_fallback_when_toppra_fails_is_logged_and_stops_at_every_vertex(
        monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(path_mod, "_toppra", broken)
    rng = np.random.default_rng(4)
    P = _random_path(rng, 4, scale=0.4)
    with caplog.at_level(logging.WARNING, logger="pregrasp_planner.trajectory"):
        tp = time_parameterize(P, V_MAX, A_MAX)
    assert tp.method == "trapezoidal"
    assert any("falling back" in r.getMessage() and "solver exploded" in r.getMessage()
               for r in caplog.records)
    _check_timing(tp, P, tol=1e-9)
    for v in P:  # passes through every vertex exactly, at rest
        i = np.flatnonzero(np.all(tp.positions == v, axis=1))
        assert len(i) == 1 and np.all(tp.velocities[i[0]] == 0)
    R = resample(P, 1e-3)
    assert max(np.min(np.linalg.norm(R - q, axis=1)) for q in tp.positions) < 1e-3


def test_timing_rejects_malformed_input() -> None:
    P = np.stack([WAM.q_home, WAM.q_home + 0.1])
    for args in ((np.full((2, 7), math.nan), V_MAX, A_MAX), (P, np.zeros(7), A_MAX),
                 (P, V_MAX, -A_MAX), (P, V_MAX[:6], A_MAX), (np.zeros((0, 7)), V_MAX, A_MAX)):
        with pytest.raises(PlanningError) as err:
            time_parameterize(*args)
        assert err.value.code == ErrorCode.INVALID_TRAJECTORY and err.value.stage == "timing"


def test_a_path_along_a_joint_limit_is_timed_within_it() -> None:
    # J6 runs along its upper limit for three waypoints while J1 and J5 move: the spline
    # through them bulges past the limit (a transport did this in a soak run: the simulator
    # rejected J6 = 1.6006 rad); with the limits given, no sample leaves them.
    lo, hi = np.asarray(WAM.q_lower), np.asarray(WAM.q_upper)
    rng = np.random.default_rng(0)
    P = np.repeat(np.asarray(WAM.q_home, dtype=float)[None], 5, axis=0)
    P[:, 5] = [hi[5] - 0.4, hi[5], hi[5], hi[5], hi[5] - 0.4]
    P[:, 0] += 0.25 * np.arange(5) + rng.uniform(-0.1, 0.1, 5)
    P[:, 4] += rng.uniform(-0.3, 0.3, 5)
    free = time_parameterize(P, V_MAX, A_MAX)
    assert free.positions[:, 5].max() > hi[5] + 1e-3  # the overshoot this test is about
    tp = time_parameterize(P, V_MAX, A_MAX, q_lower=lo, q_upper=hi)
    assert np.all(tp.positions >= lo) and np.all(tp.positions <= hi)
    R = resample(P, 1e-3)  # still follows the path, within the timing limits
    assert max(np.min(np.linalg.norm(R - q, axis=1)) for q in tp.positions) < 0.01
    _check_timing(tp, P)
    with pytest.raises(PlanningError, match="q_upper must be 7 numbers"):
        time_parameterize(P, V_MAX, A_MAX, q_upper=hi[:3])
