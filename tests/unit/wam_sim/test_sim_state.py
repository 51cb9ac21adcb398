"""Unit tests of the ROS-free simulator core (wam_sim.sim_state, wam_sim.trajectory_validation):
validation, interpolation, object coupling. No ROS graph; only the generated message module
for the code mirror."""
from __future__ import annotations

import math
from re import escape as re_escape

import numpy as np
import pytest

from wam_description.error_codes import ErrorCode
from wam_description.models import load_wam
from wam_description.scene import load_scene
from wam_sim.sim_state import (CAGED, FIXTURED, FREE, CouplingRequest, ObjectSpec, SimState,
                               build_sim_state)
from wam_sim.trajectory_validation import (ArmLimits, RawPoint, SimError, check_configuration,
                                           validate_trajectory)

ARM = tuple(f"wam_j{i}" for i in range(1, 8))
# A configuration with the hand 0.27 m from the kettle's pivot axis, so J1 sweeps it around.
Q_REACH = np.array([math.pi, -0.9, 0.0, 1.2, 0.0, 0.5, 0.0])
# The grasp frame (within 1 mm) at the centre of the kettle's handle, where it may cage or hold it
# (an IK solution of the power region's centre, the kettle where scripts/layout_scenes puts it).
Q_HANDLE = np.array([5.3168, 0.8291, -2.55, 1.7569, -0.4909, 1.5888, -2.141])


@pytest.fixture(scope="module")
def scene():
    return load_scene("kettle_counter")


@pytest.fixture(scope="module")
def wam(scene):
    return load_wam(scene.robot_base_pose)


@pytest.fixture()
def sim(wam, scene) -> SimState:
    return build_sim_state(wam, scene, Q_REACH)


@pytest.fixture()
def sim_at_handle(wam, scene) -> SimState:
    return build_sim_state(wam, scene, Q_HANDLE)


def _pts(*rows: tuple[float, list[float], list[float]] | tuple[float, list[float]]) -> list[RawPoint]:
    return [RawPoint(r[0], list(r[1]), list(r[2]) if len(r) > 2 else []) for r in rows]


def _moved(q: np.ndarray, j: int, dq: float) -> list[float]:
    out = np.array(q, dtype=float)
    out[j] += dq
    return out.tolist()


def test_error_codes_mirror_the_message_constants() -> None:
    msg = pytest.importorskip("pregrasp_msgs.msg")
    action = pytest.importorskip("pregrasp_msgs.action")
    constants = {name: getattr(msg.ErrorCode, name) for name in dir(msg.ErrorCode)
                 if name.isupper() and isinstance(getattr(msg.ErrorCode, name), int)}
    assert {code.name: code.value for code in ErrorCode} == constants
    for c in CouplingRequest:
        assert getattr(action.ExecuteTrajectory.Goal, f"COUPLING_{c.name}") == c.value


# ----------------------------------------------------------------------------- validation

