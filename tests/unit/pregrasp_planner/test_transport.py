"""Constrained transport (paper Section III-C): upright constraint, CBiRRT planner, typed failures.

Paths are checked independently of the planner: tilt from pinocchio FK directly, limits,
continuity and collisions (held object, closed hand) with the referee's validators
(``pregrasp_referee.path_validators``: coal, no planner code), the held object's clearance
from the world after the lift with the referee's python-fcl distances
(``pregrasp_referee.held_clearance``), and with a fresh python-fcl checker.

Start configurations: the selection's target configurations come in shoulder "twins"
(q1 +- pi, -q2, q3 +- pi: the same arm pose, the same payload cost). In the skillet scenes the
first target is the twin with J1 near its +2.6 rad limit, from which carrying the pan to the
destination means passing the shoulder singularity (q2 = 0) with the pan held upright: a
narrow passage (5-50 s here). These tests take the first target with >= 1 rad of J1 room,
from which transport takes well under a second; see the report for the numbers.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_referee import path_validators as pv
from pregrasp_referee.held_clearance import measure_held_clearance
from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.kinematics.branches import elbow_stretch_rad
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.selection.transition import select_transition
from pregrasp_planner.collision.held import held_object
from pregrasp_planner.planners.transport.config import TransportConfig
from pregrasp_planner.planners.transport.cbirrt import verified_path
from pregrasp_planner.planners.transport.goals import nearest_goals
from pregrasp_planner.planners.transport.planner import plan_transport
from pregrasp_planner.planners.transport.upright_constraint import UprightConstraint
from wam_description.models import GRASP_FRAME
from wam_description.scene.model import Destination, TaskSpaceRegion

SCENES = ("kettle_counter", "skillet_counter", "skillet_cabinet", "watering_can_plant")
HELD_CLEARANCE_M = 0.005  # what issue 13 asks the carried object to keep (stated here again)
DENSE_RAD = 0.005  # tilt re-sampling step of the tests [rad], finer than the planner's 0.01


class Setup:
    """A scene's context, object, grasp configuration and its object yaw: the first of the
    selection's targets with ``j1_room_rad`` between J1 and its limits."""

    def __init__(self, scene: str, j1_room_rad: float = 1.0) -> None:
        self.ctx = PlanningContext.from_scene(scene)
        task = self.ctx.scene.default_task
        self.obj = self.ctx.scene.objects[task.object]
        self.destination = task.destination
        # As the fetch selects: with the destination, so the J1/elbow carry-travel filter
        # applies (without it the skillet_counter grasp at 60 deg is one no transport leaves).
        sel = select_transition(self.ctx, self.obj.name, self.obj.theta_initial_rad,
                                destination=self.destination)
        lo, hi = self.ctx.wam.q_lower[0], self.ctx.wam.q_upper[0]
        self.q_grasp = next(q for q in sel.target_configurations
                            if min(q[0] - lo, hi - q[0]) >= j1_room_rad)
        self.theta = sel.theta_target_rad

    def plan(self, **kwargs):
        return plan_transport(self.ctx, self.q_grasp, self.obj.name, self.theta, **kwargs)


@pytest.fixture(scope="module")
def setups() -> dict[str, Setup]:
    return {}


def get(setups: dict[str, Setup], scene: str, j1_room_rad: float = 1.0) -> Setup:
    key = f"{scene} {j1_room_rad}"
    if key not in setups:
        setups[key] = Setup(scene, j1_room_rad)
    return setups[key]


def fk_grasp(wam, q: np.ndarray) -> np.ndarray:
    model = wam.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[model.getFrameId(GRASP_FRAME)].homogeneous.copy()


def max_tilt_dense(wam, path: np.ndarray, T_grasp_object: np.ndarray) -> float:
    """Largest angle [rad] between the object's z axis and world z, every DENSE_RAD."""
    worst = 0.0
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / DENSE_RAD))
        for s in np.arange(n + 1) / n:
            z = (fk_grasp(wam, a + s * (b - a)) @ T_grasp_object)[:3, 2]
            worst = max(worst, math.acos(max(-1.0, min(1.0, z[2]))))
    return worst


