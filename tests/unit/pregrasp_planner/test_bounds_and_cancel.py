"""Issue 14: every count or step that sizes planning work is bounded (refused with INVALID_GOAL
naming the field, the value and the valid range, before any work), and a cancel ends every
planner within 0.5 s, also inside its long loops (goal filtering and sampling, IK over many
poses, the caging-set computation, the rotation search, the transport's goal preparation).

The cancel tests give each planner an input large enough to run for well over 5 s without the
inner checks and a ``should_stop`` that turns True 0.3 s after the call starts.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np
import pytest

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.planners.reach.config import MAX_GOAL_CONFIGURATIONS, ReachConfig
from pregrasp_planner.planners.reach.goals import checked_goal_array
from pregrasp_planner.planners.reach.planner import plan_reach
from pregrasp_planner.planners.rotation.caging import compute_caging_set
from pregrasp_planner.planners.rotation.config import (MAX_CAGING_CANDIDATES, CagingConfig,
                                                      RotationConfig)
from pregrasp_planner.planners.rotation.planner import plan_caging_rotation
from pregrasp_planner.planners.transport.config import TransportConfig
from pregrasp_planner.planners.transport.planner import plan_transport
from pregrasp_planner.polling import StopPoll
from pregrasp_planner.selection.transition import SelectionConfig, select_transition

SCENE, OBJECT = "kettle_counter", "kettle"
FLAG_AFTER_S = 0.3  # the cancel arrives this long after the call starts [s]
CANCEL_WITHIN_S = 0.5  # issue 14's bound on the time from the cancel to the planner's return


# (config class, field, the extreme valid value, the first invalid value past it)
BOUNDS = [
    (SelectionConfig, "theta_step_deg", 0.1, 0.0999),
    (SelectionConfig, "grasps_per_region", 1000, 1001),
    (SelectionConfig, "ik_free_step_rad", 0.01, 0.0099),
    (ReachConfig, "max_goals", MAX_GOAL_CONFIGURATIONS, MAX_GOAL_CONFIGURATIONS + 1),
    (ReachConfig, "region_goal_samples", 100_000, 100_001),
    (ReachConfig, "validity_resolution", 1e-5, 9.9e-6),
    (ReachConfig, "verify_step_rad", 1e-4, 9.9e-5),
    (ReachConfig, "output_step_rad", 1e-3, 9.9e-4),
    (ReachConfig, "ik_free_step_rad", 0.01, 0.0099),
    (ReachConfig, "time_limit_s", 1e6, 1.000001e6),
    (ReachConfig, "shoulder_crossing_samples", 10_000, 10_001),
    (RotationConfig, "max_expansions", 1_000_000, 1_000_001),
    (RotationConfig, "theta_samples", 20, 21),
    (RotationConfig, "ik_free_step_rad", 0.01, 0.0099),
    (RotationConfig, "verify_step_rad", 1e-4, 9.9e-5),
    (TransportConfig, "goal_samples", 100_000, 100_001),
    (TransportConfig, "max_goals", 100_000, 100_001),
    (TransportConfig, "ik_free_step_rad", 0.01, 0.0099),
    (TransportConfig, "lift_step_m", 1e-4, 9.9e-5),
    (TransportConfig, "check_step_rad", 1e-4, 9.9e-5),
    (TransportConfig, "edge_check_rad", 1e-4, 9.9e-5),
    (TransportConfig, "shortcut_iterations", 100_000, 100_001),
    (TransportConfig, "time_limit_s", 1e6, 1.000001e6),
    (CagingConfig, "sweep_step_deg", 0.01, 0.0099),
    (CagingConfig, "pivot_perturbations_deg", tuple(range(1, 11)), tuple(range(1, 12))),
    (CagingConfig, "bar_step_m", 0.001, 0.00099),
    (CagingConfig, "roll_step_deg", 1.0, 0.9),
    (CagingConfig, "standoffs_m", tuple(0.01 + 0.001 * i for i in range(10)),
     tuple(0.01 + 0.001 * i for i in range(11))),
]


@pytest.mark.parametrize("cls, name, ok, bad", BOUNDS,
                         ids=[f"{c.__name__}.{n}" for c, n, _, _ in BOUNDS])
def test_the_extreme_valid_value_is_accepted_and_the_next_refused(cls, name, ok, bad):
    assert getattr(cls(**{name: ok}), name) == ok
    with pytest.raises(PlanningError) as err:
        cls(**{name: bad})
    assert err.value.code == ErrorCode.INVALID_GOAL
    assert name in err.value.reason and repr(bad) in err.value.reason
    assert "[" in err.value.reason or "(" in err.value.reason  # the valid range is named


def test_the_caging_candidate_bound_is_checked_before_any_work(ctx):
    # 1 mm along the kettle's bar (39 positions) x 360 rolls x 4 standoffs x 2 sides = 112 320.
    config = CagingConfig(bar_step_m=0.001, roll_step_deg=1.0)
    t0 = time.monotonic()
    with pytest.raises(PlanningError) as err:
        compute_caging_set(ctx.wam, ctx.scene.objects[OBJECT], config)
    assert time.monotonic() - t0 < 1.0
    assert err.value.code == ErrorCode.INVALID_GOAL
    assert str(MAX_CAGING_CANDIDATES) in err.value.reason


def test_theta_step_of_the_issue_is_refused_before_any_work():
    t0 = time.monotonic()
    with pytest.raises(PlanningError) as err:
        SelectionConfig(theta_step_deg=1e-9)
    assert time.monotonic() - t0 < 0.1
    assert err.value.code == ErrorCode.INVALID_GOAL
    assert "theta_step_deg" in err.value.reason and "1e-09" in err.value.reason \
        and "[0.1, 360]" in err.value.reason


def test_goal_configuration_count_is_bounded():
    q = np.zeros(7)
    assert len(checked_goal_array(np.tile(q, (MAX_GOAL_CONFIGURATIONS, 1)))) \
        == MAX_GOAL_CONFIGURATIONS
    with pytest.raises(PlanningError) as err:
        checked_goal_array(np.tile(q, (MAX_GOAL_CONFIGURATIONS + 1, 1)))
    assert err.value.code == ErrorCode.INVALID_GOAL
    assert str(MAX_GOAL_CONFIGURATIONS + 1) in err.value.reason \
        and str(MAX_GOAL_CONFIGURATIONS) in err.value.reason


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return PlanningContext.from_scene(SCENE)


def test_plan_reach_refuses_too_many_goals_before_any_work(ctx):
    goals = np.tile(ctx.wam.q_home, (MAX_GOAL_CONFIGURATIONS + 1, 1))
    checks = ctx.checker.checks
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, goals=goals, object_name=OBJECT, object_theta_rad=0.0)
    assert err.value.code == ErrorCode.INVALID_GOAL and "goals" in err.value.reason
    assert ctx.checker.checks == checks  # not one collision check


def _cancel_latency_s(call: Callable[[Callable[[], bool]], object]) -> float:
    """Seconds from the cancel (FLAG_AFTER_S into the call) to the call's PlanningCanceled."""
    t0 = time.monotonic()
    with pytest.raises(PlanningCanceled) as err:
        call(lambda: time.monotonic() - t0 >= FLAG_AFTER_S)
    assert err.value.code == ErrorCode.CANCELED
    return time.monotonic() - (t0 + FLAG_AFTER_S)