def _case(sim: SimState, name: str):
    """(joint_names, points, kwargs) of one invalid goal; q0 = current state."""
    q0, vmax = sim.q.tolist(), sim.limits.v_max
    ok = _moved(q0, 0, 0.1)
    cases = {
        "missing_joint": (list(ARM[:6]), _pts((0.0, q0[:6])), ErrorCode.INVALID_JOINTS,
                          "missing ['wam_j7']"),
        "duplicate_joint": (list(ARM[:6]) + ["wam_j1"], _pts((0.0, q0)), ErrorCode.INVALID_JOINTS,
                            "duplicated ['wam_j1']"),
        "unknown_joint": (list(ARM[:6]) + ["bh_j11"], _pts((0.0, q0)), ErrorCode.INVALID_JOINTS,
                          "unknown ['bh_j11']"),
        "short_point": (list(ARM), _pts((0.0, q0), (1.0, ok[:6])), ErrorCode.INVALID_TRAJECTORY,
                        "point 1: 6 positions"),
        "bad_velocity_count": (list(ARM), _pts((0.0, q0, [0.0] * 3)),
                               ErrorCode.INVALID_TRAJECTORY, "point 0: 7 positions and 3 velocities"),
        "nan_position": (list(ARM), _pts((0.0, q0), (1.0, _moved(ok, 2, math.nan))),
                         ErrorCode.INVALID_TRAJECTORY, "point 1: wam_j3 position is nan"),
        "inf_velocity": (list(ARM), _pts((0.0, q0, [0.0] * 6 + [math.inf])),
                         ErrorCode.INVALID_TRAJECTORY, "point 0: wam_j7 velocity is inf"),
        "time_not_increasing": (list(ARM), _pts((0.0, q0), (1.0, ok), (1.0, ok)),
                                ErrorCode.INVALID_TRAJECTORY, "point 2: time_from_start 1.000000 s "
                                "is not after point 1"),
        "negative_time": (list(ARM), _pts((-0.5, q0)), ErrorCode.INVALID_TRAJECTORY,
                          "point 0: time_from_start -0.5 s"),
        "position_limit": (list(ARM), _pts((0.0, q0), (5.0, _moved(q0, 3, 3.2 - q0[3]))),
                           ErrorCode.LIMIT_VIOLATION, "point 1: wam_j4 position 3.2000 rad is "
                           "outside [-0.9000, 3.1000] rad"),
        "waypoint_velocity": (list(ARM), _pts((0.0, q0), (1.0, ok, _moved([0.0] * 7, 1, 0.8))),
                              ErrorCode.LIMIT_VIOLATION, "point 1: wam_j2 velocity 0.8000 rad/s "
                              "exceeds the limit 0.7500 rad/s"),
        "segment_velocity": (list(ARM), _pts((0.0, q0), (0.1, _moved(q0, 0, 0.1))),
                             ErrorCode.LIMIT_VIOLATION, f"point 0 -> point 1: wam_j1 moves 0.1000 "
                             f"rad in 0.1000 s = 1.0000 rad/s, over the limit {vmax[0]:.4f}"),
        "approach_velocity": (list(ARM), _pts((0.01, _moved(q0, 0, 0.04))),
                              ErrorCode.LIMIT_VIOLATION, "current state -> point 0: wam_j1 moves"),
        "start_mismatch": (list(ARM), _pts((0.0, _moved(q0, 4, 0.3))),
                           ErrorCode.TRAJECTORY_START_MISMATCH, "point 0: wam_j5 starts at 0.3000 "
                           "rad but the arm is at 0.0000 rad (|diff| 0.3000 > tolerance 0.0500"),
        "start_jump": (list(ARM), _pts((0.0, _moved(q0, 4, 0.01)), (1.0, _moved(q0, 4, 0.02))),
                       ErrorCode.TRAJECTORY_START_MISMATCH, "point 0 at t = 0 s: wam_j5 is 0.01 "
                       "rad from the arm (0.0000 rad), an instant jump"),
    }
    return cases[name]


@pytest.mark.parametrize("name", [
    "missing_joint", "duplicate_joint", "unknown_joint", "short_point", "bad_velocity_count",
    "nan_position", "inf_velocity", "time_not_increasing", "negative_time", "position_limit",
    "waypoint_velocity", "segment_velocity", "approach_velocity", "start_mismatch", "start_jump"])
def test_invalid_trajectory_has_specific_code_and_message(sim: SimState, name: str) -> None:
    names, points, code, text = _case(sim, name)
    with pytest.raises(SimError) as err:
        sim.prepare(names, points, "", "", 0, 0.0)
    assert err.value.code == code
    assert text in err.value.message
    assert sim.trajectory is None   # prepare has no side effects