# ----------------------------------------------------------------------------- constraint

def test_tilt_gradient_matches_finite_differences(setups):
    s = get(setups, "kettle_counter")
    held = held_object(s.ctx.wam, s.ctx.scene, s.obj, s.q_grasp, s.obj.T_world_object(s.theta))
    up = UprightConstraint(s.ctx.wam, held.T_grasp_object, s.obj.upright_tolerance_rad)
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in rng.uniform(s.ctx.wam.q_lower, s.ctx.wam.q_upper, size=(20, 7)):
        tilt, grad = up.tilt_and_gradient(q)
        assert tilt == pytest.approx(up.tilt(q), abs=1e-12)
        fd = np.array([(up.tilt(q + h * e) - up.tilt(q - h * e)) / (2 * h) for e in np.eye(7)])
        np.testing.assert_allclose(grad, fd, atol=1e-6)
        f, J = up.excess_and_jacobian(q)
        if f > 0.0:  # outside the inner tolerance the excess has the tilt's gradient
            np.testing.assert_allclose(J, fd, atol=1e-6)
        else:
            assert not J.any()


def test_projection_lands_inside_the_tolerance_and_limits(setups):
    s = get(setups, "skillet_counter")
    held = held_object(s.ctx.wam, s.ctx.scene, s.obj, s.q_grasp, s.obj.T_world_object(s.theta))
    up = UprightConstraint(s.ctx.wam, held.T_grasp_object, s.obj.upright_tolerance_rad)
    rng = np.random.default_rng(4)
    projected = 0
    for q in rng.uniform(s.ctx.wam.q_lower, s.ctx.wam.q_upper, size=(40, 7)):
        p = up.project(q, max_iterations=30)
        if p is None:
            continue
        projected += 1
        assert up.tilt(p) <= up.tolerance_inner_rad + 1e-8
        assert np.all(p >= s.ctx.wam.q_lower) and np.all(p <= s.ctx.wam.q_upper)
    assert projected >= 30
    assert np.array_equal(up.project(s.q_grasp), s.q_grasp)  # inside: unchanged


# ----------------------------------------------------------------------------- paths

@pytest.mark.parametrize("scene", SCENES)
def test_transport_path_is_upright_collision_free_and_ends_in_the_region(setups, scene):
    s = get(setups, scene)
    fractions = []
    r = s.plan(seed=0, progress=lambda f, text: fractions.append(f))
    assert_valid_transport(s, r)
    assert fractions and fractions[-1] == 1.0 and fractions == sorted(fractions)


def test_a_carry_across_the_wrist_singularity_walks_down_to_a_goal_near_its_end(setups):
    """skillet_counter's first target (J1 0.2 rad from its limit, q6 = 0.56 rad: the wrist
    near its singularity): the goals nearest to the start all keep q6 > 0, while the greedy
    carry passes q6 = 0 on its way over to the counter; it then walks down to a goal near
    where it arrived (q6 < 0) instead of handing the query to CBiRRT."""
    s = get(setups, "skillet_counter", j1_room_rad=0.0)
    assert 0.0 < s.q_grasp[5] < 1.0
    r = s.plan(seed=0)
    assert r.counts["greedy_carry"] == 1 and r.counts["attempts"] == 1
    assert r.q_goal[5] < 0.0  # across the wrist singularity from the start
    assert_valid_transport(s, r)


def test_nearest_goals_are_the_valid_ones_by_branch_then_distance(setups):
    s = get(setups, "kettle_counter")
    rng = np.random.default_rng(3)
    Q = rng.uniform(s.ctx.wam.q_lower, s.ctx.wam.q_upper, (300, 7))
    is_valid = dict(zip(map(bytes, Q), rng.random(len(Q)) < 0.6))
    q_ref = Q[7]
    kept = nearest_goals(s.ctx, Q, lambda q: is_valid[bytes(q)], q_ref, 25)
    stretch = elbow_stretch_rad(s.ctx.ik.params)

    def key(q):  # (IK-branch changes from q_ref, joint-space distance)
        changes = (q[1] >= 0) != (q_ref[1] >= 0), (q[3] >= stretch) != (q_ref[3] >= stretch), \
            (q[5] >= 0) != (q_ref[5] >= 0)
        return sum(changes), float(np.linalg.norm(q - q_ref))

    assert len(kept) == 25 and all(is_valid[bytes(q)] for q in kept)
    keys = [key(q) for q in kept]
    assert keys == sorted(keys)
    left = [key(q) for q in Q if is_valid[bytes(q)] and not any(np.array_equal(q, k) for k in kept)]
    assert min(left) >= keys[-1]
    assert nearest_goals(s.ctx, Q, lambda q: False, q_ref, 25).shape == (0, 7)


