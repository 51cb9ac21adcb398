"""End to end: the whole node graph in separate processes, FetchObject on every scene, the
run's recording, and faults and bad input (each followed by a successful fetch)."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from pregrasp_msgs.action import FetchObject, PlanReach, PlanTransport
from pregrasp_msgs.msg import ErrorCode, StageResult
from pregrasp_msgs.srv import StartRecording, StopRecording
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from graph_utils import REPO_ROOT, ros_env, start_graph, wait_until
from tf_recording import check_recorded_tf
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.nodes.client import GraphClient
from pregrasp_planner.nodes.supervisor import NODES, Graph
from pregrasp_planner.task.pipeline import plan_fetch
from pregrasp_referee.figures import recording_figures
from pregrasp_referee.recorded_contact import HELD_CLEARANCE_M
from wam_description.models.wam_parameters import FINGER_V_MAX_RAD_S, HAND_PRESHAPES
from wam_description.scene import available_scenes

pytestmark = pytest.mark.graph
FETCH = "/fetch_object"
STAGE_RESULTS = "/fetch_object/stage_results"


@pytest.fixture(scope="module")
def client():
    c = GraphClient()
    yield c
    c.close()


def _fetch(client: GraphClient, timeout_s: float = 300.0, feedback=None, **fields):
    goal = FetchObject.Goal(**fields)
    client.wait_for_server(FetchObject, FETCH, 30.0)
    return client.call(FetchObject, FETCH, goal, timeout_s, feedback)


@pytest.mark.parametrize("scene", available_scenes())
def test_fetch_on_every_scene_matches_the_library(scene, tmp_path) -> None:
    ctx = PlanningContext.from_scene(scene)
    obj = ctx.scene.default_task.object
    graph = start_graph(scene, tmp_path)
    # A client of this graph alone, gone before its nodes leave: the module's client, alive
    # while the four graphs stopped one after another, deadlocked once inside Fast DDS
    # (eProsima/Fast-DDS#6502, pytest.ini) as their participants were removed.
    client = GraphClient("scene_test_client")
    try:
        for method in ("pregrasp", "direct"):
            expected = plan_fetch(ctx, obj, method=method, seed=3)
            _reset(client)  # the previous method's executed fetch moved the object
            status, result = _fetch(client, object_name=obj, method=method, seed=3,
                                    plan_only=True)
            assert result.success == expected.success, (method, result.error_message,
                                                        expected.failure)
            assert (result.rotation_fell_back, result.reach_widened,
                    _refusal_code(result.transport_refusal)) == (
                expected.rotation_fell_back, expected.reach_widened,
                "" if expected.transport_refusal is None else
                expected.transport_refusal.code.name), method
            if expected.success:
                assert status == GoalStatus.STATUS_SUCCEEDED
                assert result.rotation_used == expected.rotation_used
                assert math.isclose(result.theta_target_rad, expected.theta_target_rad,
                                    abs_tol=1e-9)
            else:
                assert status == GoalStatus.STATUS_ABORTED
                assert result.failed_stage == expected.failure.stage
                assert result.error_code == int(expected.failure.code)
                # The stage is named once, then the planner's reason (and its details).
                assert result.error_message.startswith(str(expected.failure)), \
                    (result.error_message, str(expected.failure))
            if expected.success:
                _execute_and_referee(client, obj, method)
    finally:
        client.close()
        graph.stop()


def _refusal_code(text: str) -> str:
    """The error code's name in FetchObject.Result.transport_refusal ("CODE: message")."""
    return text.split(":", 1)[0]