@pytest.mark.parametrize("kwargs,code,text", [
    (dict(hand_preshape="fist"), ErrorCode.INVALID_GOAL, "unknown hand_preshape 'fist'"),
    (dict(object_name="teapot", coupling=2), ErrorCode.UNKNOWN_OBJECT,
     "unknown object 'teapot'; scene objects: ['kettle']"),
    (dict(coupling=2), ErrorCode.INVALID_GOAL, "coupling 2 needs an object_name"),
    (dict(object_name="kettle", coupling=7), ErrorCode.INVALID_GOAL, "coupling 7 is not one of"),
    (dict(hand_preshape="open", start_tolerance_rad=-1.0), ErrorCode.INVALID_GOAL,
     "start_tolerance_rad -1.0"),
    (dict(hand_preshape="open", start_tolerance_rad=100.0), ErrorCode.INVALID_GOAL,
     "start_tolerance_rad 100.0 must be in [0, MAX_START_TOLERANCE_RAD = 0.2] rad"),
    (dict(), ErrorCode.INVALID_GOAL, "empty goal"),
])
def test_invalid_goal_fields(sim: SimState, kwargs: dict, code: ErrorCode, text: str) -> None:
    args = dict(hand_preshape="", object_name="", coupling=0, start_tolerance_rad=0.0) | kwargs
    with pytest.raises(SimError) as err:
        sim.prepare([], [], **args)
    assert err.value.code == code and text in err.value.message


def test_hand_only_goal_needs_no_points(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    plan = sim.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0)
    assert plan.trajectory is None
    sim.apply(plan)
    assert sim.hand_preshape == "closed" and sim.moving
    assert sim.advance(sim.motion_duration_s)  # the closing takes time (the test below)
    assert sim.objects["kettle"].coupling == FIXTURED
    np.testing.assert_array_equal(sim.hand_q, sim.hand_preshapes["closed"])


def test_velocity_slack_and_custom_start_tolerance(sim: SimState) -> None:
    q0 = sim.q.tolist()
    v_max = float(sim.limits.v_max[0])

    def with_j1_velocity(v: float) -> list[RawPoint]:
        return _pts((0.0, q0), (1.0, _moved(q0, 0, 0.2), _moved([0.0] * 7, 0, v)))

    # Time parameterizers round: 0.9 % over the limit is within the 1 % slack, 1.1 % is not.
    traj = sim.prepare(list(ARM), with_j1_velocity(1.009 * v_max), "", "", 0, 0.0).trajectory
    assert traj is not None and traj.velocities[1, 0] == 1.009 * v_max
    with pytest.raises(SimError) as err:
        sim.prepare(list(ARM), with_j1_velocity(1.011 * v_max), "", "", 0, 0.0)
    assert err.value.code == ErrorCode.LIMIT_VIOLATION and "wam_j1 velocity" in err.value.message
    # 0.15 rad off the current state at t = 1 s: rejected with the default tolerance
    # (0 = default, 0.05 rad), accepted with a goal's own 0.2 rad (reached from the current
    # state within the velocity limits); the same point at t = 0 s would be a jump.
    far = _moved(q0, 2, 0.15)
    with pytest.raises(SimError) as err:
        sim.prepare(list(ARM), _pts((1.0, far)), "", "", 0, 0.0)
    assert err.value.code == ErrorCode.TRAJECTORY_START_MISMATCH
    traj = sim.prepare(list(ARM), _pts((1.0, far)), "", "", 0, 0.2).trajectory
    assert traj is not None
    np.testing.assert_array_equal(traj.positions[0], q0)
    np.testing.assert_array_equal(traj.positions[1], far)
    with pytest.raises(SimError, match="an instant jump") as err:
        sim.prepare(list(ARM), _pts((0.0, far)), "", "", 0, 0.2)
    assert err.value.code == ErrorCode.TRAJECTORY_START_MISMATCH


