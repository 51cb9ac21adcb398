"""The independent path validators accept known-good synthetic paths and reject injected faults.

The synthetic paths are built here with a small damped-least-squares IK on ``wam.model`` (test
code, not the planner's IK): a caging rotation of the kettle, a lift of the grasped kettle off
the table and a put-down on the counter. Only :func:`test_agrees_with_the_planner_checker`
imports ``pregrasp_planner``, on purpose, to cross-check the two collision stacks.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_referee.collision_world import CollisionWorld, collision_free_at
from pregrasp_referee.held_clearance import (check_held_clearance, inferred_lift_points,
                                             measure_held_clearance, sampling_allowance_m)
from pregrasp_referee.path_validators import (check_collision_free, check_continuity, check_limits,
                                              check_rotation, check_transport, validate_plan)
from wam_description.models import GRASP_FRAME, load_wam
from wam_description.scene import TaskSpaceRegion, load_scene
from wam_description.scene import geometry as geo
from wam_description.scene.model import Box

SCENE = "kettle_counter"
OBJECT = "kettle"


def _cage_region(kettle) -> TaskSpaceRegion:
    """The hand poses this file's synthetic rotations use (object frame): the kettle's power
    grasp approach backed off 2 cm +- 1 cm, +-3 cm along the bar, +-20 deg of roll (the caging
    region the scene file held before caging grasps were generated from the geometry)."""
    bounds = np.array([[-0.03, 0.03], [0.0, 0.0], [-0.01, 0.01],
                       [-np.deg2rad(20.0), np.deg2rad(20.0)], [0.0, 0.0], [0.0, 0.0]])
    return TaskSpaceRegion(kettle.grasp_regions[0].T0_w, geo.translation([0.0, 0.0, -0.01]),
                           bounds, "cage")


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def wam(scene):
    return load_wam(scene.robot_base_pose)


class _Ik:
    """Damped least squares on the bh_grasp frame, clipped to the joint limits."""

    def __init__(self, wam) -> None:
        self.wam, self.model = wam, wam.model
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(GRASP_FRAME)

    def fk(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.fid].homogeneous.copy()

    def solve(self, T: np.ndarray, q0: np.ndarray, iters: int = 200) -> np.ndarray | None:
        q, target = np.array(q0, dtype=float), pin.SE3(T)
        for _ in range(iters):
            pin.framesForwardKinematics(self.model, self.data, q)
            err = pin.log6(self.data.oMf[self.fid].actInv(target)).vector
            if np.linalg.norm(err) < 1e-7:
                return q
            J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL)
            q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err),
                        self.wam.q_lower, self.wam.q_upper)
        return None

    def line(self, q: np.ndarray, T0: np.ndarray, T1: np.ndarray, step_m: float = 0.01
             ) -> np.ndarray | None:
        """Points tracking the straight line T0 -> T1 (orientation of T0), q first."""
        n = max(1, int(np.ceil(np.linalg.norm(T1[:3, 3] - T0[:3, 3]) / step_m)))
        out = [q]
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            T = T0.copy()
            T[:3, 3] = T0[:3, 3] + s * (T1[:3, 3] - T0[:3, 3])
            q = self.solve(T, q, 100)
            if q is None:
                return None
            out.append(q)
        return np.array(out)


@pytest.fixture(scope="module")
def ik(wam):
    return _Ik(wam)


def _raised(T: np.ndarray, dz: float) -> np.ndarray:
    T = T.copy()
    T[2, 3] += dz
    return T


def _held_line(ik, wam, scene, T_world_object, dz, rng, tries=40):
    """(path, T_grasp_object): a collision-free power grasp of the kettle standing at
    T_world_object, then a vertical line of dz; found by seeded random IK restarts."""
    kettle = scene.objects[OBJECT]
    for region in kettle.grasp_regions:
        T_wg = T_world_object @ region.pose(np.zeros(6))
        T_go = np.linalg.inv(T_wg) @ T_world_object
        for _ in range(tries):
            q = ik.solve(T_wg, rng.uniform(wam.q_lower, wam.q_upper))
            path = None if q is None else ik.line(q, T_wg, _raised(T_wg, dz))
            if path is None or np.max(np.abs(np.diff(path, axis=0))) > 0.04:
                continue
            if not check_collision_free(path, wam, scene, preshape="closed", object_name=OBJECT,
                                        T_grasp_object=T_go):
                return path, T_go
    pytest.fail("no collision-free grasp + line found for the synthetic transport")


@pytest.fixture(scope="module")
def lift(ik, wam, scene):
    """The kettle grasped on the table at theta = 110 deg and lifted 0.15 m."""
    theta = np.deg2rad(110.0)
    path, T_go = _held_line(ik, wam, scene, scene.objects[OBJECT].T_world_object(theta), 0.15,
                            np.random.default_rng(3))
    return path, T_go, theta


PLACE_GAP_M = 0.006  # the put-down ends this far above the counter (the clearance is 5 mm)


def _put_down(ik, wam, scene, gap_m: float):
    """The kettle held 0.1 m above the counter destination, lowered to ``gap_m`` above it."""
    T = scene.objects[OBJECT].T_world_object(np.deg2rad(90.0))
    T[:3, 3] = (0.35, -0.78, scene.box("counter").top_z + gap_m)
    path, T_go = _held_line(ik, wam, scene, T, 0.10, np.random.default_rng(4))
    return path[::-1].copy(), T_go


@pytest.fixture(scope="module")
def place(ik, wam, scene):
    """The kettle put down to PLACE_GAP_M above the counter destination."""
    return _put_down(ik, wam, scene, PLACE_GAP_M)


@pytest.fixture(scope="module")
def rotation(ik, wam, scene):
    """A caging rotation of the kettle from 100 to 130 deg (1 deg per point), hand at the
    centre of the caging region (:func:`_cage_region`), tracked from a seeded IK solution at
    105 deg."""
    kettle = scene.objects[OBJECT]
    centre = _cage_region(kettle).pose(np.zeros(6))
    rng = np.random.default_rng(0)
    thetas = np.deg2rad(np.arange(100.0, 130.5, 1.0))
    start = int(np.argmin(np.abs(thetas - np.deg2rad(105.0))))
    def track(q: np.ndarray, ks: range) -> list[np.ndarray] | None:
        out = []
        for k in ks:
            q = ik.solve(kettle.T_world_object(thetas[k]) @ centre, q, 100)
            if q is None:
                return None
            out.append(q)
        return out

    for _ in range(60):
        q = ik.solve(kettle.T_world_object(thetas[start]) @ centre,
                     rng.uniform(wam.q_lower, wam.q_upper))
        up = None if q is None else track(q, range(start + 1, len(thetas)))
        down = None if q is None else track(q, range(start - 1, -1, -1))
        if up is None or down is None:
            continue
        Q = np.array(down[::-1] + [q] + up)
        if np.max(np.abs(np.diff(Q, axis=0))) > 0.05:
            continue
        if not check_collision_free(Q, wam, scene, preshape="cage", object_name=OBJECT,
                                    object_thetas=thetas, hand_may_touch_object=True):
            return Q, thetas
    pytest.fail("no caging rotation found for the synthetic test")


# ------------------------------------------------------------------ limits and continuity

def test_limits_accept_home_and_reject_a_point_out_of_range(wam) -> None:
    path = np.linspace(wam.q_home, wam.q_home + 0.2, 9)
    assert check_limits(path, wam) == []
    bad = path.copy()
    bad[4, 3] = wam.q_upper[3] + 0.1
    msgs = check_limits(bad, wam)
    assert len(msgs) == 1 and "point 4" in msgs[0] and "wam_j4" in msgs[0]
    assert f"{wam.q_upper[3] + 0.1:.4f}" in msgs[0] and "upper limit" in msgs[0]
    bad[2, 0] = np.nan
    assert any("point 2" in m and "not finite" in m for m in check_limits(bad, wam))


def test_continuity_rejects_a_jump(wam) -> None:
    path = np.linspace(wam.q_home, wam.q_home + 0.2, 9)  # 0.025 rad steps
    assert check_continuity(path, 0.05, wam.arm_joint_names) == []
    bad = path.copy()
    bad[5:, 1] += 0.3
    msgs = check_continuity(bad, 0.05, wam.arm_joint_names)
    assert len(msgs) == 1
    assert "point 4->5" in msgs[0] and "wam_j2" in msgs[0] and "0.3250" in msgs[0]


# ------------------------------------------------------------------ collision

def test_path_into_the_table_is_rejected(wam, scene, ik) -> None:
    table = scene.box("table_top")
    inv = np.linalg.inv(table.T_world_box)
    rng = np.random.default_rng(7)
    for q in rng.uniform(wam.q_lower, wam.q_upper, size=(20000, 7)):
        p = (inv @ ik.fk(q))[:3, 3]
        if np.all(np.abs(p) < 0.5 * table.size_xyz_m - (0.1, 0.1, 0.005)):
            break
    else:
        pytest.fail("no configuration with the grasp frame inside the table top")
    n = int(np.ceil(np.max(np.abs(q - wam.q_home)) / 0.04)) + 1
    path = np.linspace(wam.q_home, q, n)
    assert check_collision_free(path[:1], wam, scene) == []
    msgs = check_collision_free(path, wam, scene)
    table_hits = [m for m in msgs if "furniture/table_top" in m and "robot/bh_" in m]
    assert table_hits, msgs
    assert any(m.split(" (")[0].endswith(f"point {n - 1}") for m in table_hits), table_hits


def test_good_transport_paths_are_accepted(wam, scene, lift, place) -> None:
    tol = scene.objects[OBJECT].upright_tolerance_rad
    path, T_go, theta = lift
    assert check_collision_free(path, wam, scene, preshape="closed", object_name=OBJECT,
                                T_grasp_object=T_go) == []
    # Upright all the way and grasped where the kettle stands; it ends above the table.
    msgs = check_transport(path, wam, scene, OBJECT, T_go, "counter", tol, theta_start=theta)
    assert len(msgs) == 1 and "outside destination 'counter'" in msgs[0], msgs
    path, T_go = place
    assert check_collision_free(path, wam, scene, preshape="closed", object_name=OBJECT,
                                T_grasp_object=T_go) == []
    assert check_transport(path, wam, scene, OBJECT, T_go, "counter", tol) == []
    # validate_plan also asks that the transport starts where the kettle stands (theta_i on
    # the table): this one starts in the air above the counter.
    msgs = validate_plan(wam, scene, OBJECT, destination="counter", transport_path=path,
                         T_grasp_object=T_go)
    assert len(msgs) == 1 and msgs[0].startswith("transport: point 0: the grasp holds"), msgs


def test_held_object_dragged_through_furniture_is_rejected(wam, scene, lift) -> None:
    path, T_go, theta = lift
    # A crate where the spout passes half-way up the lift, clear of the arm.
    T_wo_mid = _raised(scene.objects[OBJECT].T_world_object(theta), 0.075)
    T_crate = T_wo_mid @ np.array([[1, 0, 0, -0.15], [0, 1, 0, 0], [0, 0, 1, 0.14],
                                   [0, 0, 0, 1.0]])
    crate = Box("crate", np.array([0.04, 0.04, 0.04]), T_crate)
    cluttered = dataclasses.replace(scene, furniture=scene.furniture + (crate,))
    msgs = check_collision_free(path, wam, cluttered, preshape="closed", object_name=OBJECT,
                                T_grasp_object=T_go)
    assert any("kettle/spout" in m and "furniture/crate" in m for m in msgs), msgs
    assert not any("robot/" in m for m in msgs), msgs
    # Pushed down into its own support instead: the lowered support copy catches it.
    down = path[::-1][-1:].copy()
    ik = _Ik(wam)
    T0 = ik.fk(down[0])
    sink = ik.line(down[0], T0, _raised(T0, -0.03))
    msgs = check_collision_free(sink, wam, scene, preshape="closed", object_name=OBJECT,
                                T_grasp_object=T_go)
    assert any("kettle/body" in m and "furniture/table_top" in m for m in msgs), msgs
    assert check_collision_free(sink[:1], wam, scene, preshape="closed", object_name=OBJECT,
                                T_grasp_object=T_go) == []


def test_held_clearance_is_measured_after_the_lift(wam, scene, lift, place) -> None:
    """The lift starts resting on the table (distance 0, exempt) and its inferred length is
    the rows up to 5 cm (1 cm steps: rows 0-5); the put-down is measured at its end, 6 mm
    above the counter, and passes; told that the lift has one row, the lift path fails at
    its start."""
    path, T_go, _ = lift
    m = measure_held_clearance(path, wam, scene, OBJECT, T_go)
    assert m.lift_points == 6
    assert abs(m.min_m) < 1e-6 and m.min_at == "point 0" and m.min_nearest == "furniture/table_top"
    assert m.min_after_lift_m > 0.04  # 5 cm up, clear of everything
    assert check_held_clearance(path, wam, scene, OBJECT, T_go) == []
    msgs = check_held_clearance(path, wam, scene, OBJECT, T_go, lift_points=1)
    assert len(msgs) == 1 and msgs[0].startswith("point 0:") and "furniture/table_top" in msgs[0]
    path, T_go = place
    m = measure_held_clearance(path, wam, scene, OBJECT, T_go)
    assert m.lift_points == 1  # it starts in the air and goes down: no lift
    assert m.min_after_lift_m == pytest.approx(PLACE_GAP_M, abs=1e-5)
    assert m.at == f"point {len(path) - 1}" and m.nearest == "furniture/counter"
    assert 0.0 < HELD_CLEARANCE - m.required_m < 5e-4


HELD_CLEARANCE = 0.005  # the planner's promise, stated here again


def test_a_put_down_that_comes_to_3_mm_or_into_the_counter_is_rejected(wam, scene, ik) -> None:
    tol = scene.objects[OBJECT].upright_tolerance_rad
    path, T_go = _put_down(ik, wam, scene, 0.003)
    msgs = check_transport(path, wam, scene, OBJECT, T_go, "counter", tol)
    assert len(msgs) == 1, msgs
    assert f"point {len(path) - 1}:" in msgs[0] and "3.000 mm from furniture/counter" in msgs[0]
    assert "held clearance" in msgs[0]
    # The same path held to a stated 2.5 mm passes; into the counter fails whatever is asked.
    assert check_held_clearance(path, wam, scene, OBJECT, T_go, held_clearance_m=0.0025) == []
    path, T_go = _put_down(ik, wam, scene, -0.001)
    msgs = check_held_clearance(path, wam, scene, OBJECT, T_go, held_clearance_m=0.0)
    assert len(msgs) == 1 and "penetrates furniture/counter by 1.000-1.732 mm" in msgs[0], msgs


def test_the_sampling_allowance_follows_from_the_planner_steps() -> None:
    """5 mm - sqrt(5^2 - (v h / 2)^2) with h = 0.0025 rad, + 0.02 mm; 0.5 mm at most."""
    assert sampling_allowance_m(1.0) == pytest.approx(
        0.005 - np.sqrt(0.005 ** 2 - (1.0 * 0.0025 / 2) ** 2) + 2e-5, abs=1e-9)
    assert sampling_allowance_m(1.0) == pytest.approx(1.788e-4, abs=1e-7)
    assert sampling_allowance_m(0.0) == pytest.approx(2e-5)
    assert sampling_allowance_m(3.0) == 5e-4
    poses = np.repeat(np.eye(4)[None], 4, axis=0)
    poses[:, 2, 3] = [0.0, 0.02, 0.051, 0.06]
    assert inferred_lift_points(poses, 0.05) == 3
    poses[1, 0, 3] = 0.002  # moved across: the lift ends at row 0
    assert inferred_lift_points(poses, 0.05) == 1


def test_tilted_held_object_is_rejected(wam, scene, lift) -> None:
    path, T_go, _ = lift
    tol = scene.objects[OBJECT].upright_tolerance_rad
    # At the top, turn J7 (the hand's horizontal approach axis) by up to 0.3 rad and back.
    ramp = np.concatenate([np.arange(0.03, 0.301, 0.03), np.arange(0.27, -1e-9, -0.03)])
    turn = np.repeat(path[-1:], len(ramp), axis=0)
    turn[:, 6] += ramp
    bad = np.vstack([path, turn])
    msgs = check_transport(bad, wam, scene, OBJECT, T_go, "counter", tol)
    tilt = [m for m in msgs if "tilt" in m]
    assert len(tilt) == 1 and f"tolerance {tol:.4f}" in tilt[0], msgs
    assert "worst 0.3000" in tilt[0] and f"point {len(path) + 9}" in tilt[0]


def test_transport_ending_outside_the_destination_is_rejected(wam, scene, place) -> None:
    path, T_go = place
    tol = scene.objects[OBJECT].upright_tolerance_rad
    msgs = check_transport(path[:-6], wam, scene, OBJECT, T_go, "counter", tol)
    assert len(msgs) == 1 and "outside destination 'counter'" in msgs[0], msgs
    assert "z +0.0" in msgs[0] and f"point {len(path) - 7}" in msgs[0]


# ------------------------------------------------------------------ rotation / caging

def test_good_rotation_is_accepted(wam, scene, rotation) -> None:
    path, thetas = rotation
    # The caging hand may touch the kettle it turns (a fingertip rests on its body here); how
    # deep is check_rotation's question, and no contact is allowed where the hand is free.
    assert check_collision_free(path, wam, scene, preshape="cage", object_name=OBJECT,
                                object_thetas=thetas, hand_may_touch_object=True) == []
    assert check_collision_free(path, wam, scene, preshape="cage", object_name=OBJECT,
                                object_thetas=thetas) != []
    assert check_rotation(path, thetas, wam, scene, OBJECT, thetas[0], thetas[-1]) == []
    assert validate_plan(wam, scene, OBJECT, theta_i=thetas[0], theta_t=thetas[-1],
                         rotation_path=path, rotation_thetas=thetas) == []


def test_rotation_with_the_hand_away_from_the_handle_is_rejected(wam, scene, rotation) -> None:
    path, thetas = rotation
    shifted = thetas + 1.0  # the kettle stands elsewhere: its handle is nowhere near the hand
    msgs = check_rotation(path, shifted, wam, scene, OBJECT, shifted[0], shifted[-1])
    assert any("not caged" in m and "point 0" in m for m in msgs), msgs
    home = np.repeat(wam.q_home[None], len(thetas), axis=0)
    assert any("not caged" in m for m in check_rotation(home, thetas, wam, scene, OBJECT,
                                                        thetas[0], thetas[-1]))


def test_rotation_ending_at_the_wrong_theta_is_rejected(wam, scene, rotation) -> None:
    path, thetas = rotation
    msgs = check_rotation(path, thetas, wam, scene, OBJECT, thetas[0], thetas[-1] + 0.3)
    assert len(msgs) == 1 and msgs[0].startswith("rotation ends at theta"), msgs
    assert f"expected {thetas[-1] + 0.3:.4f}" in msgs[0]
    back = thetas.copy()
    back[20:] = back[20:] - 2 * (back[20:] - back[20])  # turns back two thirds of the way
    msgs = check_rotation(path, back, wam, scene, OBJECT, back[0], back[-1])
    turns = [m for m in msgs if "turns back" in m]
    assert len(turns) == 10 and turns[0].startswith("point 20->21"), msgs


@pytest.mark.parametrize("preshape, normal_axis", [("cage", 0), ("spread_cage", 1)])
def test_the_cage_plane_is_where_the_curled_fingers_close(wam, scene, preshape,
                                                         normal_axis) -> None:
    """The hook cage closes all three fingers in the grasp frame's y-z plane (F1/F2 side by
    side along x); the spread cage closes F1 and F2 toward each other in x-z, F3 lying open
    is no part of it. Either way the polygon has fingers on both sides of the palm axis."""
    from pregrasp_referee.cage_test import CageTest

    cage = CageTest(CollisionWorld(wam, scene, preshape))
    assert cage.normal_axis == normal_axis
    across = cage.polygon[:, 0]  # the plane's in-plane horizontal axis: y for cage, x spread
    assert across.min() < -0.02 and across.max() > 0.02
    with pytest.raises(RuntimeError, match="no curled finger"):
        CageTest(CollisionWorld(wam, scene, "open"))


def test_half_open_hand_is_not_a_cage(wam, scene, rotation) -> None:
    """F3 left open: an open finger encloses nothing, so the cage is F1/F2's and the palm's
    alone, which the handle's axis passes outside of (and turning the kettle toward F3 lets it
    out without any contact, the Diankov test)."""
    path, thetas = rotation
    half_open = dict(wam.hand_q("cage")) | {"bh_j32": 0.0, "bh_j33": 0.0}
    msgs = check_rotation(path, thetas, wam, scene, OBJECT, thetas[0], thetas[-1],
                          preshape=half_open, cage_test_points=3)
    assert msgs and all("not caged" in m or "escapes the cage" in m for m in msgs), msgs


def test_finger_penetrating_the_handle_is_rejected(wam, scene, rotation, ik) -> None:
    """A hand pose inside :func:`_cage_region` (3 cm down the bar, rolled -20 deg) whose F1 distal
    link sinks into the handle's lower mount: the planner's check lets the hand touch the
    caged object, this one does not accept penetration."""
    path, thetas = rotation
    kettle = scene.objects[OBJECT]
    d = np.array([-0.03, 0.0, 0.0, np.deg2rad(-20.0), 0.0, 0.0])
    q = ik.solve(kettle.T_world_object(thetas[10]) @ _cage_region(kettle).pose(d), path[10])
    assert q is not None
    msgs = check_rotation(q[None], thetas[10:11], wam, scene, OBJECT, thetas[10], thetas[10])
    assert any("penetrates kettle/handle_bottom" in m and "robot/bh_link13_distal" in m
               for m in msgs), msgs


# ------------------------------------------------------------------ cross-check

def test_agrees_with_the_planner_checker(wam, scene) -> None:
    """On purpose the only place the planner is imported: two collision stacks, one verdict."""
    from pregrasp_planner.collision.checker import CollisionChecker

    checker = CollisionChecker(wam, scene)
    world = CollisionWorld(wam, scene, "open")
    Q = np.random.default_rng(11).uniform(wam.q_lower, wam.q_upper, size=(300, 7))
    mine = np.array([collision_free_at(world, q) for q in Q])
    theirs = np.array([checker.is_valid(q) for q in Q])
    disagree = np.nonzero(mine != theirs)[0]
    report = []
    for i in disagree:
        world.place(Q[i])
        report.append(f"q[{i}]: validator free={mine[i]} {world.colliding_pairs()[:2]}, "
                      f"planner free={theirs[i]} {checker.first_collision(Q[i])}")
    print(f"agreement {1 - len(disagree) / len(Q):.3f}; free {mine.mean():.2f}", *report,
          sep="\n")
    # Only that the sample is informative (18 % free in HERB's J1 range, where random arms
    # often fold into the body): the agreement below is the check.
    assert 0.1 < mine.mean() < 0.9, "random configurations should be a mix of free and not"
    assert len(disagree) <= 0.03 * len(Q), report


def test_validate_plan_checks_stage_junctions(wam, scene, rotation, place) -> None:
    rot, thetas = rotation
    path, T_go = place
    msgs = validate_plan(wam, scene, OBJECT, destination="counter", theta_i=thetas[0],
                         theta_t=thetas[-1], rotation_path=rot, rotation_thetas=thetas,
                         transport_path=path, T_grasp_object=T_go)
    assert any(m.startswith("rotation -> transport: transport starts") for m in msgs), msgs
    assert not any(m.startswith("rotation:") for m in msgs), msgs


def test_validators_do_not_import_the_planner() -> None:
    # A fresh interpreter: this test process has imported the planner already.
    import os
    import subprocess
    import sys

    code = ("import sys, pregrasp_referee.path_validators, pregrasp_referee.fetch_plan; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pregrasp_planner', 'wam_sim')]; "
            "assert not bad, bad; "
            "assert 'pregrasp_referee.path_validators' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True,
                   env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