def test_selection_with_1000_grasps_per_region_cancels_promptly(ctx):
    config = SelectionConfig(grasps_per_region=1000)
    latency = _cancel_latency_s(lambda stop: select_transition(
        ctx, OBJECT, 0.0, config, destination="", should_stop=stop))
    assert latency < CANCEL_WITHIN_S


def test_selection_cancels_inside_one_orientation(ctx):
    # The presented orientation is feasible: 2000 grasps, ~28 000 IK solutions, ~5 s.
    config = SelectionConfig(grasps_per_region=1000, theta_step_deg=360.0)
    theta_i = ctx.scene.objects[OBJECT].theta_initial_rad
    latency = _cancel_latency_s(lambda stop: select_transition(ctx, OBJECT, theta_i, config,
                                                               should_stop=stop))
    assert latency < CANCEL_WITHIN_S


def _colliding_configuration(ctx) -> np.ndarray:
    rng = np.random.default_rng(0)
    while True:
        q = rng.uniform(ctx.wam.q_lower, ctx.wam.q_upper)
        if not ctx.checker.is_valid(q):
            return q


def test_reach_with_100000_colliding_goals_cancels_promptly(ctx):
    goals = np.tile(_colliding_configuration(ctx), (MAX_GOAL_CONFIGURATIONS, 1))
    latency = _cancel_latency_s(lambda stop: plan_reach(
        ctx, ctx.wam.q_home, goals=goals, object_name=OBJECT, object_theta_rad=0.0,
        should_stop=stop))
    assert latency < CANCEL_WITHIN_S