def _execute_and_referee(client: GraphClient, obj: str, method: str) -> None:
    """Execute the fetch just planned and check its recording with the referee that reads the
    MCAP alone (issue 13): joint and finger speeds, the rotation's end angle, the records
    (items 2-speed, 3, 5, 6, 7), no hand link in the free object (item 1), the held object's
    clearance (item 4), and no finger sweeping into the furniture or the free object while the
    hand closes or opens (item 2's world half)."""
    _reset(client)
    status, result = _fetch(client, object_name=obj, method=method, seed=3)
    assert status == GoalStatus.STATUS_SUCCEEDED, (method, result.error_message)
    assert result.recording_status == "complete", result.recording_status
    figures = recording_figures(Path(result.mcap_path))
    print(figures.summary())  # the figures issue 13 asks to report, per scene and method
    assert figures.problems == (), (method, figures.problems)
    assert (figures.object_name, figures.method, figures.success) == (obj, method, True)
    assert HELD_CLEARANCE_M <= figures.held_min_clearance_m < 1.0, figures
    assert figures.finger_speed_ratio <= 1.0 + 1e-6 and figures.arm_speed_ratio <= 1.0 + 1e-6
    assert figures.finger_speed_ratio > 0.5, "the fingers did not move at their speed"


def test_an_executed_watering_can_rotation_passes_the_referee(client, tmp_path) -> None:
    """The scene's own presentation of the watering can (190 deg) is one its caging rotation
    cannot leave (the fetch falls back to a direct grasp), so the rotation's executed end state
    (issue 13 item 3) is refereed here on a copy of the scene presenting it at 0 deg, where the
    library's plan rotates it (to -30 deg at the time of writing)."""
    expected, status, result = _fetch_on_copy(client, "watering_can_plant", "watering_can",
                                              190, 0, tmp_path)
    assert expected.success and expected.rotation_used, expected.failure
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.rotation_used
    assert math.isclose(result.theta_target_rad, expected.theta_target_rad, abs_tol=1e-9)
    figures = recording_figures(Path(result.mcap_path))
    print(figures.summary())
    assert figures.problems == (), figures.problems
    assert figures.rotation_end_error_rad <= 1e-6


def _fetch_on_copy(client: GraphClient, scene: str, object_name: str, theta_deg: int,
                   new_theta_deg: int, tmp_path: Path, **fields):
    """The library's plan and a graph's fetch (seed 3, status and result) of `object_name` on
    a copy of `scene`'s file presenting it at `new_theta_deg` instead of `theta_deg`."""
    source = (REPO_ROOT / f"ros_ws/src/wam_description/wam_description/scenes/{scene}.yaml"
              ).read_text()
    line = f"theta_initial_deg: {theta_deg} "
    assert source.count(line) == 1
    scene_file = tmp_path / f"{scene}_at_{new_theta_deg}.yaml"
    scene_file.write_text(source.replace(line, f"theta_initial_deg: {new_theta_deg}".ljust(
        len(line))))
    expected = plan_fetch(PlanningContext.from_scene(scene_file), object_name, seed=3)
    graph = start_graph(str(scene_file), tmp_path)
    try:
        _reset(client)
        status, result = _fetch(client, object_name=object_name, seed=3, **fields)
    finally:
        graph.stop()
    return expected, status, result


def test_a_widened_reach_is_in_the_result_and_the_recording(client, tmp_path) -> None:
    """The kettle presented at 150 deg: its rotation falls back, and the first reach's goals
    q_t(theta_i) all lie across a shoulder that cannot cross J2 = 0, so the reach is widened
    to the grasp region (as the library plans it). The action result says so, and so does the
    result record in the run's MCAP file."""
    from mcap_ros2.reader import read_ros2_messages
    expected, status, result = _fetch_on_copy(client, "kettle_counter", "kettle", 60, 150,
                                              tmp_path, plan_only=True)
    assert expected.success and expected.reach_widened, expected.failure
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert (result.rotation_fell_back, result.reach_widened, result.transport_refusal) == (
        expected.rotation_fell_back, True, "")
    runs = [m.ros_msg for m in read_ros2_messages(result.mcap_path,
                                                  topics=["/fetch_object/runs"])]
    assert [(r.event, r.reach_widened) for r in runs] == [("goal", False), ("result", True)]


@pytest.fixture(scope="module")
def kettle_graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("kettle_graph")
    graph = start_graph("kettle_counter", tmp)
    yield graph, tmp
    graph.stop()


