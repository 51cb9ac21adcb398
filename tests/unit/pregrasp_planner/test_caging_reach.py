"""Issue 12, cause 2: caging grasps generated from the handle's geometry reach the kettle at
orientations the old scene-file caging region (the power grasp narrowed) could not.

"Before" is computed here by the old rule, as a second implementation: a regular grid over the
caging TSR the scene file used to hold (the power grasp's frame, the hand 2 cm +- 1 cm back,
+-3 cm along the bar, +-20 deg of roll; 7 x 3 x 9 points), filtered by the same caging test.
"Cageable at theta" is the planner's NOT_CAGEABLE condition: some caging grasp has a
collision-free IK solution with the object at theta.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.rotation.caging import CagingTester
from pregrasp_planner.planners.rotation.config import CagingConfig, RotationConfig
from pregrasp_planner.planners.rotation.planner import plan_caging_rotation
from pregrasp_planner.planners.rotation.steps import RotationSteps, rotation_world
from pregrasp_planner.selection.transition import select_transition
from pregrasp_referee import path_validators as pv
from wam_description.scene import TaskSpaceRegion, load_scene
from wam_description.scene import geometry as geo

THETAS_DEG = tuple(range(0, 360, 10))


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("PREGRASP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "caging"))


def old_caging_grasps(ctx: PlanningContext, object_name: str) -> np.ndarray:
    """(n, 4, 4) the caging grasps of the old rule (module docstring), object frame."""
    obj = ctx.scene.objects[object_name]
    bounds = np.array([[-0.03, 0.03], [0.0, 0.0], [-0.01, 0.01],
                       [-math.radians(20.0), math.radians(20.0)], [0.0, 0.0], [0.0, 0.0]])
    region = TaskSpaceRegion(obj.grasp_regions[0].T0_w, geo.translation([0.0, 0.0, -0.01]),
                             bounds)
    poses = region.pose(geo.tsr_grid_displacements(region.bounds, (7, 1, 3, 9, 1, 1)))
    tester = CagingTester(ctx.wam, obj, CagingConfig())
    return np.array([T for T in poses if tester.test(T) is not None])


def cageable_orientations(ctx: PlanningContext, steps: RotationSteps, grasps: np.ndarray
                          ) -> list[int]:
    """The orientations of THETAS_DEG [deg] at which some grasp (object frame) has an IK
    solution that is collision-free (arm, cage-preshape hand, object)."""
    obj, checker = steps.obj, steps.w.checker
    out = []
    for deg in THETAS_DEG:
        theta = math.radians(deg)
        T_wo = obj.T_world_object(theta)
        for T in grasps:
            T_wg = T_wo @ T
            if checker.hand_collides(T_wg, ignore_objects=(obj.name,)):
                continue
            sols = ctx.ik.solve(T_wg, q_seed=ctx.wam.q_home, free_step_rad=0.1)
            if any(steps.collision_free(q, theta) for q in sols):
                out.append(deg)
                break
    return out


@pytest.fixture(scope="module")
def kettle() -> tuple[PlanningContext, list[int], list[int]]:
    """The kettle scene's context and its cageable orientations before and after."""
    ctx = PlanningContext.from_scene("kettle_counter")
    obj = ctx.scene.objects["kettle"]
    cfg = RotationConfig()
    world = rotation_world(ctx)
    cs = world.caging_set(ctx, obj, cfg.caging)
    steps = RotationSteps(ctx, obj, cs, cfg, world)
    before = cageable_orientations(ctx, steps, old_caging_grasps(ctx, "kettle"))
    after = cageable_orientations(ctx, steps, cs.T_object_grasp)
    print(f"kettle cageable before: {before}\nkettle cageable after: {after}")
    return ctx, before, after


@pytest.mark.slow
def test_kettle_is_cageable_at_more_orientations(kettle) -> None:
    """Measured (10 deg steps, the kettle where scripts/layout_scenes puts it, 0.49 m in front
    of the base, HERB's body modelled): before 40-140 deg (11 orientations); after 0-160 and
    340-350 deg (19): the handle turned away (340-30 deg) and 150-160 deg are new; nothing is
    lost."""
    _, before, after = kettle
    assert set(before) <= set(after)
    new = set(after) - set(before)
    assert {340, 350, 0, 10, 20, 30} <= new  # the handle turned away from the robot
    assert len(after) >= len(before) + 6


@pytest.mark.slow
def test_handle_straight_away_is_cageable_only_by_the_geometric_grasps(kettle) -> None:
    """At 0 deg the bar faces straight away from the robot: the old region (the power grasp's
    approach, +-20 deg of roll) has no reachable cage there; the handle's own caging grasps
    (rolls up to +-50 deg around the bar) do, so a rotation can start there."""
    _, before, after = kettle
    assert 0 in after and 0 not in before


@pytest.mark.slow
def test_kettle_at_a_newly_cageable_orientation_is_refused_for_want_of_an_approach(kettle
                                                                                   ) -> None:
    """Measured, issue 13: at 30 deg (handle turned away) caging configurations exist, but at
    none of them can the approach's half-closed hand arrive and close to the cage without
    touching the kettle or the counter (at every orientation from 340 to 20 deg and at 150-160
    deg it is so): the rotation is refused before anything moves, and says why."""
    ctx, before, after = kettle
    theta_i = math.radians(30.0)
    assert 30 in after and 30 not in before
    theta_t = select_transition(ctx, "kettle", theta_i).theta_target_rad
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "kettle", theta_i, theta_t, seed=0)
    assert info.value.code == ErrorCode.NOT_CAGEABLE
    assert "'pre_cage' hand can arrive at and close from" in info.value.reason
    assert "'pre_spread_cage' hand can arrive at and close from" in info.value.reason


def test_kettle_rotates_from_an_orientation_of_the_old_band(kettle) -> None:
    ctx, before, after = kettle
    theta_i = math.radians(80.0)
    assert 80 in after and 80 in before
    theta_t = select_transition(ctx, "kettle", theta_i).theta_target_rad
    result = plan_caging_rotation(ctx, "kettle", theta_i, theta_t, seed=0)
    scene = load_scene("kettle_counter")  # fresh scene, the referee's own checkers
    assert pv.check_rotation(result.path, result.object_thetas, ctx.wam, scene, "kettle",
                             theta_i, theta_t, preshape="cage") == []
    assert pv.check_collision_free(result.path, ctx.wam, scene, preshape="cage",
                                   object_name="kettle", object_thetas=result.object_thetas,
                                   hand_may_touch_object=False) == []