def assert_valid_transport(s: Setup, r) -> None:
    """Everything a transport path must be, checked without the planner's code."""
    tol = s.obj.upright_tolerance_rad
    wam, path = s.ctx.wam, r.path
    assert path.shape[1] == 7 and len(path) >= 2
    assert np.array_equal(path[0], s.q_grasp)
    assert np.array_equal(path[-1], r.q_goal)
    # The grasp holds the object where it stands.
    np.testing.assert_allclose(fk_grasp(wam, s.q_grasp) @ r.T_grasp_object,
                               s.obj.T_world_object(s.theta), atol=1e-9)
    # Upright everywhere (own FK), and the planner's own figure agrees.
    worst = max_tilt_dense(wam, path, r.T_grasp_object)
    assert worst <= tol + 1e-9, f"tilt {math.degrees(worst):.3f} deg > {math.degrees(tol)} deg"
    assert r.max_tilt_rad <= tol
    # In the destination region at the end.
    T_end = fk_grasp(wam, path[-1]) @ r.T_grasp_object
    np.testing.assert_allclose(T_end, r.T_world_object_goal, atol=1e-9)
    region = s.ctx.scene.destinations[s.destination].region
    assert np.all(np.abs(region.distance(T_end)) <= 1e-4), region.distance(T_end)
    # Lift: the first rows raise the object straight up.
    lift = np.array([fk_grasp(wam, q) @ r.T_grasp_object for q in path[:r.lift_points]])
    assert r.lift_points >= 2
    np.testing.assert_allclose(lift[:, :2, 3], lift[:1, :2, 3].repeat(len(lift), 0), atol=1e-6)
    assert np.all(np.diff(lift[:, 2, 3]) > 0.0)
    # Set down the held clearance above the destination surface, not onto it.
    surface = s.ctx.scene.box(s.ctx.scene.destinations[s.destination].surface)
    assert T_end[2, 3] - surface.top_z >= HELD_CLEARANCE_M
    # Independent checks: limits, steps, collisions (coal) and the transport validator, which
    # also holds the held object to the clearance after the lift (python-fcl distances).
    assert pv.check_limits(path, wam) == []
    assert pv.check_continuity(path, max_step_rad=0.05 + 1e-9) == []
    assert pv.check_collision_free(path, wam, s.ctx.scene, preshape="closed",
                                   object_name=s.obj.name, T_grasp_object=r.T_grasp_object) == []
    assert pv.check_transport(path, wam, s.ctx.scene, s.obj.name, r.T_grasp_object,
                              s.destination, tol, theta_start=s.theta,
                              lift_points=r.lift_points) == []
    # The clearance itself, every 0.0025 rad, with no allowance: >= 5 mm after the lift, and
    # the lift as the referee would infer it (no lift_points given) is the planner's.
    m = measure_held_clearance(path, wam, s.ctx.scene, s.obj.name, r.T_grasp_object,
                               lift_points=r.lift_points)
    assert m.min_after_lift_m >= HELD_CLEARANCE_M, m
    assert m.min_m >= -1e-9, m  # resting on the support at the grasp, penetrating nowhere
    assert measure_held_clearance(path, wam, s.ctx.scene, s.obj.name,
                                  r.T_grasp_object).lift_points == r.lift_points
    # A fresh python-fcl checker (not the planner's cached one) at every 0.01 rad: the lift's
    # segments with the object resting, every later one carried.
    fresh = CollisionChecker(wam, s.ctx.scene, "closed")
    held = held_object(s.ctx.wam, s.ctx.scene, s.obj, s.q_grasp, s.obj.T_world_object(s.theta))
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        carried = i + 1 >= r.lift_points
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / 0.01))
        for t in np.arange(n + 1) / n:
            assert fresh.is_valid_fcl(a + t * (b - a), held=held, carried=carried), (i, t)


