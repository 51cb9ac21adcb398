"""Reach planner (Section III-B): multi-goal RRTConnect to the selected q_t or to a grasp region.

Paths are checked by the independent validators of ``pregrasp_referee.path_validators``
(pinocchio + coal, no planner code) and, densely, by a fresh ``CollisionChecker`` that shares no
state with the planner's context.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_referee.path_validators import check_collision_free, check_continuity, check_limits
from pregrasp_planner.planners import ompl_adapter as op
from pregrasp_planner.planners.reach import planner as reach_mod
from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.trajectory import resample
from pregrasp_planner.planners.reach.config import ReachConfig
from pregrasp_planner.planners.reach.planner import plan_reach
from pregrasp_planner.selection.transition import select_transition
from wam_description.scene import load_scene

SCENE, OBJECT = "kettle_counter", "kettle"
FAST = ReachConfig(time_limit_s=10.0)
#: Region mode spends its budget on goals first: the 60 sampled grasp poses give hundreds of
#: IK solutions, each collision-checked with the open and the closed hand. That took 13-15 s
#: of CPU (21 s wall at load 6) while each closed-hand check built its own geometry, and FAST's
#: 10 s left RRTConnect nothing; now 0.15-0.2 s. The limit stays at twice the paper's 60 s, as
#: these tests share the machine with the graph tests.
REGION = ReachConfig(time_limit_s=120.0)


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return PlanningContext.from_scene(SCENE)


@pytest.fixture(scope="module")
def selection(ctx):
    return select_transition(ctx, OBJECT, ctx.scene.objects[OBJECT].theta_initial_rad)


@pytest.fixture(scope="module")
def reach(ctx, selection):
    return plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations,
                      object_name=OBJECT, object_theta_rad=selection.theta_target_rad,
                      config=FAST, seed=0)


def _on_homes_side(ctx, goals: np.ndarray) -> np.ndarray:
    """The goals whose J2 has home's sign. The IK lists most grasps twice, (q1, q2, q3) and
    (q1 +- pi, -q2, q3 +- pi) being one arm pose; going from one copy to the other passes J2
    through 0 (the upper arm straight forward, over the table), which RRTConnect rarely finds
    within FAST's 10 s. Tests of the planner's bookkeeping take the copies home is beside."""
    return goals[np.sign(goals[:, 1]) == np.sign(ctx.wam.q_home[1])]


def _fresh_checker_violations(ctx, path: np.ndarray, theta: float) -> list[int]:
    scene = load_scene(SCENE)
    checker = CollisionChecker(ctx.wam, scene, "open")
    checker.set_object_pose(OBJECT, scene.objects[OBJECT].T_world_object(theta))
    dense = resample(path, 0.01)
    # The whole object is an obstacle, the hand included (issue 13.1).
    return [k for k, q in enumerate(dense) if not checker.is_valid(q)]


def _independent_violations(ctx, path: np.ndarray, theta: float) -> list[str]:
    scene = load_scene(SCENE)
    return (check_limits(path, ctx.wam) + check_continuity(path, 0.05, ctx.wam.arm_joint_names)
            + check_collision_free(path, ctx.wam, scene, preshape="open", object_name=OBJECT,
                                   object_thetas=theta, resolution_rad=0.01))


def _random_configurations(ctx, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(ctx.wam.q_lower, ctx.wam.q_upper, (n, 7))


def _colliding(ctx, theta: float, n: int, seed: int, shape: str = "") -> np.ndarray:
    """n in-limit configurations in collision (with ``shape`` in the colliding pair)."""
    scene = load_scene(SCENE)
    checker = CollisionChecker(ctx.wam, scene, "open")
    checker.set_object_pose(OBJECT, scene.objects[OBJECT].T_world_object(theta))
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < n:
        for q in _random_configurations(ctx, rng, 200):
            if not checker.is_valid(q):
                pair = checker.first_collision(q)
                if pair and shape in " ".join(pair):
                    found.append(q)
                    if len(found) == n:
                        break
    return np.array(found)


# ----------------------------------------------------------------------------- success

def test_reaches_one_of_the_given_goals_exactly(ctx, selection, reach) -> None:
    goals = selection.target_configurations
    assert 0 <= reach.goal_index < len(goals)
    assert np.array_equal(reach.path[-1], goals[reach.goal_index])
    assert np.array_equal(reach.q_goal, goals[reach.goal_index])
    assert np.array_equal(reach.path[0], ctx.wam.q_home)
    assert reach.path.shape[1] == 7 and len(reach.path) >= 2
    assert np.all(reach.path >= ctx.wam.q_lower) and np.all(reach.path <= ctx.wam.q_upper)
    assert reach.planning_time_s < FAST.time_limit_s
    # In this scene the shoulder cannot cross J2 = 0 (test_reach_shoulder): the copies of the
    # grasps across it are left out, the others all go to the planner.
    across = len(goals) - len(_on_homes_side(ctx, goals))
    assert across > 0
    assert reach.counts["goals_across_shoulder"] == across
    assert reach.counts["goals"] == len(goals) - across
    assert np.sign(reach.q_goal[1]) == np.sign(ctx.wam.q_home[1])


def test_path_is_collision_free_by_independent_checks(ctx, selection, reach) -> None:
    theta = selection.theta_target_rad
    assert _independent_violations(ctx, reach.path, theta) == []
    assert _fresh_checker_violations(ctx, reach.path, theta) == []


def test_same_seed_same_path(ctx, selection, reach) -> None:
    again = plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations,
                       object_name=OBJECT, object_theta_rad=selection.theta_target_rad,
                       config=FAST, seed=0)
    assert np.array_equal(again.path, reach.path) and again.goal_index == reach.goal_index


def test_checker_state_is_restored(ctx, selection) -> None:
    ctx.checker.set_hand_preshape("cage")
    try:
        goal = _on_homes_side(ctx, selection.target_configurations)[:1]
        result = plan_reach(ctx, ctx.wam.q_home, goals=goal, object_name=OBJECT,
                            object_theta_rad=selection.theta_target_rad, config=FAST, seed=3)
        assert result.goal_index == 0 and ctx.checker.hand_preshape == "cage"
    finally:
        ctx.checker.set_hand_preshape("open")


def test_region_mode_reaches_a_grasp_in_a_grasp_region(ctx, selection) -> None:
    theta = selection.theta_target_rad
    result = plan_reach(ctx, ctx.wam.q_home, to_grasp_region=True, object_name=OBJECT,
                        object_theta_rad=theta, config=REGION, seed=2)
    assert result.goal_index == -1
    assert np.array_equal(result.path[0], ctx.wam.q_home)
    assert np.array_equal(result.path[-1], result.q_goal)
    model = ctx.wam.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, result.q_goal)
    T_world_grasp = data.oMf[model.getFrameId("bh_grasp")].homogeneous
    obj = ctx.scene.objects[OBJECT]
    T_object_grasp = np.linalg.inv(obj.T_world_object(theta)) @ T_world_grasp
    assert any(region.contains(T_object_grasp, tol=1e-6) for region in obj.grasp_regions)
    assert _independent_violations(ctx, result.path, theta) == []
    assert _fresh_checker_violations(ctx, result.path, theta) == []


def _grasp_on_object(ctx, q: np.ndarray, theta: float) -> np.ndarray:
    """The hand's pose on the object (4x4) at q, by pinocchio FK (not the planner's)."""
    model = ctx.wam.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    T_world_grasp = data.oMf[model.getFrameId("bh_grasp")].homogeneous
    return np.linalg.inv(ctx.scene.objects[OBJECT].T_world_object(theta)) @ T_world_grasp


def test_a_reach_told_to_avoid_a_grasp_ends_at_another(ctx, selection) -> None:
    """The re-plan after the transport refused a grasp (task.sequence): with the same seed,
    the region reach ends elsewhere on the object, farther from the avoided grasp than the
    tolerance; goals that all repeat it are refused with a message saying so."""
    from pregrasp_planner.planners.reach.config import AVOID_GRASP_ANGLE_RAD, AVOID_GRASP_POSITION_M

    theta = selection.theta_target_rad
    first = plan_reach(ctx, ctx.wam.q_home, to_grasp_region=True, object_name=OBJECT,
                       object_theta_rad=theta, config=REGION, seed=2)
    again = plan_reach(ctx, ctx.wam.q_home, to_grasp_region=True, object_name=OBJECT,
                       object_theta_rad=theta, config=REGION, seed=2,
                       avoid_grasps_of=first.q_goal[None])
    assert again.counts["avoided_goals"] >= 1
    A, B = (_grasp_on_object(ctx, r.q_goal, theta) for r in (first, again))
    moved_m = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    turned = float(np.arccos(np.clip((np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0, -1, 1)))
    assert moved_m > AVOID_GRASP_POSITION_M or turned > AVOID_GRASP_ANGLE_RAD
    assert _independent_violations(ctx, again.path, theta) == []
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, goals=first.q_goal[None], object_name=OBJECT,
                   object_theta_rad=theta, config=REGION, avoid_grasps_of=first.q_goal[None])
    assert err.value.code == ErrorCode.GOAL_IN_COLLISION
    assert "told not to" in str(err.value)


def test_a_segment_that_grazes_an_obstacle_is_repaired_locally(ctx) -> None:
    # Two valid configurations whose straight connection passes through the world, as a
    # shortcut between two motion-check samples would: the repair re-plans just that segment.
    theta = ctx.scene.objects[OBJECT].theta_initial_rad  # the checker's world between queries

    def is_valid(q: np.ndarray) -> bool:
        return ctx.checker.is_valid(q)

    rng = np.random.default_rng(14)
    lo, hi = ctx.wam.q_lower, ctx.wam.q_upper
    while True:
        a = rng.uniform(lo, hi)
        if not is_valid(a):
            continue
        b = np.clip(a + rng.normal(0.0, 0.15, 7), lo, hi)
        if not is_valid(b):
            continue
        mid = [is_valid(q) for q in resample(np.stack([a, b]), 0.01)[1:-1]]
        if any(mid) and not all(mid):
            break
    counts: dict[str, int] = {}
    fixed = reach_mod._verify_and_repair(ctx, np.stack([a, b]), is_valid,
                                         ctx.checker.near_obstacle, FAST, 0,
                                         time.perf_counter() + 10.0, None, counts)
    assert counts["repairs"] >= 1 and len(fixed) > 2
    assert np.array_equal(fixed[0], a) and np.array_equal(fixed[-1], b)
    assert all(is_valid(q) for q in resample(fixed, 0.002))
    assert _fresh_checker_violations(ctx, fixed, theta) == []


def test_start_already_at_a_goal(ctx, selection) -> None:
    goals = selection.target_configurations
    result = plan_reach(ctx, goals[2], goals=goals, object_name=OBJECT,
                        object_theta_rad=selection.theta_target_rad, config=FAST)
    assert result.goal_index == 2 and np.array_equal(result.q_goal, goals[2])
    assert np.all(result.path == goals[2])


def test_progress_is_reported(ctx, selection) -> None:
    seen: list[tuple[float, str]] = []
    plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations, object_name=OBJECT,
               object_theta_rad=selection.theta_target_rad, config=FAST, seed=0,
               progress=lambda f, s: seen.append((f, s)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(seen) >= 3


# ----------------------------------------------------------------------------- failures

def test_start_in_collision_names_the_shapes(ctx, selection) -> None:
    q = _colliding(ctx, selection.theta_target_rad, 1, seed=5, shape="table_top")[0]
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, q, goals=selection.target_configurations, object_name=OBJECT,
                   object_theta_rad=selection.theta_target_rad, config=FAST)
    assert err.value.code == ErrorCode.START_IN_COLLISION and err.value.stage == "reach"
    assert "table_top" in err.value.reason and "robot/" in err.value.reason


def test_all_goals_in_collision(ctx, selection) -> None:
    goals = _colliding(ctx, selection.theta_target_rad, 3, seed=6)
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, goals=goals, object_name=OBJECT,
                   object_theta_rad=selection.theta_target_rad, config=FAST)
    assert err.value.code == ErrorCode.GOAL_IN_COLLISION
    assert len(err.value.details) == 3 and all("collision" in d for d in err.value.details)


def test_colliding_goals_are_skipped_and_indices_refer_to_the_callers_array(ctx, selection) -> None:
    bad = _colliding(ctx, selection.theta_target_rad, 2, seed=7)
    good = _on_homes_side(ctx, selection.target_configurations)[:3]
    assert len(good) >= 1
    goals = np.concatenate([bad, good])
    result = plan_reach(ctx, ctx.wam.q_home, goals=goals, object_name=OBJECT,
                        object_theta_rad=selection.theta_target_rad, config=FAST, seed=2)
    assert result.goal_index >= 2 and np.array_equal(result.q_goal, goals[result.goal_index])
    assert result.counts["goals"] == len(good)   # the two colliding ones skipped


def test_start_out_of_limits_names_the_joint(ctx, selection) -> None:
    q = ctx.wam.q_home.copy()
    q[3] = ctx.wam.q_upper[3] + 0.1
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, q, goals=selection.target_configurations, object_name=OBJECT,
                   object_theta_rad=selection.theta_target_rad, config=FAST)
    assert err.value.code == ErrorCode.START_OUT_OF_LIMITS
    assert "wam_j4" in err.value.reason and f"{q[3]:.6f}" in err.value.reason


@pytest.mark.parametrize("case", ["nan_start", "nan_goal", "nan_theta", "no_goal", "both",
                                  "bad_shape"])
def test_malformed_input_is_invalid_goal(ctx, selection, case: str) -> None:
    q, goals = ctx.wam.q_home.copy(), selection.target_configurations.copy()
    kwargs = dict(goals=goals, object_theta_rad=selection.theta_target_rad)
    if case == "nan_start":
        q[2] = math.nan
    elif case == "nan_goal":
        goals[1, 4] = math.nan
    elif case == "nan_theta":
        kwargs["object_theta_rad"] = math.nan
    elif case == "no_goal":
        kwargs["goals"] = None
    elif case == "both":
        kwargs["to_grasp_region"] = True
    elif case == "bad_shape":
        kwargs["goals"] = goals[:, :6]
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, q, object_name=OBJECT, config=FAST, **kwargs)
    assert err.value.code == ErrorCode.INVALID_GOAL


def test_unknown_object_and_bad_config(ctx, selection) -> None:
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations,
                   object_name="teapot", object_theta_rad=0.0)
    assert err.value.code == ErrorCode.UNKNOWN_OBJECT
    for bad in (dict(time_limit_s=0.0), dict(max_goals=0), dict(range_rad=-1.0),
                dict(validity_resolution=0.5), dict(time_limit_s=math.nan)):
        with pytest.raises(PlanningError) as err:
            ReachConfig(**bad)
        assert err.value.code == ErrorCode.INVALID_GOAL


def test_region_without_ik_is_goal_unreachable(ctx) -> None:
    # The kettle with its handle straight away from the robot (theta = 0): no grasp in its
    # regions has an IK solution (transition selection reports N = 0 there too).
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, to_grasp_region=True, object_name=OBJECT,
                   object_theta_rad=0.0, config=FAST)
    assert err.value.code == ErrorCode.GOAL_UNREACHABLE


def test_time_limit_without_a_path_is_timeout(ctx, selection) -> None:
    with pytest.raises(PlanningError) as err:
        plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations,
                   object_name=OBJECT, object_theta_rad=selection.theta_target_rad,
                   config=ReachConfig(time_limit_s=1e-3))
    assert err.value.code == ErrorCode.TIMEOUT and "time limit" in err.value.reason


def test_cancel_before_and_during_planning(ctx, selection) -> None:
    args = (ctx, ctx.wam.q_home)
    kwargs = dict(goals=selection.target_configurations, object_name=OBJECT,
                  object_theta_rad=selection.theta_target_rad, config=FAST)
    with pytest.raises(PlanningCanceled):
        plan_reach(*args, should_stop=lambda: True, **kwargs)
    calls = []

    def stop_later() -> bool:  # the first polls pass, then the planner is asked to stop
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(PlanningCanceled) as err:
        plan_reach(*args, should_stop=stop_later, **kwargs)
    assert err.value.code == ErrorCode.CANCELED and err.value.stage == "reach"


def test_an_exception_in_the_validity_check_propagates(ctx, selection, monkeypatch) -> None:
    real = ctx.checker.is_valid
    calls = []

    def flaky(q, **kwargs):
        calls.append(1)
        if len(calls) > 50:
            raise ValueError("checker broke")
        return real(q, **kwargs)

    monkeypatch.setattr(ctx.checker, "is_valid", flaky)
    with pytest.raises(ValueError, match="checker broke"):
        plan_reach(ctx, ctx.wam.q_home, goals=selection.target_configurations,
                   object_name=OBJECT, object_theta_rad=selection.theta_target_rad, config=FAST)


# ----------------------------------------------------------------------------- OMPL helpers

def test_ompl_helpers_round_trip_and_seeded_determinism(ctx) -> None:
    space = op.joint_space(ctx.wam.q_lower, ctx.wam.q_upper)
    q = np.array([3.4, -0.2, 0.3, 1.0, -0.5, 0.25, -1.5])
    e1 = np.eye(7)[0]
    mid = np.full(7, 0.0) + math.pi * e1  # J1 at the centre of its range
    assert np.array_equal(op.from_state(op.to_state(space, q), 7), q)
    ss, _ = op.simple_setup(space, lambda x: True, resolution=0.01, seed=1)
    Q = np.stack([q, q + 0.1, q + 0.2])
    assert np.array_equal(op.path_to_array(op.array_to_path(ss.getSpaceInformation(), Q), 7), Q)

    def plan(seed: int) -> np.ndarray:
        # A free space with a wall: an RRT path is random, so equal paths mean equal seeds.
        ss, validity = op.simple_setup(
            space, lambda x: not (abs(x[0] - math.pi) < 0.2 and x[1] < 1.0),
            resolution=0.01, seed=seed)
        ss.setStartState(op.to_state(space, mid - e1))
        si = ss.getSpaceInformation()
        ss.setGoal(op.goal_states(si, space, [mid + e1, mid + 1.5 * e1]))
        ss.setPlanner(op.rrt_connect(si, 0.3))
        outcome = op.solve(ss, 5.0, validity=validity)
        assert outcome.exact and not outcome.canceled and outcome.validity_checks > 0
        return op.path_to_array(ss.getSolutionPath(), 7)

    assert np.array_equal(plan(4), plan(4))
    assert not np.array_equal(plan(4), plan(5))
    with pytest.raises(ValueError):
        op.joint_space([0.0, 1.0], [1.0, 0.5])