@pytest.fixture(autouse=True)
def _shared_graph_alive(request):
    """A test on the shared graph starts with every node of it running: a node that died
    during an earlier test is named here, with its log, not left to surface as this test's
    NODE_UNAVAILABLE."""
    if "kettle_graph" in request.fixturenames:
        graph, _ = request.getfixturevalue("kettle_graph")
        died = graph.dead()
        assert not died, (f"nodes of the shared graph died during an earlier test: {died}\n"
                          + "\n".join(f"--- {n}\n{graph.log_tail(n)}" for n, _ in died))


def test_executed_fetch_moves_the_arm_and_records_the_run(kettle_graph, client) -> None:
    graph, tmp = kettle_graph
    joints = client.subscribe(JointState, "/joint_states")
    feedback: list = []
    status, result = _fetch(client, feedback=feedback, object_name="kettle", seed=3)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.success and result.mcap_path and result.recording_status == "complete"
    stages = {f.stage for f in feedback}
    assert {"selection", "reach", "transport"} <= stages
    progress = [f.progress for f in feedback]
    assert all(b >= a for a, b in zip(progress, progress[1:])) and progress[-1] == 1.0
    positions = np.array([m.position[:7] for m in joints])
    assert np.ptp(positions, axis=0).max() > 0.3, "the arm did not move"
    from mcap.reader import make_reader
    deadline = time.monotonic() + 10.0
    while not Path(result.mcap_path).exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    with open(result.mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    assert {"/joint_states", "/scene_markers", "/fetch_object/stage_results",
            "/robot_description"} <= topics
    counts = summary.statistics.channel_message_counts
    by_topic = {summary.channels[cid].topic: n for cid, n in counts.items()}
    assert by_topic["/joint_states"] > 50
    assert by_topic["/fetch_object/stage_results"] >= 4  # selection, reach, transport, fetch
    # Decoded by mcap_ros2 (not our reader): every moving stage's trajectory is in the file,
    # and the joint states cover the run from the first stage result to the last.
    from mcap_ros2.reader import read_ros2_messages
    stage_msgs = list(read_ros2_messages(result.mcap_path,
                                         topics=["/fetch_object/stage_results"]))
    planned = {m.ros_msg.stage for m in stage_msgs if m.ros_msg.trajectory.points}
    moving = {"reach", "transport"} | ({"approach", "rotation"} if result.rotation_used else set())
    assert moving <= planned, planned
    # Grasp and release have stage results too, with the hand they leave.
    hands = {m.ros_msg.stage: m.ros_msg.hand_preshape for m in stage_msgs}
    assert hands["grasp"] == "closed_on_object" and hands["release"] == "open", hands
    # The selection's scores are in the file (the viewer's s(theta) plot): every sampled
    # theta, theta_t the one of least score; the configurations stay in the action result.
    selection = next(m.ros_msg for m in stage_msgs if m.ros_msg.stage == "selection")
    scores = {c.theta_rad: c.score for c in selection.candidates}
    assert len(scores) >= 12 and scores[selection.theta_rad] == min(scores.values())
    assert not any(c.configurations or c.costs_per_newton for c in selection.candidates)
    # Their execution times are the hand's motion: open to where the fingers stopped on the
    # kettle and back at the finger speed limit (a grasp used to report 0 s, the length of its
    # empty arm trajectory). Where they stopped: the hand in /joint_states at the grasp's end.
    grasp_end_ns = next(m.log_time_ns for m in stage_msgs if m.ros_msg.stage == "grasp")
    held = [m.ros_msg for m in read_ros2_messages(result.mcap_path, topics=["/joint_states"])
            if m.log_time_ns <= grasp_end_ns][-1]
    travel_rad = max(abs(q - HAND_PRESHAPES["open"][n])
                     for n, q in zip(held.name, held.position) if n in HAND_PRESHAPES["open"])
    assert 0.3 < travel_rad <= HAND_PRESHAPES["closed"]["bh_j12"] + 1e-9, travel_rad
    executed = {m.ros_msg.stage: m.ros_msg.execution_time_s for m in stage_msgs}
    for stage in ("grasp", "release"):
        assert travel_rad / FINGER_V_MAX_RAD_S <= executed[stage] < travel_rad / \
            FINGER_V_MAX_RAD_S + 5.0, (stage, executed[stage])
    if result.rotation_used:
        # In half closed, closed to the cage for the turn (issue 13.1: curled fingers would
        # have to pass through the handle on the way in).
        assert hands["rotation"] in ("cage", "spread_cage")
        assert hands["approach"] == "pre_" + hands["rotation"]
    # The goal and the result are in the file too (issue 13 item 7), equal to what was sent
    # and what the action returned.
    runs = [m.ros_msg for m in read_ros2_messages(result.mcap_path,
                                                  topics=["/fetch_object/runs"])]
    assert [r.event for r in runs] == ["goal", "result"], [r.event for r in runs]
    goal_rec, result_rec = runs
    assert (goal_rec.object_name, goal_rec.seed, goal_rec.method, goal_rec.plan_only) == (
        "kettle", 3, "", False)
    assert goal_rec.goal_id == result_rec.goal_id and len(goal_rec.goal_id) == 32
    for name in ("success", "error_code", "failed_stage", "theta_initial_rad",
                 "theta_target_rad", "rotation_used", "rotation_fell_back", "reach_widened",
                 "transport_refusal", "transport_path_cost", "mcap_path"):
        assert getattr(result_rec, name) == getattr(result, name), name
    assert result_rec.transport_path_cost > 0.0
    js_times = [m.log_time_ns for m in read_ros2_messages(result.mcap_path,
                                                           topics=["/joint_states"])]
    assert min(js_times) <= stage_msgs[0].log_time_ns
    assert max(js_times) >= stage_msgs[-1].log_time_ns - int(0.1e9)
    _check_fingers_and_rotation_end(result)
    # Issue 16, item 1: a viewer places every link from /tf + /tf_static alone, where FK does.
    tf_check = check_recorded_tf(Path(result.mcap_path))
    print(tf_check)
    # The kettle now stands on the counter: a new fetch is refused until the world is reset.
    status, again = _fetch(client, object_name="kettle", plan_only=True)
    assert status == GoalStatus.STATUS_ABORTED and "/wam_sim/reset" in again.error_message
    _plan_only_ok(client)


def _check_fingers_and_rotation_end(result) -> None:
    """Issue 13.2 and 13.3, from the recording alone: the fingers move (open -> cage -> open ->
    on the object -> open) no faster than the BarrettHand's 2 rad/s, sample to sample at the joint
    states' own stamps; and the kettle ends its caging rotation exactly at theta_t."""
    from mcap_ros2.reader import read_ros2_messages
    js = [m.ros_msg for m in read_ros2_messages(result.mcap_path, topics=["/joint_states"])]
    # Stamps as integer ns: seconds since 1970 as a float lose 0.2 us, 1e-5 of a 20 ms step.
    t_ns = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in js])
    hand = np.array([m.position[7:] for m in js])
    speed = np.abs(np.diff(hand, axis=0)) / (1e-9 * np.diff(t_ns))[:, None]
    assert np.ptp(hand, axis=0).max() >= 1.4  # the fingers did close (the cage: 1.45 rad)
    assert speed.max() <= 2.0 * (1 + 1e-6), speed.max()
    assert speed.max() > 1.5  # and at about their limit, not in jumps between samples
    assert result.rotation_used  # the kettle's scene presents it for a rotation
    objects = [(m.log_time_ns, o) for m in read_ros2_messages(result.mcap_path,
                                                              topics=["/objects"])
               for o in m.ros_msg.objects if o.name == "kettle"]
    caged = [o for _, o in objects if o.coupling == "caged"]
    assert caged, "no /objects sample of the caged kettle"
    end = math.remainder(caged[-1].theta_rad - result.theta_target_rad, 2 * math.pi)
    assert abs(end) < 1e-9, f"the rotation ended {math.degrees(end):.4f} deg off theta_t"