def test_start_tolerance_never_allows_a_jump(sim: SimState) -> None:
    """issue 14: start_tolerance_rad 100 and a first point 1.5 rad away at t = 0 jumped."""
    far = _moved(sim.q.tolist(), 0, 1.5)
    for tol, text in [(100.0, "MAX_START_TOLERANCE_RAD"), (0.2, "tolerance 0.2000")]:
        with pytest.raises(SimError, match=text.replace("[", r"\[")) as err:
            sim.prepare(list(ARM), _pts((0.0, far)), "", "", 0, tol)
        assert err.value.code in (ErrorCode.INVALID_GOAL, ErrorCode.TRAJECTORY_START_MISMATCH)
    assert sim.trajectory is None


def test_reorders_joint_names(sim: SimState) -> None:
    names = list(reversed(ARM))
    q0 = sim.q
    target = q0 + np.linspace(0.01, 0.07, 7)
    traj = sim.prepare(names, _pts((0.0, q0[::-1].tolist()), (1.0, target[::-1].tolist())),
                       "", "", 0, 0.0).trajectory
    np.testing.assert_array_equal(traj.positions[-1], target)


# ----------------------------------------------------------------------------- interpolation

def test_interpolation_hits_waypoints_exactly(sim: SimState) -> None:
    q0 = sim.q
    qs = [q0, q0 + 0.1, q0 + 0.3, q0 + 0.35]
    vs = [np.zeros(7), np.full(7, 0.2), None, np.zeros(7)]   # Hermite, then linear segments
    points = [RawPoint(t, q.tolist(), [] if v is None else v.tolist())
              for t, q, v in zip([0.0, 0.7, 1.5, 2.0], qs, vs)]
    traj = validate_trajectory(list(ARM), points, q0, np.zeros(7), sim.limits)
    for t, q, v in zip([0.0, 0.7, 1.5, 2.0], qs, vs):
        pos, vel = traj.sample(t)
        np.testing.assert_array_equal(pos, q)
        if v is not None and t < 0.7:
            np.testing.assert_allclose(vel, v, atol=1e-12)
    # linear segment 1.5 -> 2.0 s (point 2 has no velocities): midpoint, constant speed
    pos, vel = traj.sample(1.75)
    np.testing.assert_allclose(pos, q0 + 0.325)
    np.testing.assert_allclose(vel, np.full(7, 0.1))
    # Hermite segment: velocity at the end matches the given one
    _, vel = traj.sample(0.7 - 1e-9)
    np.testing.assert_allclose(vel, 0.2, atol=1e-6)
    pos, vel = traj.sample(10.0)
    np.testing.assert_array_equal(pos, qs[-1])
    np.testing.assert_array_equal(vel, np.zeros(7))


def test_first_point_after_zero_starts_from_current_state(sim: SimState) -> None:
    q0 = sim.q.copy()
    target = q0 + 0.03
    traj = validate_trajectory(list(ARM), _pts((1.0, target.tolist())), q0, np.zeros(7),
                               sim.limits)
    np.testing.assert_array_equal(traj.sample(0.0)[0], q0)
    np.testing.assert_allclose(traj.sample(0.5)[0], q0 + 0.015)
    np.testing.assert_array_equal(traj.sample(1.0)[0], target)


def test_hold_stops_the_arm(sim: SimState) -> None:
    q0 = sim.q.tolist()
    sim.apply(sim.prepare(list(ARM), _pts((0.0, q0), (2.0, _moved(q0, 0, 1.0))), "", "", 0, 0))
    sim.advance(1.0)
    q_mid = sim.q.copy()
    sim.hold()
    assert sim.trajectory is None and not sim.qd.any()
    assert sim.advance(1.5)
    np.testing.assert_array_equal(sim.q, q_mid)


def test_check_configuration(sim: SimState) -> None:
    assert check_configuration(Q_REACH.tolist(), sim.limits).shape == (7,)
    for q, text in [([math.pi] + [0.0] * 5, "needs 7 values"),
                    ([math.pi] + [0.0] * 5 + [math.nan], "wam_j7 is nan"),
                    ([math.pi, 2.5] + [0.0] * 5, "wam_j2 = 2.5000 rad is outside"),
                    ([0.0] * 7, "wam_j1 = 0.0000 rad is outside")]:  # HERB's J1 stop
        with pytest.raises(ValueError, match=text.replace("[", r"\[")):
            check_configuration(q, sim.limits)


