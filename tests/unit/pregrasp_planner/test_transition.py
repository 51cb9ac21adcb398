"""Transition selection (paper Section IV) against independent recomputation."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.selection.transition import SelectionConfig, grasp_poses, select_transition
from wam_description.scene import load_scene


@pytest.fixture(scope="module")
def kettle() -> tuple[PlanningContext, object]:
    ctx = PlanningContext.from_scene("kettle_counter")
    theta_i = ctx.scene.objects["kettle"].theta_initial_rad
    return ctx, select_transition(ctx, "kettle", theta_i)


def _paper_cost(model: pin.Model, tau_max: np.ndarray, q: np.ndarray) -> float:
    """Eqs. 1-3 written out again: c = 1 / min_j |tau_max_j / (J^T [0,0,-1])_j|."""
    data = model.createData()
    fid = model.getFrameId("bh_grasp")
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    tau_hat = J[:3].T @ np.array([0.0, 0.0, -1.0])
    with np.errstate(divide="ignore"):
        p = np.min(np.where(np.abs(tau_hat) > 1e-12, np.abs(tau_max / tau_hat), np.inf))
    return 1.0 / p


def test_scores_follow_equation_4_and_theta_t_is_the_argmin(kettle) -> None:
    ctx, result = kettle
    feasible = [c for c in result.candidates if c.num_configurations > 0]
    assert len(result.candidates) == 36 and len(feasible) >= 5
    for c in feasible:
        expected = np.percentile(c.costs, 10.0) / len(c.costs)
        assert c.score == pytest.approx(expected, rel=1e-12)
    assert result.theta_target_rad == min(feasible, key=lambda c: c.score).theta_rad
    best = result.target
    assert np.all(result.target_costs <= best.percentile_cost)
    assert len(result.target_costs) == np.count_nonzero(best.costs <= best.percentile_cost)
    for c in result.candidates:
        assert (c.num_configurations == 0) == bool(c.infeasible_reason)


def test_target_configurations_are_real_grasps(kettle) -> None:
    ctx, result = kettle
    wam = ctx.wam
    scene = load_scene("kettle_counter")
    checker = CollisionChecker(wam, scene)  # a fresh one: no state shared with the planner
    obj = scene.objects["kettle"]
    checker.set_object_pose("kettle", obj.T_world_object(result.theta_target_rad))
    targets = grasp_poses(ctx, "kettle", result.theta_target_rad, 3)
    data = wam.model.createData()
    fid = wam.model.getFrameId("bh_grasp")
    for q, cost in zip(result.target_configurations, result.target_costs):
        assert np.all(q >= wam.q_lower - 1e-9) and np.all(q <= wam.q_upper + 1e-9)
        pin.framesForwardKinematics(wam.model, data, q)
        T = data.oMf[fid].homogeneous
        err = min(np.linalg.norm(T[:3, 3] - G[:3, 3]) +
                  np.linalg.norm(pin.log3(G[:3, :3].T @ T[:3, :3])) for G in targets)
        assert err < 1e-6
        assert checker.is_valid(q)  # the open hand clear of the kettle too (a reach goal)
        assert cost == pytest.approx(_paper_cost(wam.model, wam.tau_peak_nm, q), rel=1e-9)


def test_direct_mode_evaluates_only_theta_i_and_matches_the_pregrasp_candidate() -> None:
    ctx = PlanningContext.from_scene("skillet_counter")
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    direct = select_transition(ctx, "skillet", theta_i, SelectionConfig(method="direct"))
    full = select_transition(ctx, "skillet", theta_i)
    assert len(direct.candidates) == 1 and direct.theta_target_rad == theta_i
    same = full.candidates[0]
    assert same.theta_rad == theta_i
    np.testing.assert_array_equal(same.configurations, direct.candidates[0].configurations)


def test_selection_is_deterministic(kettle) -> None:
    ctx, result = kettle
    again = select_transition(ctx, "kettle", result.theta_initial_rad)
    assert again.theta_target_rad == result.theta_target_rad
    np.testing.assert_array_equal(again.target_configurations, result.target_configurations)


def test_pregrasp_beats_or_equals_the_presented_orientation(kettle) -> None:
    _, result = kettle
    presented = result.candidates[0]
    assert result.target.score <= presented.score


def _moved(scene, name: str, pivot_xy) -> object:
    obj = dataclasses.replace(scene.objects[name], pivot_xy_world=np.asarray(pivot_xy, float))
    return dataclasses.replace(scene, objects={**scene.objects, name: obj})


def test_unreachable_object_fails_with_no_ik_and_a_reason_per_theta() -> None:
    scene = load_scene("kettle_counter")
    table = scene.box(scene.objects["kettle"].support)
    # The far end of the table, > 1.1 m from the shoulder: no grasp is reachable.
    far = table.T_world_box[:2, 3] + np.array([0.35, 0.55])
    ctx = PlanningContext.from_scene(_moved(scene, "kettle", far))
    with pytest.raises(PlanningError) as err:
        select_transition(ctx, "kettle", 0.0)
    assert err.value.code == ErrorCode.NO_IK_SOLUTION
    assert err.value.stage == "selection"
    assert len(err.value.details) == 36
    assert all("no IK solution" in d or "collides" in d for d in err.value.details)


def test_bad_inputs_are_typed_errors(kettle) -> None:
    ctx, _ = kettle
    with pytest.raises(PlanningError) as err:
        select_transition(ctx, "teapot", 0.0)
    assert err.value.code == ErrorCode.UNKNOWN_OBJECT and "kettle" in err.value.reason
    with pytest.raises(PlanningError) as err:
        select_transition(ctx, "kettle", math.nan)
    assert err.value.code == ErrorCode.INVALID_GOAL
    for bad in (dict(theta_step_deg=0.0), dict(percentile=0.0), dict(percentile=101.0),
                dict(grasps_per_region=0), dict(method="sideways"),
                dict(theta_step_deg=math.inf)):
        with pytest.raises(PlanningError) as err:
            SelectionConfig(**bad)
        assert err.value.code == ErrorCode.INVALID_GOAL


def test_cancel_stops_between_orientations(kettle) -> None:
    ctx, _ = kettle
    calls = []
    with pytest.raises(PlanningError) as err:
        select_transition(ctx, "kettle", 0.0, should_stop=lambda: len(calls) > 2,
                          progress=lambda f, s: calls.append(f))
    assert err.value.code == ErrorCode.CANCELED and len(calls) == 3