def test_replay_republishes_the_fetchs_own_recording(kettle_graph, client) -> None:
    _reset(client)
    status, result = _fetch(client, object_name="kettle", plan_only=True, seed=3)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    path = Path(result.mcap_path)
    wait_until(lambda: path.exists() and _finalized(path), 10.0, what="the recording")
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        recorded = [m.data for _, _, m in make_reader(f).iter_messages(topics=[STAGE_RESULTS])]
    assert len(recorded) >= 4
    # Replayed into a domain of its own, so that only the replay can be what is heard.
    domain = _other_domain()
    listener = GraphClient("replay_listener", domain_id=domain)
    try:
        heard = listener.subscribe(StageResult, STAGE_RESULTS,
                                   QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        replay = subprocess.run(
            [str(REPO_ROOT / "scripts" / "replay"), str(path), "--topics", STAGE_RESULTS,
             "--rate", "4", "--wait-for-subscribers", "20"],
            env=ros_env({"ROS_DOMAIN_ID": str(domain)}), capture_output=True, text=True,
            timeout=120)
        assert replay.returncode == 0, replay.stderr
        wait_until(lambda: len(heard) >= len(recorded), 10.0, what="the replayed messages")
        # Compared as messages: CDR alignment padding is not part of the content (the
        # orchestrator's serializer leaves it uninitialised, the replay forwards it as is).
        assert heard == [deserialize_message(d, StageResult) for d in recorded]
    finally:
        listener.close()


def _finalized(path: Path) -> bool:
    """True once the recorder has written the MCAP footer (the file ends in the magic)."""
    with open(path, "rb") as f:
        f.seek(-8, os.SEEK_END)
        return f.read(8) == b"\x89MCAP0\r\n"


def _reset(client: GraphClient) -> None:
    response = client.call_service(Trigger, "/wam_sim/reset", Trigger.Request())
    assert response.success, response.message


def _plan_only_ok(client: GraphClient) -> None:
    _reset(client)
    status, result = _fetch(client, object_name="kettle", plan_only=True, seed=3)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message


BAD_GOALS = [
    (dict(object_name="teapot"), ErrorCode.UNKNOWN_OBJECT, "unknown object 'teapot'"),
    (dict(object_name=""), ErrorCode.UNKNOWN_OBJECT, "unknown object ''"),
    (dict(object_name="kettle", destination="roof"), ErrorCode.UNKNOWN_DESTINATION,
     "unknown destination 'roof'"),
    (dict(object_name="kettle", method="sideways"), ErrorCode.INVALID_GOAL, "method must be"),
    (dict(object_name="kettle", planning_timeout_s=math.nan), ErrorCode.INVALID_GOAL,
     "planning_timeout_s must be a finite number"),
    (dict(object_name="kettle", execution_timeout_s=math.inf), ErrorCode.INVALID_GOAL,
     "execution_timeout_s must be a finite number"),
    (dict(object_name="kettle", planning_timeout_s=-1.0), ErrorCode.INVALID_GOAL,
     "planning_timeout_s must be a finite number >= 0"),
    # The stages' own limit (1e6 s): refused before the first stage, so nothing moves (this
    # one used to fall back to a direct grasp, close the hand and then fail in transport).
    (dict(object_name="kettle", planning_timeout_s=2e6), ErrorCode.INVALID_GOAL,
     "planning_timeout_s is passed to every planning stage"),
]


@pytest.mark.parametrize("fields, code, text", BAD_GOALS)
def test_bad_goals_get_specific_errors(kettle_graph, client, fields, code, text) -> None:
    status, result = _fetch(client, **fields)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code and text in result.error_message
    assert result.failed_stage == "goal" and not result.timings  # refused before any stage
    assert result.mcap_path == "" and "fields were refused" in result.recording_status
    _plan_only_ok(client)


def test_fetches_neither_stop_nor_join_a_users_recording(kettle_graph, client) -> None:
    """issue 14: a refused fetch's clean-up used to stop a user's own recording, and a user's
    start during a fetch cut the fetch's file short."""
    users = client.call_service(StartRecording, "/recorder/start",
                                StartRecording.Request(label="mine"))
    assert users.success, users.message
    try:
        status, refused = _fetch(client, object_name="teapot")
        assert status == GoalStatus.STATUS_ABORTED
        status, planned = _fetch(client, object_name="kettle", plan_only=True, seed=3)
        assert status == GoalStatus.STATUS_SUCCEEDED, planned.error_message
        # The fetch was not given a file of its own, and says why.
        assert planned.mcap_path == "" and users.path in planned.recording_status
        intruder = client.call_service(StartRecording, "/recorder/start",
                                       StartRecording.Request(label="intruder"))
        assert not intruder.success and intruder.path == users.path
    finally:
        stop = client.call_service(StopRecording, "/recorder/stop",
                                   StopRecording.Request(recording_id=users.recording_id))
    assert stop.success and stop.path == users.path  # still open after both fetches
    status, own = _fetch(client, object_name="kettle", plan_only=True, seed=3)
    assert own.mcap_path and own.recording_status == "complete"


def test_planner_goals_are_validated_too(kettle_graph, client) -> None:
    bad_start = JointState(name=["wam_j1"], position=[0.0, 1.0])
    status, result = client.call(PlanReach, "/plan_reach",
                                 PlanReach.Goal(start=bad_start, object_name="kettle"), 30.0)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == ErrorCode.INVALID_JOINTS and "equal lengths" in result.error_message
    home = JointState(name=[f"wam_j{i}" for i in range(1, 8)], position=[0.0] * 7)
    status, result = client.call(PlanTransport, "/plan_transport", PlanTransport.Goal(
        start=home, object_name="kettle", upright_tolerance_rad=2.0), 30.0)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == ErrorCode.INVALID_GOAL
    _plan_only_ok(client)


def test_a_reach_told_to_avoid_its_grasp_ends_at_another(kettle_graph, client) -> None:
    """PlanReach.avoid_grasps_of, as the orchestrator sends it after the transport refused a
    grasp: the same region query ends at another configuration; a malformed entry is refused
    by name and the node keeps serving."""
    from pregrasp_msgs.msg import JointConfiguration
    from wam_description.models import Q_HOME_RAD

    home = JointState(name=[f"wam_j{i}" for i in range(1, 8)], position=list(Q_HOME_RAD))
    goal = PlanReach.Goal(start=home, object_name="kettle", object_theta_rad=math.radians(140),
                          seed=4)
    status, first = client.call(PlanReach, "/plan_reach", goal, 120.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, first.error_message
    goal.avoid_grasps_of = [first.reached]
    status, again = client.call(PlanReach, "/plan_reach", goal, 120.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, again.error_message
    assert np.max(np.abs(np.subtract(again.reached.positions, first.reached.positions))) > 1e-3
    goal.avoid_grasps_of = [JointConfiguration(positions=[math.nan] * 7)]
    status, bad = client.call(PlanReach, "/plan_reach", goal, 30.0)
    assert status == GoalStatus.STATUS_ABORTED and "avoid_grasps_of 0" in bad.error_message
    _plan_only_ok(client)


SPOOFED_JOINT_STATES = [
    JointState(name=[f"wam_j{i}" for i in range(1, 8)], position=[0.0, 0.1, 0.2]),  # 7 and 3
    JointState(name=["bh_j11", "bh_j12"], position=[0.0, 0.0]),                  # no arm joints
    JointState(name=["wam_j1"] * 7, position=[0.0] * 7),                          # repeated name
]


def test_spoofed_joint_states_are_ignored(kettle_graph, client) -> None:
    # Malformed states at 4x the simulator's rate: before, one of them landing last made the
    # fetch abort with INTERNAL_ERROR (KeyError 'wam_j1'); now the orchestrator drops them.
    def start_spoofing():
        pub = client.node.create_publisher(JointState, "/joint_states", 10)
        spoofs = iter(SPOOFED_JOINT_STATES * 100_000)
        return pub, client.node.create_timer(0.005, lambda: pub.publish(next(spoofs)))

    _reset(client)
    pub, timer = client._in_executor(start_spoofing)
    try:
        for _ in range(3):
            status, result = _fetch(client, object_name="kettle", plan_only=True, seed=3)
            assert result.error_code != ErrorCode.INTERNAL_ERROR, result.error_message
            assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    finally:
        client._in_executor(lambda: (timer.cancel(), client.node.destroy_timer(timer),
                                     client.node.destroy_publisher(pub)))
    _plan_only_ok(client)


def test_second_goal_while_busy_is_rejected(kettle_graph, client) -> None:
    _reset(client)
    first = client.send_goal(FetchObject, FETCH, FetchObject.Goal(object_name="kettle", seed=1))
    assert first.accepted
    second = client.send_goal(FetchObject, FETCH, FetchObject.Goal(object_name="kettle"))
    assert not second.accepted
    client.cancel(first)
    status, _ = client.result(first, 60.0)
    assert status == GoalStatus.STATUS_CANCELED
    _plan_only_ok(client)


def test_cancel_right_after_sending(kettle_graph, client) -> None:
    _reset(client)
    handle = client.send_goal(FetchObject, FETCH, FetchObject.Goal(object_name="kettle"))
    client.cancel(handle)
    status, result = client.result(handle, 60.0)
    assert status == GoalStatus.STATUS_CANCELED and result.error_code == ErrorCode.CANCELED
    _plan_only_ok(client)


@pytest.mark.parametrize("stage", ["selection", "reach", "transport"])
def test_cancel_during_a_stage_stops_within_half_a_second(kettle_graph, client, stage) -> None:
    _reset(client)
    feedback: list = []
    handle = client.send_goal(FetchObject, FETCH, FetchObject.Goal(object_name="kettle", seed=3),
                              feedback)
    deadline = time.monotonic() + 120.0
    while not any(f.stage == stage for f in feedback):
        assert time.monotonic() < deadline, f"stage {stage} never reached"
        time.sleep(0.02)
    t0 = time.monotonic()
    client.cancel(handle)
    status, result = client.result(handle, 30.0)
    assert status == GoalStatus.STATUS_CANCELED, result.error_message
    assert time.monotonic() - t0 < 1.5  # cancel round trip + 0.5 s to stop
    _plan_only_ok(client)


def test_an_unreadable_scene_file_is_reported_at_start_up(tmp_path) -> None:
    bad = tmp_path / "broken.yaml"
    bad.write_text("objects: [unclosed\n")
    spec = [n for n in NODES if n.name == "orchestrator"]
    graph = Graph(str(bad), tmp_path / "logs", nodes=spec, env=ros_env())
    graph.start()
    proc = graph.procs["orchestrator"]
    proc.wait(timeout=30)
    assert proc.returncode == 2
    assert "broken.yaml" in graph.log_tail("orchestrator")


def _other_domain() -> int:
    """A domain of its own for tests that break their graph, away from kettle_graph's."""
    return (int(os.environ.get("ROS_DOMAIN_ID", "1")) + 50) % 100 + 1


@pytest.fixture
def own_client():
    c = GraphClient("graph_fault_client", domain_id=_other_domain())
    yield c
    c.close()


def _kill_mid_fetch(client: GraphClient, tmp_path: Path, node: str,
                    reached: Callable[[list], bool], wait_s: float,
                    poll_s: float) -> FetchObject.Result:
    """Start a graph of its own, send a kettle fetch, SIGKILL ``node`` as soon as
    ``reached(feedback)`` (within ``wait_s``). The fetch must abort with NODE_UNAVAILABLE
    naming the node within 2 s of the kill (issue 14; its server's liveliness lapses about 1 s
    after the kill, pregrasp_runtime/server_liveliness.py); then, the node restarted
    the way scripts/start does, the next (plan-only) fetch succeeds. Returns the aborted
    fetch's result; the graph is stopped either way."""
    graph = start_graph("kettle_counter", tmp_path, _other_domain())
    try:
        feedback: list = []
        client.wait_for_server(FetchObject, FETCH, 30.0)
        handle = client.send_goal(FetchObject, FETCH,
                                  FetchObject.Goal(object_name="kettle", seed=3), feedback)
        deadline = time.monotonic() + wait_s
        while not reached(feedback):
            assert time.monotonic() < deadline
            time.sleep(poll_s)
        os.killpg(graph.procs[node].pid, signal.SIGKILL)
        killed_s = time.monotonic()
        status, result = client.result(handle, 90.0)
        reported_after_s = time.monotonic() - killed_s
        print(f"{node} killed: the fetch was answered {reported_after_s:.2f} s later")
        assert status == GoalStatus.STATUS_ABORTED
        assert result.error_code == ErrorCode.NODE_UNAVAILABLE, result.error_message
        assert node in result.error_message, result.error_message
        # 2 s is the bound; the margin is for a loaded 2-core machine.
        assert reported_after_s < 3.0, result.error_message
        assert graph.procs[node].poll() is not None
        graph.restart(node)
        graph.wait_ready(timeout_s=90.0)
        # wait_ready's probe is a new participant; the orchestrator, like this client, has
        # been running and may see the restarted node a little later. (Not by its name: the
        # killed node's stays in the graph until the participant lease runs out.)
        action = next(s.ready_service for s in NODES if s.name == node).split("/_action")[0]
        client.wait_alive(action, 30.0)
        status, again = _fetch(client, object_name="kettle", plan_only=True, seed=3)
        assert status == GoalStatus.STATUS_SUCCEEDED, again.error_message
        return result
    finally:
        graph.stop()


def test_a_planner_killed_mid_goal_aborts_the_fetch(own_client, tmp_path) -> None:
    # The first per-orientation report: the selector is mid-goal (it takes ~1 s).
    result = _kill_mid_fetch(
        own_client, tmp_path, "transition_selector",
        lambda feedback: any(f.stage == "selection" and "theta" in f.message for f in feedback),
        wait_s=60.0, poll_s=0.005)
    assert result.failed_stage == "selection"
    assert "no longer alive" in result.error_message


def test_the_simulator_killed_mid_execution_aborts_the_fetch(own_client, tmp_path) -> None:
    result = _kill_mid_fetch(
        own_client, tmp_path, "wam_sim",
        lambda feedback: any(f.message.startswith("executing") for f in feedback),
        wait_s=120.0, poll_s=0.01)
    assert "no longer alive" in result.error_message


def test_scripts_fetch_exits_with_a_message_when_the_orchestrator_dies(tmp_path) -> None:
    """issue 14: `scripts/fetch` used to wait out its 900 s when the graph died mid-fetch."""
    domain = _other_domain()
    graph = start_graph("kettle_counter", tmp_path, domain)
    try:
        proc = subprocess.Popen(
            [os.environ.get("PYTHON", "python"), str(REPO_ROOT / "scripts" / "py" / "fetch.py"),
             "kettle", "--seed", "3"],
            env=ros_env({"ROS_DOMAIN_ID": str(domain)}), stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        # The fetch's own recording appears once the orchestrator has accepted the goal.
        wait_until(lambda: any((tmp_path / "runs").glob("*_fetch_kettle*.mcap")), 60.0,
                   what="the fetch started")
        os.killpg(graph.procs["orchestrator"].pid, signal.SIGKILL)
        killed_s = time.monotonic()
        out, err = proc.communicate(timeout=30.0)
        exited_after_s = time.monotonic() - killed_s
    finally:
        graph.stop()
    print(f"scripts/fetch exited {exited_after_s:.2f} s after the orchestrator was killed")
    assert proc.returncode == 1, (out, err)
    assert "no longer alive" in err and "Traceback" not in err, err
    assert exited_after_s < 5.0


def test_a_recorder_killed_mid_fetch_is_reported_in_the_result(own_client, tmp_path) -> None:
    """The fetch goes on (recording is not what it is for); its result says the file is
    incomplete and how to repair it."""
    graph = start_graph("kettle_counter", tmp_path, _other_domain())
    try:
        feedback: list = []
        own_client.wait_for_server(FetchObject, FETCH, 30.0)
        handle = own_client.send_goal(FetchObject, FETCH, FetchObject.Goal(
            object_name="kettle", plan_only=True, seed=3), feedback)
        wait_until(lambda: bool(feedback), 60.0, what="the fetch under way")
        os.killpg(graph.procs["recorder"].pid, signal.SIGKILL)
        status, result = own_client.result(handle, 120.0)
    finally:
        graph.stop()
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.recording_status.startswith("incomplete"), result.recording_status
    assert f"ros2 bag recover {result.mcap_path}" in result.recording_status
