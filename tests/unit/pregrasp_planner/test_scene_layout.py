"""The layout procedure (issue 12): the committed scenes are what the rule gives, and the rule's
answer holds when checked by a second route (grasp poses, IK and the arm check called directly,
not through the selector)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.scene_layout import (LayoutConfig, _footprint_radius_m, layout_object,
                                           pivot_in_base, with_pivot_at)
from wam_description.scene import available_scenes, load_scene
from wam_description.scene import geometry as geo

#: The files keep millimetres.
FILE_TOLERANCE_M = 5e-4


@pytest.fixture(scope="module")
def layouts() -> dict[str, object]:
    return {name: layout_object(load_scene(name)) for name in available_scenes()}


@pytest.mark.parametrize("name", available_scenes())
def test_the_committed_scene_is_where_the_rule_puts_its_object(layouts, name: str) -> None:
    scene = load_scene(name)
    result = layouts[name]
    distance_m, lateral_m = pivot_in_base(scene, result.object_name)
    assert abs(distance_m - result.distance_m) <= FILE_TOLERANCE_M, (
        f"{name}: the file puts the pivot {distance_m:.3f} m in front, the rule "
        f"{result.distance_m:.3f} m: run scripts/layout_scenes --write")
    assert abs(lateral_m - result.lateral_m) < 1e-9


def _direct_grasps_with_handle_away(ctx: PlanningContext, name: str, config: LayoutConfig
                                    ) -> int:
    """Collision-free IK solutions of the grasp regions' poses, handle along herb_base +x,
    counted without the selector: region grids, IK, the arm check and the hand's closing sweep
    called one by one (a grasp whose fingers cannot close without touching the world is no
    grasp, issue 13 item 2)."""
    obj = ctx.scene.objects[name]
    theta = float(geo.yaw_of(ctx.scene.T_world_base))
    T_world_object = obj.T_world_object(theta)
    count = 0
    ctx.checker.set_object_pose(name, T_world_object)  # the open hand avoids it too
    for region in obj.grasp_regions_world(theta):
        for T in region.grid((1, 1, 1, config.grasps_per_region, 1, 1)):
            if ctx.checker.hand_collides(T):
                continue
            if not ctx.finger_closure.close(T, name, T_world_object).clear:
                continue
            for q in ctx.ik.solve(T, free_step_rad=config.ik_free_step_rad):
                count += bool(ctx.checker.is_valid(q))
    return count


@pytest.mark.parametrize("name", available_scenes())
def test_no_direct_grasp_reaches_the_handle_away_at_the_chosen_placement_and_one_does_nearer(
        layouts, name: str) -> None:
    result = layouts[name]
    config = LayoutConfig()
    scene = load_scene(name)
    chosen = with_pivot_at(scene, result.object_name, result.distance_m, result.lateral_m)
    assert _direct_grasps_with_handle_away(PlanningContext.from_scene(chosen),
                                           result.object_name, config) == 0
    if len(result.placements) > 1:  # the nearest placement is the chosen one otherwise
        nearer = with_pivot_at(scene, result.object_name,
                               result.distance_m - config.step_m, result.lateral_m)
        assert _direct_grasps_with_handle_away(PlanningContext.from_scene(nearer),
                                               result.object_name, config) > 0


def test_placing_in_the_base_frame_round_trips_through_a_turned_base() -> None:
    scene = load_scene("watering_can_plant")  # HERB at (2, 0.9), facing world +y
    assert abs(geo.yaw_of(scene.T_world_base) - math.pi / 2) < 1e-12
    placed = with_pivot_at(scene, "watering_can", 0.7, -0.05)
    assert np.allclose(placed.objects["watering_can"].pivot_xy_world, [2.05, 1.60])
    assert np.allclose(pivot_in_base(placed, "watering_can"), (0.7, -0.05))


def test_footprint_is_the_shapes_the_object_rests_on() -> None:
    # Analytic: the kettle's body cylinder r 0.09 on the pivot; the skillet's pan r 0.13; the
    # watering can's 0.25 x 0.15 body box, corner at sqrt(0.125^2 + 0.075^2). Handles, spouts
    # and knobs do not touch the support and may overhang its edge.
    assert _footprint_radius_m(load_scene("kettle_counter"), "kettle") == pytest.approx(0.09)
    assert _footprint_radius_m(load_scene("skillet_counter"), "skillet") == pytest.approx(0.13)
    assert _footprint_radius_m(load_scene("watering_can_plant"), "watering_can") == \
        pytest.approx(math.hypot(0.125, 0.075))
