"""The reach leaves out goals across a shoulder it cannot cross (planners.reach.shoulder).

Whether the shoulder can cross J2 = 0 is checked against the referee's collision world
(pinocchio + coal built from the URDF, no planner code): in the kettle scene no sampled
configuration with J2 = 0 is free, in the skillet scene about half are. Goals are on the other
side when their J2 has the other sign than the start's, computed here from the rows.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pregrasp_referee.collision_world import CollisionWorld, collision_free_at
from pregrasp_referee.path_validators import check_collision_free
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.reach import planner as reach_mod
from pregrasp_planner.planners.reach.config import ReachConfig
from pregrasp_planner.planners.reach.planner import plan_reach
from pregrasp_planner.planners.reach.shoulder import shoulder_can_cross
from pregrasp_planner.selection.transition import select_transition
from pregrasp_planner.task.pipeline import plan_fetch
from pregrasp_planner.task.rules import direct_configurations
from wam_description.scene import load_scene

#: The kettle at 150 deg: the caging rotation is refused at theta_i, and every configuration
#: of the direct fallback's q_t(theta_i) is across the shoulder from home.
KETTLE, KETTLE_THETA = "kettle_counter", math.radians(150.0)
SAMPLES = 2000


@pytest.fixture(scope="module")
def kettle() -> PlanningContext:
    return PlanningContext.from_scene(KETTLE)


def _free_at_j2_zero(scene_name: str, object_name: str, seed: int) -> int:
    """Referee: how many of SAMPLES uniform configurations with J2 = 0 are collision-free
    with the open hand (the object at its initial yaw, an obstacle for the hand too)."""
    ctx_wam = PlanningContext.from_scene(scene_name).wam
    world = CollisionWorld(ctx_wam, load_scene(scene_name), "open", object_name=object_name,
                           hand_may_touch=False)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(ctx_wam.q_lower, ctx_wam.q_upper, (SAMPLES, 7))
    Q[:, 1] = 0.0
    return sum(collision_free_at(world, q) for q in Q)


def _across(q_start: np.ndarray, goals: np.ndarray) -> np.ndarray:
    return np.sign(goals[:, 1]) != np.sign(q_start[1])


def test_the_planners_crossing_test_agrees_with_the_referee() -> None:
    # The premise of the rule, from code that shares nothing with the planner.
    assert _free_at_j2_zero(KETTLE, "kettle", seed=1) == 0
    assert _free_at_j2_zero("skillet_counter", "skillet", seed=1) > SAMPLES // 4
    for scene_name, crosses in ((KETTLE, False), ("skillet_counter", True)):
        ctx = PlanningContext.from_scene(scene_name)
        answer = shoulder_can_cross(ctx.checker.is_valid, ctx.wam.q_lower, ctx.wam.q_upper,
                                    np.random.default_rng(2), SAMPLES)
        assert answer is crosses, scene_name


def test_the_crossing_test_on_its_own_terms() -> None:
    lo, hi = -np.ones(7), np.ones(7)
    rng = np.random.default_rng
    assert shoulder_can_cross(lambda q: True, lo, hi, rng(0), 1)
    assert not shoulder_can_cross(lambda q: False, lo, hi, rng(0), 100)
    assert not shoulder_can_cross(lambda q: True, lo, hi, rng(0), 0)   # nothing sampled
    # Free only where J1 > 0.9: found among 200 samples, and every sample has J2 = 0.
    seen: list[np.ndarray] = []
    assert shoulder_can_cross(lambda q: seen.append(q) or q[0] > 0.9, lo, hi, rng(0), 200)
    assert all(q[1] == 0.0 for q in seen)
    # Limits that keep J2 off 0 separate the branches whatever is free.
    assert not shoulder_can_cross(lambda q: True, lo, np.r_[1.0, -0.1, np.ones(5)], rng(0), 9)


def test_goals_all_across_a_blocked_shoulder_are_refused_without_a_search(kettle,
                                                                          monkeypatch) -> None:
    task = kettle.scene.default_task
    sel = select_transition(kettle, task.object, KETTLE_THETA, destination=task.destination)
    goals = direct_configurations(sel.candidates, KETTLE_THETA)
    assert len(goals) and _across(kettle.wam.q_home, goals).all()   # the case this is about

    def no_search(*args, **kwargs):
        raise AssertionError("RRTConnect ran for goals it cannot reach")

    monkeypatch.setattr(reach_mod, "_rrt", no_search)
    with pytest.raises(PlanningError) as err:
        plan_reach(kettle, kettle.wam.q_home, goals=goals, object_name=task.object,
                   object_theta_rad=KETTLE_THETA, config=ReachConfig(time_limit_s=10.0))
    assert err.value.stage == "reach" and err.value.code == ErrorCode.GOAL_UNREACHABLE
    assert "J2 = 0" in str(err.value) and f"all {len(goals)} goals" in str(err.value)
    # Switched off, the planner searches (and here would not find a path).
    with pytest.raises(AssertionError, match="RRTConnect ran"):
        plan_reach(kettle, kettle.wam.q_home, goals=goals, object_name=task.object,
                   object_theta_rad=KETTLE_THETA,
                   config=ReachConfig(time_limit_s=10.0, shoulder_crossing_samples=0))


def test_a_region_reach_keeps_the_goals_on_its_side(kettle) -> None:
    task = kettle.scene.default_task
    reach = plan_reach(kettle, kettle.wam.q_home, object_name=task.object,
                       object_theta_rad=KETTLE_THETA, to_grasp_region=True, seed=0)
    assert reach.counts["goals_across_shoulder"] > 0
    assert not _across(kettle.wam.q_home, reach.q_goal[None])[0]
    assert check_collision_free(reach.path, kettle.wam, load_scene(KETTLE), preshape="open",
                                object_name=task.object, object_thetas=KETTLE_THETA) == []


def test_a_crossable_shoulder_keeps_the_goals_across(monkeypatch) -> None:
    ctx = PlanningContext.from_scene("skillet_counter")
    task = ctx.scene.default_task
    sel = select_transition(ctx, task.object, ctx.scene.objects[task.object].theta_initial_rad,
                            destination=task.destination)
    # The orientation whose selection samples have the most configurations across (-50 deg).
    candidate = max(sel.candidates,
                    key=lambda c: int(_across(ctx.wam.q_home, c.configurations).sum()))
    goals = candidate.configurations[_across(ctx.wam.q_home, candidate.configurations)]
    assert len(goals) >= 4
    searched: list[int] = []
    real_rrt = reach_mod._rrt

    def spy(ctx_, q_start, G, *args, **kwargs):
        searched.append(len(G))
        return real_rrt(ctx_, q_start, G, *args, **kwargs)

    monkeypatch.setattr(reach_mod, "_rrt", spy)
    try:
        reach = plan_reach(ctx, ctx.wam.q_home, goals=goals, object_name=task.object,
                           object_theta_rad=candidate.theta_rad,
                           config=ReachConfig(time_limit_s=2.0))
        assert _across(ctx.wam.q_home, reach.q_goal[None])[0]   # it crossed
    except PlanningError as err:   # RRTConnect rarely crosses in 2 s; it must have tried
        assert err.code in (ErrorCode.TIMEOUT, ErrorCode.PLANNING_FAILED), err
    assert searched == [len(goals)]   # every goal, none left out


def test_the_fetch_widens_at_once_to_the_grasp_region_and_succeeds(kettle) -> None:
    plan = plan_fetch(kettle, kettle.scene.default_task.object, method="pregrasp",
                      theta_initial_rad=KETTLE_THETA, seed=0)
    assert plan.success, plan.failure
    assert plan.rotation_fell_back and plan.reach_widened
    assert not _across(kettle.wam.q_home, plan.stage("reach").path[-1:])[0]