# ----------------------------------------------------------------------------- coupling

def _phi(sim: SimState, pivot: np.ndarray) -> float:
    p = sim.hand_pose()[:2, 3] - pivot
    return math.atan2(p[1], p[0])


def test_coupling_needs_the_hand_at_the_handle(sim: SimState) -> None:
    """issue 14: 'hand closed, object fixtured' with the hand far away made the kettle fly."""
    kettle = sim.objects["kettle"]
    assert kettle.hand_to_handle_m(sim.hand_pose()) > 0.2
    for coupling in (CouplingRequest.CAGED, CouplingRequest.FIXTURED):
        with pytest.raises(SimError, match="over MAX_COUPLING_DISTANCE_M = 0.05 m") as err:
            sim.prepare([], [], "closed", "kettle", coupling, 0.0)
        assert err.value.code == ErrorCode.INVALID_GOAL
    assert kettle.coupling == FREE
    sim.apply(sim.prepare([], [], "open", "kettle", CouplingRequest.FREE, 0.0))  # release: anywhere


def test_caged_object_follows_the_hand_about_its_pivot(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    kettle = sim.objects["kettle"]
    pivot, theta0, T0 = kettle.pivot_xy_world().copy(), kettle.theta_rad, kettle.T_world_object.copy()
    # sweep J1 from -1.4 to +0.4 rad and back (the hand swings around the pivot; J1 = 5.32 is
    # 0.42 rad below its upper limit)
    q0 = sim.q.tolist()
    a, b = _moved(q0, 0, -1.4), _moved(q0, 0, 0.4)
    _cage_first(sim)  # so that the arm starts at once
    sim.apply(sim.prepare(list(ARM), _pts((0.0, q0), (2.0, a), (5.0, b), (7.0, q0)), "",
                          "kettle", CouplingRequest.CAGED, 0.0))
    phi0 = _phi(sim, pivot)
    assert kettle.coupling == CAGED
    span = []
    for t in np.linspace(0.0, 7.0, 281):
        sim.advance(float(t))
        d_phi = math.remainder(_phi(sim, pivot) - phi0, 2 * math.pi)
        assert kettle.theta_rad - theta0 == pytest.approx(d_phi, abs=1e-9)
        span.append(d_phi)
        # the pose is the start pose rotated about the (fixed) pivot axis
        np.testing.assert_allclose(kettle.pivot_xy_world(), pivot, atol=1e-12)
        R = kettle.T_world_object[:3, :3] @ T0[:3, :3].T
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(d_phi, abs=1e-9)
        assert kettle.T_world_object[2, 3] == pytest.approx(T0[2, 3])
    assert max(span) - min(span) > 0.5   # the sweep really turned the object
    assert kettle.theta_rad == pytest.approx(theta0, abs=1e-9)   # back where it started


def _circle_sim(radius: float = 0.3) -> SimState:
    """A fake 'arm' whose J1 carries the hand on a circle about the pivot (0.5, 0.5)."""
    limits = ArmLimits(ARM, np.full(7, -20.0), np.full(7, 20.0), np.full(7, 10.0))

    def fk(q: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = [0.5 + radius * math.cos(q[0]), 0.5 + radius * math.sin(q[0]), 1.0 + q[1]]
        return T

    handle = np.array([[0.5 + radius, 0.5, 1.0], [0.5 + radius, 0.5, 1.0]])   # the hand at q = 0
    spec = ObjectSpec("cup", np.eye(4), np.array([0.5, 0.5]), 0.0, handle)
    return SimState(limits, ["f1"], {"open": np.zeros(1)}, fk, [spec], np.zeros(7))


def test_caged_angle_unwraps_over_full_turns() -> None:
    sim = _circle_sim()
    sim.apply(sim.prepare(list(ARM), _pts((0.0, [0.0] * 7), (4.0, [4 * math.pi] + [0.0] * 6)), "",
                          "cup", CouplingRequest.CAGED, 0.0))
    for t in np.linspace(0.0, 4.0, 401):
        sim.advance(float(t))
    assert sim.objects["cup"].theta_rad == pytest.approx(4 * math.pi, abs=1e-9)


def test_fixtured_object_keeps_its_pose_in_the_hand(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    kettle = sim.objects["kettle"]
    sim.apply(sim.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0))
    sim.advance(sim.motion_duration_s)
    T_hand_obj = np.linalg.inv(sim.hand_pose()) @ kettle.T_world_object
    rng = np.random.default_rng(3)
    lo, hi = sim.limits.q_lower, sim.limits.q_upper
    waypoints = [sim.q] + [rng.uniform(lo + 0.2, hi - 0.2) for _ in range(3)]
    t, points = 0.0, []
    for k, q in enumerate(waypoints):
        if k:
            t += float(np.max(np.abs(q - waypoints[k - 1]) / sim.limits.v_max)) + 0.1
        points.append(RawPoint(t, q.tolist()))
    sim.apply(sim.prepare(list(ARM), points, "", "", 0, 0.0))
    for tt in np.linspace(0.0, t, 97):
        sim.advance(float(tt))
        np.testing.assert_allclose(np.linalg.inv(sim.hand_pose()) @ kettle.T_world_object,
                                   T_hand_obj, atol=1e-9)
        R = kettle.T_world_object[:3, :3]
        assert math.remainder(kettle.theta_rad - math.atan2(R[1, 0], R[0, 0]), 2 * math.pi) \
            == pytest.approx(0.0, abs=1e-9)
    # release: the object stays where it is while the arm moves on
    sim.apply(sim.prepare([], [], "open", "kettle", CouplingRequest.FREE, 0.0))
    T_put = kettle.T_world_object.copy()
    q = sim.q.tolist()
    sim.apply(sim.prepare(list(ARM), _pts((0.0, q), (1.0, _moved(q, 0, 0.3))), "", "", 0, 0.0))
    sim.advance(1.0)
    assert kettle.coupling == FREE
    np.testing.assert_array_equal(kettle.T_world_object, T_put)
    # the pivot axis moved with the object
    pivot = (T_put @ np.array([0.0, 0.0, 0.0, 1.0]))[:2]
    np.testing.assert_allclose(kettle.pivot_xy_world(), pivot, atol=1e-12)


# --- the hand moves at the fingers' speed (issue 13.2) and a caged object can follow the plan
# (issue 13.3)

def _finger_speeds(sim: SimState, t_end: float, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """(times, hand positions) advancing the active goal from 0 to t_end in n steps."""
    ts = np.linspace(0.0, t_end, n)
    qs = []
    for t in ts:
        sim.advance(float(t))
        qs.append(sim.hand_q.copy())
    return ts, np.array(qs)


def test_the_hand_closes_at_the_finger_speed_limit_then_holds(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    v_max = sim.hand_v_max_rad_s
    open_q, closed_q = sim.hand_preshapes["open"], sim.hand_preshapes["closed"]
    expected_s = float(np.max(np.abs(closed_q - open_q))) / v_max  # 1.75 rad / 2 rad/s
    sim.apply(sim.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0))
    assert sim.motion_duration_s == pytest.approx(expected_s) and sim.moving
    assert sim.objects["kettle"].coupling == FREE  # holds only once closed
    sim.advance(0.5 * expected_s)
    np.testing.assert_allclose(sim.hand_q, 0.5 * (open_q + closed_q), atol=1e-12)
    np.testing.assert_allclose(sim.velocities()[7:], (closed_q - open_q) / expected_s)
    ts, qs = _finger_speeds(sim, expected_s)
    speeds = np.abs(np.diff(qs, axis=0)) / np.diff(ts)[:, None]
    assert speeds.max() <= v_max * (1 + 1e-9) and speeds.max() > 0.99 * v_max
    assert not sim.moving and sim.objects["kettle"].coupling == FIXTURED
    np.testing.assert_array_equal(sim.hand_q, closed_q)
    assert not sim.velocities()[7:].any()


def _target(sim: SimState, **angles: float) -> tuple[list[str], list[float]]:
    """A hand target: 'open' with ``angles`` changed (joint name -> rad), in reversed order
    (the simulator orders by name)."""
    shape = dict(zip(sim.hand_joint_names, sim.hand_preshapes["open"])) | angles
    names = list(shape)[::-1]
    return names, [shape[n] for n in names]


def test_a_hand_target_closes_each_finger_to_its_own_angle_at_the_finger_speed(
        sim_at_handle: SimState) -> None:
    """A grasp's fingers stop where they touch the object (the reach's grasp_hand): the hand
    goes to those angles, the slowest joint at the finger speed limit, then the object is held."""
    sim = sim_at_handle
    names, angles = _target(sim, bh_j12=0.4, bh_j13=0.13, bh_j22=0.9, bh_j32=1.7, bh_j33=0.55)
    plan = sim.prepare([], [], "", "kettle", CouplingRequest.FIXTURED, 0.0, (),
                       (names, angles))
    sim.apply(plan)
    assert sim.motion_duration_s == pytest.approx(1.7 / sim.hand_v_max_rad_s)
    ts, qs = _finger_speeds(sim, sim.motion_duration_s)
    speeds = np.abs(np.diff(qs, axis=0)) / np.diff(ts)[:, None]
    assert speeds.max() <= sim.hand_v_max_rad_s * (1 + 1e-9)
    by_name = dict(zip(sim.hand_joint_names, sim.hand_q))
    assert by_name == pytest.approx(dict(zip(names, angles)), abs=0)
    assert sim.objects["kettle"].coupling == FIXTURED and sim.hand_preshape == ""


@pytest.mark.parametrize("change, text", [
    (lambda n, a: (n[:-1], a[:-1]), "must name each hand joint once"),
    (lambda n, a: (n, a[:-1]), "8 joint names but 7 positions"),
    (lambda n, a: (n[:-1] + ["bh_j99"], a), "must name each hand joint once"),
    (lambda n, a: (n, [math.nan] + a[1:]), "non-finite"),
    (lambda n, a: (n, [a[0] + 9.0] + a[1:]), "is outside"),
])
def test_bad_hand_targets_are_refused(sim_at_handle: SimState, change, text: str) -> None:
    names, angles = change(*_target(sim_at_handle, bh_j12=0.4))
    with pytest.raises(SimError) as err:
        sim_at_handle.prepare([], [], "", "kettle", CouplingRequest.FIXTURED, 0.0, (),
                              (names, angles))
    assert err.value.code == ErrorCode.INVALID_GOAL and text in err.value.message


def test_a_hand_target_and_a_preshape_together_are_refused(sim_at_handle: SimState) -> None:
    with pytest.raises(SimError, match="either hand_preshape"):
        sim_at_handle.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0, (),
                              _target(sim_at_handle, bh_j12=0.4))


def test_a_release_lets_go_before_the_hand_opens(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    sim.apply(sim.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0))
    sim.advance(10.0)
    sim.apply(sim.prepare([], [], "open", "kettle", CouplingRequest.FREE, 0.0))
    assert sim.objects["kettle"].coupling == FREE and sim.moving
    sim.advance(10.0)
    np.testing.assert_array_equal(sim.hand_q, sim.hand_preshapes["open"])


def test_the_arm_waits_for_the_hand(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    q0 = sim.q.tolist()
    plan = sim.prepare(list(ARM), _pts((0.0, q0), (1.0, _moved(q0, 0, 0.2))), "cage", "", 0, 0.0)
    sim.apply(plan)
    hand_s = sim.motion_duration_s - 1.0
    assert hand_s == pytest.approx(1.45 / sim.hand_v_max_rad_s)
    sim.advance(0.9 * hand_s)
    np.testing.assert_array_equal(sim.q, q0)
    sim.advance(hand_s + 0.5)
    assert sim.q[0] == pytest.approx(q0[0] + 0.1)
    assert sim.advance(hand_s + 1.0) and not sim.moving


def test_a_canceled_close_stops_the_fingers_and_does_not_fixture(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    sim.apply(sim.prepare([], [], "closed", "kettle", CouplingRequest.FIXTURED, 0.0))
    sim.advance(0.3)
    sim.hold()
    q_hand = sim.hand_q.copy()
    assert not sim.moving and not sim.velocities().any()
    assert sim.objects["kettle"].coupling == FREE
    assert 0.0 < q_hand.max() < sim.hand_preshapes["closed"].max()


def _cage_first(sim: SimState) -> None:
    sim.apply(sim.prepare([], [], "cage", "", 0, 0.0))
    sim.advance(10.0)


def test_a_caged_object_follows_its_planned_yaw(sim_at_handle: SimState) -> None:
    # The hand sweeps J1 by 0.3 rad; the plan turns the kettle by 0.25 rad (the planner's hand
    # slides in the cage): the object follows the plan, not the hand's angle, and ends where it
    # says. Linear in time between points.
    sim = sim_at_handle
    _cage_first(sim)
    kettle = sim.objects["kettle"]
    theta0, pivot = kettle.theta_rad, kettle.pivot_xy_world().copy()
    q0 = sim.q.tolist()
    points = _pts((0.0, q0), (1.0, _moved(q0, 0, 0.15)), (2.0, _moved(q0, 0, 0.3)))
    thetas = [theta0, theta0 + 0.1, theta0 + 0.25]
    sim.apply(sim.prepare(list(ARM), points, "", "kettle", CouplingRequest.CAGED, 0.0, thetas))
    sim.advance(0.5)
    assert kettle.theta_rad == pytest.approx(theta0 + 0.05, abs=1e-12)
    sim.advance(1.5)
    assert kettle.theta_rad == pytest.approx(theta0 + 0.175, abs=1e-12)
    sim.advance(2.0)
    assert kettle.theta_rad == pytest.approx(theta0 + 0.25, abs=1e-12) and not sim.moving
    np.testing.assert_allclose(kettle.pivot_xy_world(), pivot, atol=1e-12)
    R = kettle.T_world_object[:3, :3]
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(theta0 + 0.25, abs=1e-9)


def test_a_planned_yaw_is_refused_unless_it_fits(sim_at_handle: SimState) -> None:
    sim = sim_at_handle
    _cage_first(sim)
    theta0 = sim.objects["kettle"].theta_rad
    q0 = sim.q.tolist()
    points = _pts((0.0, q0), (1.0, _moved(q0, 0, 0.1)))
    cases = [
        ([theta0 + 0.01, theta0 + 0.1], "object_theta_rad starts at"),
        ([theta0], "one finite value per trajectory point (2), got 1"),
        ([theta0, math.nan], "one finite value per trajectory point"),
        # the plan turns the kettle away from the hand: 1 rad further than J1 moves it
        ([theta0, theta0 + 1.1], "a caged object cannot turn there"),
    ]
    for thetas, text in cases:
        with pytest.raises(SimError, match=re_escape(text)) as err:
            sim.prepare(list(ARM), points, "", "kettle", CouplingRequest.CAGED, 0.0, thetas)
        assert err.value.code == ErrorCode.INVALID_GOAL
    with pytest.raises(SimError, match="for a caged trajectory"):
        sim.prepare(list(ARM), points, "", "kettle", CouplingRequest.FREE, 0.0, [theta0] * 2)
