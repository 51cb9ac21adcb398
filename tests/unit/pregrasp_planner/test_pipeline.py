"""The whole fetch plan (pregrasp_planner.task.pipeline.plan_fetch), checked with the independent
path validators (the referee's whole-plan check, pregrasp_referee.fetch_plan)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.task import PipelineConfig, direct_configurations, pipeline, plan_fetch
from pregrasp_planner.planners.rotation.config import RotationConfig
from pregrasp_planner.selection.transition import select_transition
from pregrasp_referee.fetch_plan import validate_fetch_plan
from wam_description.models import load_wam
from wam_description.scene import load_scene

SCENE, OBJECT = "kettle_counter", "kettle"


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return PlanningContext.from_scene(SCENE)


@pytest.fixture(scope="module")
def referee():
    """validate_fetch_plan(plan) on the scene loaded by the referee itself, not the context's."""
    scene = load_scene(SCENE)
    wam = load_wam(scene.robot_base_pose)
    return lambda plan: validate_fetch_plan(wam, scene, plan)


@pytest.fixture(scope="module")
def pregrasp(ctx):
    return plan_fetch(ctx, OBJECT, seed=3)


def test_pregrasp_plan_rotates_and_passes_the_validators(ctx, pregrasp, referee) -> None:
    plan = pregrasp
    assert plan.success, plan.failure
    assert [s.name for s in plan.stages] == ["selection", "approach", "rotation", "reach",
                                             "transport"]
    assert plan.rotation_used and not plan.rotation_fell_back
    assert plan.theta_target_rad == pytest.approx(plan.selection.theta_target_rad)
    assert abs(plan.theta_target_rad - plan.theta_initial_rad) > math.radians(5)
    assert referee(plan) == []
    # The reach ends in one of the selection's q_t(theta_t) (the goals it was given).
    q_grasp = plan.stage("reach").path[-1]
    assert np.min(np.max(np.abs(plan.selection.target_configurations - q_grasp), axis=1)) < 1e-6
    ev = plan.transport_evaluation
    assert ev is not None and ev.cost > 0 and ev.min_payload_n > 0
    assert plan.planning_time_s >= plan.time_of("selection", "approach", "rotation", "reach",
                                                "transport")


def test_same_seed_same_plan(ctx, pregrasp) -> None:
    again = plan_fetch(ctx, OBJECT, seed=3)
    assert again.success
    for a, b in zip(pregrasp.stages, again.stages):
        assert a.name == b.name and np.array_equal(a.path, b.path)


def test_rotation_failure_falls_back_to_a_direct_grasp_at_theta_i(ctx, referee) -> None:
    # One expansion cannot turn the kettle from the scene's 60 deg to its target: the rotation
    # fails, as in the paper's fallback the reach goes to q_t(theta_i) of the same selection
    # (at 60 deg those goals are reachable; at 150 deg they are not and the reach widens, the
    # next test).
    config = PipelineConfig(rotation=RotationConfig(max_expansions=1))
    theta_i = ctx.scene.objects[OBJECT].theta_initial_rad
    plan = plan_fetch(ctx, OBJECT, config=config, seed=3, theta_initial_rad=theta_i)
    assert plan.rotation_fell_back and not plan.rotation_used and not plan.reach_widened
    assert plan.rotation_failure is not None and plan.rotation_failure.stage == "rotation"
    assert plan.theta_target_rad == plan.theta_initial_rad
    assert plan.stage("rotation") is None and plan.stage("approach") is None
    assert plan.success, plan.failure
    fallback_goals = direct_configurations(plan.selection.candidates, plan.theta_initial_rad)
    q_grasp = plan.stage("reach").path[-1]
    assert np.min(np.max(np.abs(fallback_goals - q_grasp), axis=1)) < 1e-6
    assert referee(plan) == []


def test_direct_plan_grasps_the_region_at_theta_i(ctx, referee) -> None:
    plan = plan_fetch(ctx, OBJECT, method="direct", seed=1)
    assert plan.success, plan.failure
    assert [s.name for s in plan.stages] == ["reach", "transport"]
    assert plan.selection is None and not plan.rotation_used
    assert referee(plan) == []


def test_failures_are_reported_with_their_stage(ctx) -> None:
    # The handle away from the robot: no grasp in the region is collision-free and
    # reachable, so the plan fails at the reach with a code and reason (not an exception).
    config = PipelineConfig(reach=dataclasses.replace(PipelineConfig().reach, time_limit_s=5.0))
    plan = plan_fetch(ctx, OBJECT, method="direct", theta_initial_rad=math.radians(300),
                      config=config)
    assert not plan.success and plan.failure is not None
    assert plan.failure.stage == "reach" and plan.failure.code in (
        ErrorCode.GOAL_IN_COLLISION, ErrorCode.GOAL_UNREACHABLE, ErrorCode.TIMEOUT)


