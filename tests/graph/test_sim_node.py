"""Graph tests of the wam_sim node, started in its own process; a test-side rclpy node (in its own
context, spun in a background thread) talks to it. Waits for discovery, never sleeps fixed times."""
from __future__ import annotations

import math
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from graph_utils import NodeProcess, ros_env, wait_until

rclpy = pytest.importorskip("rclpy")
from action_msgs.msg import GoalStatus  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from pregrasp_msgs.action import ExecuteTrajectory  # noqa: E402
from pregrasp_msgs.msg import ErrorCode, ObjectStates  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rclpy.time import Time  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from wam_description.scene import available_scenes, scene_path  # noqa: E402
from wam_sim.trajectory_validation import ArmLimits, RawPoint, validate_trajectory  # noqa: E402

pytestmark = pytest.mark.graph
ARM = [f"wam_j{i}" for i in range(1, 8)]
V_MAX = np.array([0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5])
LIMITS = ArmLimits(tuple(ARM), np.array([0.5416, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0]),
                   np.array([5.7416, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0]), V_MAX)  # herb.md §4
TIMEOUT_S = 15.0


class Client:
    """Test-side node: records /joint_states, /objects, /scene_markers; sends goals."""

    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("test_wam_sim_client", context=self.ctx)
        self.lock = threading.Lock()
        self.states: list[tuple[float, JointState]] = []   # (stamp s, message)
        self.objects: ObjectStates | None = None
        self.markers: MarkerArray | None = None
        self.node.create_subscription(JointState, "/joint_states", self._on_js, 50)
        self.node.create_subscription(ObjectStates, "/objects", self._on_obj, 10)
        self.node.create_subscription(MarkerArray, "/scene_markers", self._on_markers, 10)
        self.action = ActionClient(self.node, ExecuteTrajectory, "/wam/execute_trajectory")
        # Single-threaded, and every action request is made from inside it (see _call): rclpy's
        # ActionClient registers a request only after sending it, so a response handled by a
        # spinning thread in between is dropped ("Ignoring unexpected goal response").
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_js(self, msg: JointState) -> None:
        with self.lock:
            self.states.append((Time.from_msg(msg.header.stamp).nanoseconds * 1e-9, msg))

    def _on_obj(self, msg: ObjectStates) -> None:
        self.objects = msg

    def _on_markers(self, msg: MarkerArray) -> None:
        self.markers = msg

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

    def now_s(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def arm_q(self) -> np.ndarray:
        with self.lock:
            msg = self.states[-1][1]
        return np.array([msg.position[list(msg.name).index(n)] for n in ARM])

    def states_between(self, t0: float, t1: float) -> list[tuple[float, np.ndarray]]:
        with self.lock:
            rows = [(t, m) for t, m in self.states if t0 <= t <= t1]
        return [(t, np.array([m.position[list(m.name).index(n)] for n in ARM])) for t, m in rows]

    def _wait(self, future, what: str, timeout_s: float = TIMEOUT_S):
        wait_until(future.done, timeout_s, what=what)
        return future.result()

    def call(self, request, what: str, timeout_s: float = TIMEOUT_S):
        """Run ``request()`` (returning a future) in the executor thread; the future's result."""
        task = self.executor.create_task(request)
        return self._wait(self._wait(task, what + " (request)"), what, timeout_s)

    def destroy_subscription(self, sub) -> None:
        """Destroy from inside the executor: from another thread it races the wait set."""
        self.call(lambda: _async(lambda: self.node.destroy_subscription(sub)), "unsubscribe")

    def send(self, goal: ExecuteTrajectory.Goal, feedback=None):
        """Goal handle (accepted or not)."""
        return self.call(lambda: self.action.send_goal_async(goal, feedback_callback=feedback),
                         "goal response")

    def result(self, handle, timeout_s: float = TIMEOUT_S):
        return self.call(handle.get_result_async, "goal result", timeout_s)

    def run(self, goal: ExecuteTrajectory.Goal, timeout_s: float = TIMEOUT_S):
        handle = self.send(goal)
        assert handle.accepted
        return self.result(handle, timeout_s)


def _async(fn):
    """``fn()`` in a done future, for `Client.call` (which expects a future back)."""
    from rclpy.task import Future
    done = Future()
    done.set_result(fn())
    return done


def traj(names, rows, stamp_s: float | None = None) -> JointTrajectory:
    """JointTrajectory from rows (t, positions[, velocities])."""
    out = JointTrajectory(joint_names=list(names))
    if stamp_s is not None:
        out.header.stamp.sec = int(stamp_s)
        out.header.stamp.nanosec = int(round((stamp_s - int(stamp_s)) * 1e9)) % 1_000_000_000
    for r in rows:
        sec = int(math.floor(r[0]))
        p = JointTrajectoryPoint(positions=[float(v) for v in r[1]],
                                 time_from_start=Duration(sec=sec, nanosec=int((r[0] - sec) * 1e9)))
        if len(r) > 2:
            p.velocities = [float(v) for v in r[2]]
        out.points.append(p)
    return out


@pytest.fixture(scope="module")
def sim(tmp_path_factory) -> NodeProcess:
    proc = NodeProcess("wam_sim.sim_node", ["--ros-args", "-p", "rate_hz:=50.0"],
                       log_dir=tmp_path_factory.mktemp("wam_sim"))
    yield proc
    proc.stop()


@pytest.fixture(scope="module")
def client(sim: NodeProcess) -> Client:
    c = Client()
    try:
        wait_until(lambda: c.action.server_is_ready() and bool(c.states) or not sim.alive(),
                   30.0, what="wam_sim action server and /joint_states")
        assert sim.alive(), sim.output()
        yield c
    finally:
        c.close()


def test_joint_states_format(client: Client) -> None:
    with client.lock:
        msg = client.states[-1][1]
    assert list(msg.name[:7]) == ARM and len(msg.name) == 15
    assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 15
    # As ros2_control's joint_state_broadcaster: the frame the robot is described in.
    assert not any(msg.effort) and msg.header.frame_id == "world"
    # ~50 Hz: the median stamp spacing is robust to scheduling hiccups on a loaded machine
    t_end = client.states[-1][0]
    wait_until(lambda: client.states[-1][0] > t_end + 1.0, 5.0, what="1 s of joint states")
    stamps = [t for t, _ in client.states_between(t_end, t_end + 1.0)]
    assert np.median(np.diff(stamps)) == pytest.approx(0.02, rel=0.2)


def test_tf_with_every_joint_state_and_tf_static_latched(client: Client) -> None:
    """Issue 16, item 1, live: a late joiner gets every fixed joint in one /tf_static message;
    each joint state's stamp has a /tf message with every moving joint and every object."""
    import xml.etree.ElementTree as ET

    from tf2_msgs.msg import TFMessage

    got: dict[str, list] = {"/tf": [], "/tf_static": [], "/robot_description": []}
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subs = [client.call(lambda t=topic, m=msg_type, q=qos: _async(
        lambda: client.node.create_subscription(m, t, got[t].append, q)), f"subscribe {topic}")
            for topic, msg_type, qos in (("/tf", TFMessage, 100),
                                          ("/tf_static", TFMessage, latched),
                                          ("/robot_description", String, latched))]
    try:
        wait_until(lambda: got["/tf_static"] and got["/robot_description"] and
                   len(got["/tf"]) >= 50, TIMEOUT_S, what="/tf, /tf_static, /robot_description")
        t_first = Time.from_msg(got["/tf"][0].transforms[0].header.stamp).nanoseconds * 1e-9
    finally:
        for sub in subs:
            client.destroy_subscription(sub)
    joints = ET.fromstring(got["/robot_description"][-1].data).findall("joint")
    fixed = {(j.find("parent").get("link"), j.find("child").get("link"))
             for j in joints if j.get("type") == "fixed"}
    moving = {(j.find("parent").get("link"), j.find("child").get("link"))
              for j in joints if j.get("type") != "fixed"}
    assert len(got["/tf_static"]) == 1
    assert {(t.header.frame_id, t.child_frame_id) for t in got["/tf_static"][0].transforms} == fixed
    objects = {("world", "kettle")}   # the default scene's object
    by_stamp = {}
    for msg in got["/tf"]:
        frames = {(t.header.frame_id, t.child_frame_id) for t in msg.transforms}
        assert frames == moving | objects and len(msg.transforms) == len(frames)
        stamps = {Time.from_msg(t.header.stamp).nanoseconds for t in msg.transforms}
        assert len(stamps) == 1
        by_stamp[stamps.pop()] = msg
    with client.lock:
        js = [Time.from_msg(m.header.stamp).nanoseconds for t, m in client.states if t > t_first]
    t_last = max(by_stamp)
    assert len(js) >= 40 and all(t in by_stamp for t in js if t <= t_last)


def test_joint_states_follow_the_trajectory(client: Client) -> None:
    q0 = client.arm_q()
    order = [6, 2, 0, 4, 1, 3, 5]          # any joint order is accepted
    names = [ARM[j] for j in order]
    dq = np.array([0.4, -0.3, 0.5, 0.4, 0.6, -0.3, 0.5])
    q1, q2 = q0 + 0.5 * dq, q0 + dq
    v1 = np.full(7, 0.1) * np.sign(dq)
    rows = [(0.0, q0[order]), (0.8, q1[order], v1[order]), (1.6, q2[order])]
    start = client.now_s() + 0.3            # header.stamp in the future = start time
    feedback = []
    handle = client.send(ExecuteTrajectory.Goal(trajectory=traj(names, rows, start)),
                         feedback=lambda fb: feedback.append(fb.feedback))
    assert handle.accepted
    res = client.result(handle)
    assert res.status == GoalStatus.STATUS_SUCCEEDED and res.result.error_code == ErrorCode.SUCCESS
    expected = validate_trajectory(names, [RawPoint(r[0], list(r[1]), list(r[2]) if len(r) > 2
                                                    else []) for r in rows], q0, np.zeros(7), LIMITS)
    # the result may overtake queued joint states: wait until the whole window has arrived
    wait_until(lambda: client.states[-1][0] > start + 1.8, 5.0, what="joint states after the end")
    samples = client.states_between(start - 0.2, start + 1.8)
    assert len(samples) >= 20     # ~100 at 50 Hz; fewer only on a heavily loaded machine
    errors = [np.max(np.abs(q - expected.sample(t - start)[0])) for t, q in samples]
    assert max(errors) <= 0.02, f"max |q - q_traj(stamp)| = {max(errors):.4f} rad"
    np.testing.assert_allclose(client.arm_q(), q2, atol=1e-9)
    final = dict(zip(res.result.final_state.name, res.result.final_state.position))
    np.testing.assert_allclose([final[n] for n in ARM], q2, atol=1e-9)
    # feedback is a topic, the result a service: the last feedback may arrive after the result
    wait_until(lambda: feedback and feedback[-1].fraction_done == 1.0, 5.0, what="final feedback")
    # feedback points are in the goal's joint order
    np.testing.assert_allclose(feedback[-1].actual.positions, q2[order], atol=1e-9)


def _invalid_goal(kind: str, q0: np.ndarray) -> tuple[ExecuteTrajectory.Goal, int, str]:
    ok = q0.copy()
    ok[0] += 0.1
    bad = {
        "joint_names": (traj(ARM[:6] + ["bh_j11"], [(0.0, q0)]), ErrorCode.INVALID_JOINTS,
                        "unknown ['bh_j11']"),
        "nan": (traj(ARM, [(0.0, q0), (1.0, np.where(np.arange(7) == 3, math.nan, ok))]),
                ErrorCode.INVALID_TRAJECTORY, "point 1: wam_j4 position is nan"),
        "times": (traj(ARM, [(0.0, q0), (1.0, ok), (0.5, ok)]), ErrorCode.INVALID_TRAJECTORY,
                  "point 2: time_from_start 0.500000 s is not after point 1"),
        "start": (traj(ARM, [(0.0, q0 + np.where(np.arange(7) == 1, 0.2, 0.0))]),
                  ErrorCode.TRAJECTORY_START_MISMATCH, "point 0: wam_j2 starts at"),
        "position_limit": (traj(ARM, [(0.0, q0), (9.0, np.where(np.arange(7) == 5, 1.7, q0))]),
                           ErrorCode.LIMIT_VIOLATION, "point 1: wam_j6 position 1.7000 rad"),
        "velocity_limit": (traj(ARM, [(0.0, q0), (0.1, ok)]), ErrorCode.LIMIT_VIOLATION,
                           "point 0 -> point 1: wam_j1 moves 0.1000 rad in 0.1000 s"),
    }
    if kind in bad:
        t, code, text = bad[kind]
        return ExecuteTrajectory.Goal(trajectory=t), code, text
    if kind == "unknown_object":
        return (ExecuteTrajectory.Goal(object_name="teapot", coupling=2), ErrorCode.UNKNOWN_OBJECT,
                "unknown object 'teapot'")
    return ExecuteTrajectory.Goal(hand_preshape="fist"), ErrorCode.INVALID_GOAL, "'fist'"


@pytest.mark.parametrize("kind", ["joint_names", "nan", "times", "start", "position_limit",
                                  "velocity_limit", "unknown_object", "preshape"])
def test_invalid_goal_is_aborted_with_its_code(client: Client, kind: str) -> None:
    q0 = client.arm_q()
    goal, code, text = _invalid_goal(kind, q0)
    res = client.run(goal)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.error_code == code, res.result.error_message
    assert text in res.result.error_message
    np.testing.assert_array_equal(client.arm_q(), q0)     # nothing moved


def test_busy_rejects_and_cancel_stops(client: Client) -> None:
    q0 = client.arm_q()
    q1 = q0.copy()
    q1[0] += 1.0 if q0[0] < 1.0 else -1.0
    first = client.send(ExecuteTrajectory.Goal(trajectory=traj(ARM, [(0.0, q0), (3.0, q1)])))
    assert first.accepted
    second = client.send(ExecuteTrajectory.Goal(hand_preshape="open"))
    assert not second.accepted, "a second goal while one runs must be rejected"
    wait_until(lambda: abs(client.arm_q()[0] - q0[0]) > 0.1, 5.0, what="the arm to move")
    cancel = client.call(first.cancel_goal_async, "cancel response")
    t_cancel = client.now_s()   # the server has taken the cancel; it holds within one period
    assert len(cancel.goals_canceling) == 1
    res = client.result(first)
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.error_code == ErrorCode.CANCELED
    wait_until(lambda: client.states[-1][0] > t_cancel + 0.5, 5.0, what="joint states after cancel")
    still = client.states_between(t_cancel + 0.1, t_cancel + 0.5)
    assert len(still) >= 3
    for _, q in still:
        np.testing.assert_array_equal(q, still[0][1])
    assert 0.1 < abs(still[0][1][0] - q0[0]) < 0.9       # stopped part way
    # not busy any more
    res = client.run(ExecuteTrajectory.Goal(hand_preshape="open"))
    assert res.result.error_code == ErrorCode.SUCCESS


# The grasp frame (within 1 mm) at the kettle's handle in the default scene (kettle_counter).
Q_HANDLE = np.array([5.3168, 0.8291, -2.55, 1.7569, -0.4909, 1.5888, -2.141])


def test_hand_and_coupling_goal_without_motion(client: Client) -> None:
    # issue 14: fixturing with the hand away from the handle is refused, nothing moves
    q0 = client.arm_q()
    if np.max(np.abs(q0 - Q_HANDLE)) > 0.3:
        res = client.run(ExecuteTrajectory.Goal(hand_preshape="closed", object_name="kettle",
                                                coupling=ExecuteTrajectory.Goal.COUPLING_FIXTURED))
        assert res.result.error_code == ErrorCode.INVALID_GOAL
        assert "MAX_COUPLING_DISTANCE_M" in res.result.error_message
    t_s = float(np.max(np.abs(Q_HANDLE - q0) / V_MAX)) * 1.5 + 0.2
    res = client.run(ExecuteTrajectory.Goal(trajectory=traj(ARM, [(0.0, q0), (t_s, Q_HANDLE)])),
                     timeout_s=TIMEOUT_S + t_s)
    assert res.result.error_code == ErrorCode.SUCCESS, res.result.error_message
    res = client.run(ExecuteTrajectory.Goal(hand_preshape="closed", object_name="kettle",
                                            coupling=ExecuteTrajectory.Goal.COUPLING_FIXTURED))
    assert res.result.error_code == ErrorCode.SUCCESS, res.result.error_message
    wait_until(lambda: client.objects is not None and client.objects.objects[0].coupling
               == "fixtured", 5.0, what="/objects to show the kettle fixtured")
    assert any(res.result.final_state.position[7:])   # fingers closed
    res = client.run(ExecuteTrajectory.Goal(hand_preshape="open", object_name="kettle",
                                            coupling=ExecuteTrajectory.Goal.COUPLING_FREE))
    assert res.result.error_code == ErrorCode.SUCCESS
    wait_until(lambda: client.objects.objects[0].coupling == "free", 5.0, what="kettle free")
    kettle = client.objects.objects[0]
    assert kettle.name == "kettle" and kettle.header.frame_id == "world"
    wait_until(lambda: client.markers is not None, 5.0, what="/scene_markers")
    markers = client.markers.markers
    assert markers[0].action == Marker.DELETEALL
    # Every marker is named as in the scene file (independent: read from the YAML here).
    raw = yaml.safe_load((scene_path("kettle_counter")).read_text())
    expected = ({f"furniture/{name}" for name in raw["furniture"]}
                | {f"object/kettle/{name}" for name in raw["objects"]["kettle"]["geometry"]})
    assert {m.ns for m in markers[1:]} == expected
    assert all(m.header.frame_id == "world" for m in markers)


def test_robot_description_reaches_a_late_subscriber(client: Client) -> None:
    got: list[str] = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = client.node.create_subscription(String, "/robot_description",
                                          lambda m: got.append(m.data), qos)
    try:
        wait_until(lambda: bool(got), 10.0, what="/robot_description (transient local)")
        assert "<robot" in got[0] and 'link name="world"' in got[0]
    finally:
        client.destroy_subscription(sub)


RCLPY_GOAL_CONVERSION_GAP_S = 2.5
_HUGE_GOAL_SENDER = """
import sys
import rclpy
from builtin_interfaces.msg import Duration
from pregrasp_msgs.action import ExecuteTrajectory
from rclpy.action import ActionClient
from trajectory_msgs.msg import JointTrajectoryPoint
rclpy.init()
node = rclpy.create_node("huge_goal_sender")
client = ActionClient(node, ExecuteTrajectory, "/wam/execute_trajectory")
assert client.wait_for_server(timeout_sec=30.0)
goal = ExecuteTrajectory.Goal()
goal.trajectory.joint_names = [f"wam_j{i}" for i in range(1, 8)]
q0 = [float(v) for v in sys.argv[1].split(",")]
goal.trajectory.points = [JointTrajectoryPoint(positions=q0, time_from_start=Duration(
    sec=k // 100, nanosec=(k % 100) * 10_000_000)) for k in range(100_000)]
sent = client.send_goal_async(goal)
rclpy.spin_until_future_complete(node, sent, timeout_sec=240.0)
done = sent.result().get_result_async()
rclpy.spin_until_future_complete(node, done, timeout_sec=240.0)
print(done.result().result.error_code, done.result().result.error_message)
"""


def test_huge_trajectory_is_refused_while_joint_states_flow(client: Client) -> None:
    """issue 14: 100 000 points were validated under the state lock, /joint_states stopped 1.4 s."""
    stamps: list[float] = []
    # a deep queue of its own: the test process itself may stall while it serializes the goal
    sub = client.call(lambda: _async(lambda: client.node.create_subscription(
        JointState, "/joint_states",
        lambda m: stamps.append(Time.from_msg(m.header.stamp).nanoseconds * 1e-9), 5000)),
        "subscription")
    try:
        # sent from a process of its own: building and serializing the goal stalls its sender
        t_sent = client.now_s()
        sender = subprocess.run([sys.executable, "-c", _HUGE_GOAL_SENDER, ",".join(
            repr(float(v)) for v in client.arm_q())], env=ros_env(), capture_output=True,
            text=True, timeout=300)
        t_done = client.now_s()
        assert sender.returncode == 0, sender.stdout + sender.stderr
        code, message = sender.stdout.strip().split(" ", 1)
        assert int(code) == ErrorCode.INVALID_TRAJECTORY, message
        assert "over MAX_TRAJECTORY_POINTS" in message
        # the whole run of the sender, goal conversion in the simulator included
        wait_until(lambda: stamps and stamps[-1] > t_done + 0.3, 10.0, what="joint states after")
        window = [s for s in stamps if t_sent - 0.2 <= s <= t_done + 0.2]
        # The simulator's own check no longer stalls the tick (before: 1.4 s under its lock);
        # what remains is rclpy converting the 9.6 MB request to Python before any node code
        # runs (0.7-1.4 s on a loaded 2-core machine), not yet under the 0.2 s.
        assert len(window) >= 2 and max(np.diff(window)) <= RCLPY_GOAL_CONVERSION_GAP_S, \
            f"/joint_states gap {max(np.diff(window)):.3f} s while the goal was refused"
    finally:
        client.destroy_subscription(sub)


def test_sigterm_ends_the_running_goal_and_exits_cleanly(sim: NodeProcess, client: Client) -> None:
    import signal

    q0 = client.arm_q()
    q1 = q0.copy()
    q1[2] += 0.5 if q0[2] < 2.0 else -0.5
    handle = client.send(ExecuteTrajectory.Goal(trajectory=traj(ARM, [(0.0, q0), (5.0, q1)])))
    assert handle.accepted
    result = client._wait(client.executor.create_task(handle.get_result_async), "result request")
    wait_until(lambda: abs(client.arm_q()[2] - q0[2]) > 0.02, 5.0, what="the arm to move")
    sim.signal(signal.SIGTERM)
    wait_until(lambda: not sim.alive(), 10.0, what="wam_sim to exit on SIGTERM")
    assert sim.proc.returncode == 0, sim.output()
    assert "Traceback" not in sim.output() and "never retrieved" not in sim.output()
    wait_until(result.done, 5.0, what="the running goal's result")
    assert result.result().status == GoalStatus.STATUS_ABORTED
    assert result.result().result.error_message == "the simulator is shutting down"


@pytest.mark.parametrize("args,text", [
    (["-p", "scene:=no_such_scene"], "available scenes: " + ", ".join(available_scenes())),
    (["-p", "scene:=/nonexistent/scene.yaml"], "cannot read file"),
    (["-p", "initial_configuration:=[0.0, 0.0, 0.0]"], "needs 7 values"),
    (["-p", "initial_configuration:=[.nan, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]"], "wam_j1 is nan"),
    (["-p", "initial_configuration:=[3.14, 0.0, 0.0, 3.5, 0.0, 0.0, 0.0]"],
     "wam_j4 = 3.5000 rad is outside [-0.9000, 3.1000] rad"),
    (["-p", "initial_configuration:=[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]"],
     "wam_j1 = 0.0000 rad is outside [0.5416, 5.7416] rad"),  # HERB's J1 stop (herb.md §4)
    (["-p", "rate_hz:=0.0"], "rate_hz must be a number in (0, 1000] Hz"),
])
def test_bad_parameter_exits_with_code_2(tmp_path: Path, args: list[str], text: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "wam_sim.sim_node", "--ros-args", *args],
                          env=ros_env(), capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert text in out and "Traceback" not in out