def test_the_dense_check_uses_the_lift_rule_on_the_lift_only(setups):
    """The planned path verifies again with its lift under the resting rule; handed to the
    verification with no lift (every segment carried), its first point, the object resting on
    its support, fails the clearance and no repair can move a path's start."""
    s = get(setups, "skillet_counter")
    r = s.plan(seed=0)
    checker = CollisionChecker(s.ctx.wam, s.ctx.scene, "closed")
    held = held_object(s.ctx.wam, s.ctx.scene, s.obj, s.q_grasp, s.obj.T_world_object(s.theta))
    up = UprightConstraint(s.ctx.wam, held.T_grasp_object, s.obj.upright_tolerance_rad)

    def run(lift_rows: int):
        return verified_path(
            r.path, up, lambda q: checker.is_valid(q, held=held, carried=True), 0.05, 0.01,
            np.random.default_rng(0), lambda: False, near=checker.near_obstacle,
            lift_rows=lift_rows, lift_valid=lambda q: checker.is_valid(q, held=held))

    checked = run(r.lift_points)
    assert checked is not None
    path, _, repairs, lift_points = checked
    assert repairs == 0 and lift_points == r.lift_points
    np.testing.assert_array_equal(path, r.path)
    assert run(1) is None


def test_a_lift_too_low_to_clear_the_support_is_refused(setups):
    """A 2 mm lift leaves the object inside the 5 mm clearance of its support: the carry
    cannot start (the resting rule ends with the lift)."""
    s = get(setups, "kettle_counter")
    with pytest.raises(PlanningError) as err:
        s.plan(config=TransportConfig(lift_height_m=0.002))
    assert err.value.code == ErrorCode.START_IN_COLLISION
    assert "held clearance" in err.value.reason and "5 mm" in err.value.reason


def test_transport_is_deterministic_per_seed(setups):
    s = get(setups, "skillet_counter")
    config = TransportConfig(greedy_carry=False)  # CBiRRT, the randomized part, plans
    a, b = s.plan(seed=5, config=config), s.plan(seed=5, config=config)
    assert a.counts["greedy_carry"] == 0
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.T_grasp_object, b.T_grasp_object)


def test_shared_checker_preshape_is_left_alone(setups):
    s = get(setups, "kettle_counter")
    before = s.ctx.checker.hand_preshape
    s.plan(seed=1)
    assert s.ctx.checker.hand_preshape == before
    assert s.ctx.holding_checker.hand_preshape == "closed"
    assert s.ctx.holding_checker is s.ctx.holding_checker


# ----------------------------------------------------------------------------- failures

def test_unknown_destination_lists_the_valid_ones(setups):
    s = get(setups, "kettle_counter")
    with pytest.raises(PlanningError) as err:
        s.plan(destination="moon")
    assert err.value.code == ErrorCode.UNKNOWN_DESTINATION and err.value.stage == "transport"
    assert "counter" in err.value.reason


@pytest.mark.parametrize("tol", [0.0, -0.1, math.pi / 2, math.radians(95.0), math.nan])
def test_tolerance_outside_zero_to_ninety_degrees_is_rejected(tol):
    with pytest.raises(PlanningError) as err:
        TransportConfig(tolerance_rad=tol)
    assert err.value.code == ErrorCode.INVALID_GOAL and err.value.stage == "transport"