def test_a_start_in_collision_is_refused_before_anything_is_planned(ctx) -> None:
    """The start check (task.start_check): the plan names the colliding pair at stage
    'start' and holds no stage, not even the selection (issue 15: fail fast)."""
    from pregrasp_planner.collision.checker import CollisionChecker
    checker = CollisionChecker(ctx.wam, load_scene(SCENE), "open")
    rng = np.random.default_rng(4)
    q = next(q for q in rng.uniform(ctx.wam.q_lower, ctx.wam.q_upper, (500, 7))
             if not checker.is_valid(q) and "furniture/" in " ".join(
                 checker.first_collision(q) or ()))
    for method in ("pregrasp", "direct"):
        plan = plan_fetch(ctx, OBJECT, method=method, q_start=q)
        assert not plan.success and plan.stages == ()
        assert (plan.failure.stage, plan.failure.code) == ("start", ErrorCode.START_IN_COLLISION)
        assert "furniture/" in plan.failure.reason and "robot/" in plan.failure.reason
    outside = np.array(ctx.wam.q_home, dtype=float)
    outside[3] = ctx.wam.q_upper[3] + 0.1
    plan = plan_fetch(ctx, OBJECT, q_start=outside)
    assert (plan.failure.stage, plan.failure.code) == ("start", ErrorCode.START_OUT_OF_LIMITS)
    assert "wam_j4" in plan.failure.reason


@pytest.mark.parametrize("kwargs, code", [
    (dict(method="sideways"), ErrorCode.INVALID_GOAL),
    (dict(destination="attic"), ErrorCode.UNKNOWN_DESTINATION),
])
def test_bad_arguments_raise_typed_errors(ctx, kwargs, code) -> None:
    with pytest.raises(PlanningError) as info:
        plan_fetch(ctx, OBJECT, **kwargs)
    assert info.value.code == code
    with pytest.raises(PlanningError) as info:
        plan_fetch(ctx, "teapot")
    assert info.value.code == ErrorCode.UNKNOWN_OBJECT and "kettle" in str(info.value)


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, "10"])
def test_bad_target_reach_time_limit(limit) -> None:
    with pytest.raises(PlanningError) as info:
        PipelineConfig(target_reach_time_limit_s=limit)
    assert info.value.code == ErrorCode.INVALID_GOAL and "target_reach_time_limit_s" in str(info.value)


def test_a_reach_to_q_t_that_fails_is_retried_to_the_whole_grasp_region(ctx, referee,
                                                                        monkeypatch) -> None:
    # Presented at 150 deg the kettle is rotated with one expansion only, which fails:
    # fallback to q_t(theta_i), and no path to those few grid-grasp goals is found in the
    # target reach's time; the direct baseline's region goals at theta_i are reachable, so the
    # plan must not do worse than the baseline.
    reach = dataclasses.replace(PipelineConfig().reach, time_limit_s=30.0)
    config = PipelineConfig(reach=reach, target_reach_time_limit_s=4.0,
                            rotation=RotationConfig(max_expansions=1))
    theta_i = math.radians(150)
    # Every reach the plan asks for, with the limit it was given and how it ended. (This was a
    # bound on the plan's wall time outside its returned stages, which a busy machine broke.)
    reaches: list[tuple[bool, float, str]] = []
    real_plan_reach = pipeline.plan_reach

    def recording_plan_reach(*args, **kwargs):
        entry = [kwargs["goals"] is None, kwargs["config"].time_limit_s, "ok"]
        try:
            return real_plan_reach(*args, **kwargs)
        except PlanningError as err:
            entry[2] = err.code.name
            raise
        finally:
            reaches.append(tuple(entry))

    monkeypatch.setattr(pipeline, "plan_reach", recording_plan_reach)
    selection = select_transition(ctx, OBJECT, theta_i, config.selection)
    plan = plan_fetch(ctx, OBJECT, theta_initial_rad=theta_i, seed=0, config=config)
    assert plan.rotation_fell_back and plan.reach_widened
    assert plan.success, plan.failure
    assert plan.selection.theta_target_rad == selection.theta_target_rad
    # The first reach went to q_t with the shorter limit and failed on it; the retry went to
    # the whole grasp region with the reach's own limit (no approach: the rotation failed).
    assert [(region, limit) for region, limit, _ in reaches] == [(False, 4.0), (True, 30.0)]
    assert reaches[0][2] != "ok" and reaches[1][2] == "ok", reaches
    q_grasp = plan.stage("reach").path[-1]
    q_t = direct_configurations(plan.selection.candidates, theta_i)
    assert np.min(np.max(np.abs(q_t - q_grasp), axis=1)) > 1e-6  # not one of q_t
    assert referee(plan) == []
