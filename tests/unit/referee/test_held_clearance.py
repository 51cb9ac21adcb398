"""The referee's held-object distances where the object touches or sinks into its support.

An object standing on its support touches it (signed distance 0); lowered by 2 mm, its flat
bottom is 2 mm inside (the table's top face lies 2 mm inside the object, the exact inscribed
depth). fcl's EPA got the first wrong: the skillet standing on the table at 240 deg measured
642 mm deep, so two of the grid's direct plans failed the referee at their first point.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_referee.held_clearance import check_held_clearance, measure_held_clearance
from wam_description.models import GRASP_FRAME, load_wam
from wam_description.scene import load_scene

SCENES = ("skillet_counter", "kettle_counter", "watering_can_plant")
THETAS_DEG = tuple(range(0, 360, 10))


def _held_at(wam, T_world_object: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a one-row path at home, the grasp->object transform that puts the object there): the
    arm's pose is irrelevant to the held object's distances to the world."""
    data = wam.model.createData()
    pin.framesForwardKinematics(wam.model, data, np.asarray(wam.q_home, dtype=float))
    T_world_grasp = data.oMf[wam.model.getFrameId(GRASP_FRAME)].homogeneous
    return np.asarray(wam.q_home, dtype=float)[None, :], np.linalg.inv(T_world_grasp) @ T_world_object


def _world(scene_name: str):
    """(scene, its WAM, the default task's object name, that object)."""
    scene = load_scene(scene_name)
    name = scene.default_task.object
    return scene, load_wam(scene.robot_base_pose), name, scene.objects[name]


@pytest.mark.parametrize("scene_name", SCENES)
def test_an_object_standing_on_its_support_touches_it_at_every_orientation(scene_name) -> None:
    scene, wam, name, obj = _world(scene_name)
    for theta_deg in THETAS_DEG:
        path, T_go = _held_at(wam, obj.T_world_object(np.deg2rad(theta_deg)))
        m = measure_held_clearance(path, wam, scene, name, T_go)
        assert abs(m.min_m) <= 1e-6, (theta_deg, m)
        # held to no clearance: a one-row path is all carry, so only penetration counts
        assert check_held_clearance(path, wam, scene, name, T_go, held_clearance_m=0.0) == [], \
            theta_deg


@pytest.mark.parametrize("scene_name", SCENES)
def test_an_object_sunk_2_mm_into_its_support_measures_2_mm(scene_name) -> None:
    scene, wam, name, obj = _world(scene_name)
    for theta_deg in THETAS_DEG[::3]:
        T = obj.T_world_object(np.deg2rad(theta_deg)).copy()
        T[2, 3] -= 0.002
        path, T_go = _held_at(wam, T)
        m = measure_held_clearance(path, wam, scene, name, T_go)
        assert m.min_m == pytest.approx(-0.002, abs=2e-7), (theta_deg, m)
        msgs = check_held_clearance(path, wam, scene, name, T_go, held_clearance_m=0.0)
        assert len(msgs) == 1 and "by 2.000-3.464 mm" in msgs[0], msgs


def test_a_shallow_overlap_within_the_tolerance_is_not_a_penetration() -> None:
    """3 um down: inside PENETRATION_TOL_M / sqrt(3) (5.8 um), not flagged; 10 um is."""
    scene = load_scene("skillet_counter")
    wam = load_wam(scene.robot_base_pose)
    obj = scene.objects["skillet"]
    for sink_m, flagged in ((3e-6, False), (1e-5, True)):
        T = obj.T_world_object(np.deg2rad(240.0)).copy()
        T[2, 3] -= sink_m
        path, T_go = _held_at(wam, T)
        msgs = check_held_clearance(path, wam, scene, "skillet", T_go, held_clearance_m=0.0)
        assert any("penetrates" in m for m in msgs) == flagged, (sink_m, msgs)