def test_bad_starts_are_typed(setups):
    s = get(setups, "kettle_counter")
    T = s.obj.T_world_object(s.theta)
    tilted = T @ np.array([[1, 0, 0, 0], [0, math.cos(0.3), -math.sin(0.3), 0],
                           [0, math.sin(0.3), math.cos(0.3), 0], [0, 0, 0, 1.0]])
    with pytest.raises(PlanningError) as err:
        s.plan(T_world_object=tilted)
    assert err.value.code == ErrorCode.INVALID_GOAL and "tilted" in err.value.reason
    sunk = T.copy()
    sunk[2, 3] -= 0.05  # the held object 5 cm into its support
    with pytest.raises(PlanningError) as err:
        s.plan(T_world_object=sunk)
    assert err.value.code == ErrorCode.START_IN_COLLISION
    q_out = s.q_grasp.copy()
    q_out[3] = s.ctx.wam.q_upper[3] + 0.1
    with pytest.raises(PlanningError) as err:
        plan_transport(s.ctx, q_out, s.obj.name, s.theta)
    assert err.value.code == ErrorCode.START_OUT_OF_LIMITS


def _moved_destination(s: Setup, dxyz) -> PlanningContext:
    dest = s.ctx.scene.destinations[s.destination]
    T0 = np.array(dest.region.T0_w)
    T0[:3, 3] += dxyz
    region = TaskSpaceRegion(T0, dest.region.Tw_e, dest.region.bounds, dest.region.name)
    scene = dataclasses.replace(s.ctx.scene, destinations={
        s.destination: Destination(dest.name, region, dest.surface)})
    return PlanningContext.from_scene(scene)


def test_destination_out_of_reach_is_goal_unreachable(setups):
    s = get(setups, "kettle_counter")
    ctx = _moved_destination(s, [3.0, 0.0, 0.0])
    with pytest.raises(PlanningError) as err:
        plan_transport(ctx, s.q_grasp, s.obj.name, s.theta)
    assert err.value.code == ErrorCode.GOAL_UNREACHABLE


def test_destination_inside_the_counter_is_goal_in_collision(setups):
    s = get(setups, "kettle_counter")
    ctx = _moved_destination(s, [0.0, 0.0, -0.15])
    with pytest.raises(PlanningError) as err:
        plan_transport(ctx, s.q_grasp, s.obj.name, s.theta)
    assert err.value.code == ErrorCode.GOAL_IN_COLLISION


def test_time_limit_and_cancel(setups, monkeypatch):
    s = get(setups, "skillet_cabinet")
    with pytest.raises(PlanningError) as err:
        s.plan(config=TransportConfig(time_limit_s=1e-3))
    assert err.value.code == ErrorCode.TIMEOUT and "limit" in err.value.reason
    with pytest.raises(PlanningCanceled) as err:
        s.plan(should_stop=lambda: True)
    assert err.value.code == ErrorCode.CANCELED
    # A cancel while CBiRRT runs: the stop turns true once the search has been entered (a
    # deadline would race the search, which often takes under 0.3 s now). In skillet_cabinet
    # the greedy carry does not reach the goals inside the cabinet, so CBiRRT runs.
    import pregrasp_planner.planners.transport.planner as transport_planner
    entered: list[bool] = []
    search = transport_planner.cbirrt

    def tracked(*args, **kwargs):
        entered.append(True)
        return search(*args, **kwargs)

    monkeypatch.setattr(transport_planner, "cbirrt", tracked)
    with pytest.raises(PlanningCanceled):
        s.plan(seed=0, should_stop=lambda: bool(entered))
    assert entered


def test_a_cancel_inside_the_poll_interval_is_seen_at_the_next_phase():
    """The search loops ask should_stop at most every 50 ms; a cancel that comes after the
    last ask and before the search ends (CI saw it: a CBiRRT of under 50 ms) must still stop
    the query at the next phase boundary, not let it return a path."""
    from pregrasp_planner.planners.transport.planner import _Query
    canceled = [False]
    asked: list[bool] = []

    def should_stop() -> bool:
        asked.append(canceled[0])
        return canceled[0]

    query = _Query(time.perf_counter(), 60.0, should_stop, None)
    assert not query.stop() and asked == [False]
    query.next_poll = math.inf  # the clock stays inside the poll interval (no timing here)
    canceled[0] = True
    assert not query.stop() and asked == [False]  # inside the interval: not asked again
    with pytest.raises(PlanningCanceled):
        query.report(0.8, "path found")
    assert asked == [False, True]