def test_region_goal_sampling_cancels_promptly(ctx):
    # 20 000 poses: the sampling must still be running when the cancel comes. 2000 took
    # 0.31-0.34 s against the cancel at FLAG_AFTER_S = 0.3 s, and a fresh-clone run once
    # finished them first (GOAL_UNREACHABLE, not CANCELED); 20 000 take ~3.6 s.
    config = ReachConfig(region_goal_samples=20_000, time_limit_s=600.0)
    latency = _cancel_latency_s(lambda stop: plan_reach(
        ctx, ctx.wam.q_home, object_name=OBJECT, object_theta_rad=0.0, to_grasp_region=True,
        config=config, should_stop=stop))
    assert latency < CANCEL_WITHIN_S


def test_region_goal_sampling_counts_against_the_time_limit(ctx):
    # The largest valid budget (IK over 100 000 poses takes tens of seconds on any machine we
    # know) against a 0.5 s limit: only the limit can end it. 2000 poses were once used here
    # and a faster CI machine finished them inside the limit (GOAL_UNREACHABLE, not TIMEOUT).
    config = ReachConfig(region_goal_samples=100_000, time_limit_s=0.5)
    t0 = time.monotonic()
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, object_name=OBJECT, object_theta_rad=0.0,
                   to_grasp_region=True, config=config)
    assert err.value.code == ErrorCode.TIMEOUT
    assert time.monotonic() - t0 < config.time_limit_s + CANCEL_WITHIN_S


def test_caging_set_computation_cancels_promptly(ctx):
    # 2 mm along the bar x 3 deg of roll: 20 x 120 x 4 x 2 = 19 200 candidates (tens of
    # seconds), never cached (a cancel stores nothing).
    config = CagingConfig(bar_step_m=0.002, roll_step_deg=3.0)
    obj = ctx.scene.objects[OBJECT]
    latency = _cancel_latency_s(lambda stop: compute_caging_set(
        ctx.wam, obj, config, StopPoll("rotation", stop)))
    assert latency < CANCEL_WITHIN_S


def test_rotation_cancels_during_its_caging_set_computation(ctx):
    config = RotationConfig(caging=CagingConfig(bar_step_m=0.002, roll_step_deg=4.0))
    theta_i = ctx.scene.objects[OBJECT].theta_initial_rad
    latency = _cancel_latency_s(lambda stop: plan_caging_rotation(
        ctx, OBJECT, theta_i, theta_i + 1.0, config=config, should_stop=stop))
    assert latency < CANCEL_WITHIN_S


def test_transport_goal_preparation_cancels_promptly(ctx):
    obj = ctx.scene.objects[OBJECT]
    sel = select_transition(ctx, OBJECT, obj.theta_initial_rad)
    config = TransportConfig(goal_samples=100_000, max_goals=100_000, time_limit_s=600.0)
    latency = _cancel_latency_s(lambda stop: plan_transport(
        ctx, sel.target_configurations[0], OBJECT, sel.theta_target_rad, config=config,
        should_stop=stop))
    assert latency < CANCEL_WITHIN_S
