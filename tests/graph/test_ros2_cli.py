"""The ros2cli stand-in (scripts/bin/ros2, ros2cli_lite.ros2_cli) against a live graph.

A publisher of /joint_states and /robot_description and a SelectTransition action server run
in this process (own rclpy context, spun in a thread); every CLI call is a subprocess in the
run's ROS domain, bounded by a timeout, and checked against ros2cli's output format.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Iterator

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from rclpy.action import ActionServer, CancelResponse  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from graph_utils import REPO_ROOT, ros_env, wait_until  # noqa: E402
from pregrasp_msgs.action import SelectTransition  # noqa: E402
from pregrasp_msgs.srv import StartRecording  # noqa: E402
from wam_sim.mcap_recording import McapRecordingWriter, OfferedQos  # noqa: E402
from wam_sim.message_definitions import get_full_text  # noqa: E402
from ros2cli_lite.msg_types import InterfaceTypeError, get_action, get_message  # noqa: E402
from ros2cli_lite.msg_yaml import message_to_yaml, set_message_fields  # noqa: E402

pytestmark = pytest.mark.graph

ACTION, ACTION_TYPE = "/select_transition", "pregrasp_msgs/action/SelectTransition"
# A domain of its own: `action list` must show exactly this module's server, not the endpoints
# that DDS discovery still remembers from a graph another test module just stopped.
DOMAIN_ID = (int(os.environ.get("ROS_DOMAIN_ID", "1")) + 25) % 100 + 1
DESCRIPTION = "<robot name='wam'/>"


def sample_joint_state() -> JointState:
    msg = JointState(name=["j1", "j2"], position=[0.5, -1.25], velocity=[1e-05], effort=[])
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 12, 345, "base"
    return msg


class Graph:
    """Publishers and an action server in this process, spun by a MultiThreadedExecutor."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN_ID)
        self.node = rclpy.create_node("cli_test_graph", context=self.context)
        self.stop = threading.Event()
        self.cancel_seen = threading.Event()
        self.js = self.node.create_publisher(JointState, "/joint_states", 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.description = self.node.create_publisher(String, "/robot_description", latched)
        self.description.publish(String(data=DESCRIPTION))
        self.timer = self.node.create_timer(0.05, lambda: self.js.publish(sample_joint_state()))
        self.server = ActionServer(self.node, SelectTransition, ACTION, self._execute,
                                   callback_group=ReentrantCallbackGroup(),
                                   cancel_callback=lambda _: CancelResponse.ACCEPT)
        self.executor = MultiThreadedExecutor(num_threads=3, context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.context.ok() and not self.stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races end the thread
                return

    def _execute(self, handle: object) -> SelectTransition.Result:
        goal = handle.request  # type: ignore[attr-defined]
        for i in range(3):
            handle.publish_feedback(  # type: ignore[attr-defined]
                SelectTransition.Feedback(progress=i / 2, status=f"step {i}"))
            time.sleep(0.05)
        result = SelectTransition.Result(theta_target_rad=goal.theta_initial_rad + 1.0,
                                         target_costs_per_newton=[0.5, 0.25])
        if goal.object_name == "slow":  # runs until canceled
            while not handle.is_cancel_requested and not self.stop.is_set():  # type: ignore
                time.sleep(0.02)
            self.cancel_seen.set()
            handle.canceled()  # type: ignore[attr-defined]
        elif goal.object_name == "bad":
            result.error_code, result.error_message = 3, "no grasp"
            handle.abort()  # type: ignore[attr-defined]
        else:
            handle.succeed()  # type: ignore[attr-defined]
        return result

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=3.0)
        # Executor first: it waits for callbacks still running in its pool, so none of them
        # touches an entity destroyed below.
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_timer(self.timer)
        self.server.destroy()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def graph() -> Iterator[Graph]:
    running = Graph()
    yield running
    running.close()


def cli_command(*args: str, launcher: bool = False) -> list[str]:
    if launcher:  # the bash launcher, with this interpreter first on PATH
        return [str(REPO_ROOT / "scripts" / "bin" / "ros2"), *args]
    return [sys.executable, "-m", "ros2cli_lite.ros2_cli", *args]


def cli_env() -> dict[str, str]:
    env = ros_env({"ROS_DOMAIN_ID": str(DOMAIN_ID)})
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


def ros2(*args: str, timeout: float = 30.0, launcher: bool = False
         ) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cli_command(*args, launcher=launcher), env=cli_env(), cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=timeout)


def echoed(result: subprocess.CompletedProcess[str]) -> str:
    """stdout without ros2cli's "not published yet" warning, which a fresh process prints
    (as the real one does) when discovery takes longer than its first 0.5 s look."""
    return "".join(line for line in result.stdout.splitlines(keepends=True)
                   if not line.startswith("WARNING: topic ["))


class Live:
    """A CLI process whose stdout is collected by a thread, for verbs that run until Ctrl-C."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(cli_command(*args), env=cli_env(), cwd=REPO_ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self._chunks: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._chunks.append(line)

    def text(self) -> str:
        return "".join(self._chunks)

    def interrupt(self, timeout: float = 15.0) -> tuple[int, str, str]:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._reader.join(timeout=5)
        assert self.proc.stderr is not None
        return self.proc.returncode, self.text(), self.proc.stderr.read()


# -- conversions, no processes ---------------------------------------------------------------


def test_message_yaml_follows_rosidl_runtime_py() -> None:
    msg = sample_joint_state()
    assert message_to_yaml(msg) == (
        "header:\n  stamp:\n    sec: 12\n    nanosec: 345\n  frame_id: base\n"
        "name:\n- j1\n- j2\nposition:\n- 0.5\n- -1.25\nvelocity:\n- 1.0e-05\neffort: []\n")
    short = yaml.safe_load(message_to_yaml(msg, truncate_length=1, no_str=True))
    assert short["name"] == ["<string length: <2>>", "..."]
    assert short["header"]["frame_id"] == "<string length: <4>>"
    assert yaml.safe_load(message_to_yaml(msg, no_arr=True))["position"] == \
        "<sequence type: double, length: 2>"
    assert message_to_yaml(String(data="x" * 5), truncate_length=3) == "data: xxx...\n"


def test_set_message_fields_like_rosidl() -> None:
    result = SelectTransition.Result()
    set_message_fields(result, yaml.safe_load(
        "{error_code: 3, target_costs_per_newton: [1, 2.5], "
        "target_configurations: [{positions: [0.1, 0.2]}]}"))
    assert result.error_code == 3 and list(result.target_costs_per_newton) == [1.0, 2.5]
    assert list(result.target_configurations[0].positions) == [0.1, 0.2]
    with pytest.raises(AttributeError):
        set_message_fields(SelectTransition.Goal(), {"nope": 1})
    with pytest.raises(ValueError):
        set_message_fields(SelectTransition.Goal(), {"theta_initial_rad": "abc"})


def test_type_names_resolve_like_rosidl_utilities() -> None:
    assert get_message("sensor_msgs/JointState") is JointState
    assert get_message("sensor_msgs/msg/JointState") is JointState
    assert get_action("pregrasp_msgs/SelectTransition") is SelectTransition
    assert get_message("pregrasp_msgs/action/SelectTransition_FeedbackMessage") is \
        SelectTransition.Impl.FeedbackMessage
    assert get_message("pregrasp_msgs/srv/StartRecording_Event") is StartRecording.Event
    for bad in ("sensor_msgs/msg/Nope", "no_pkg/msg/X", "a/b/c/d", "pregrasp_msgs/msg/X"):
        with pytest.raises(InterfaceTypeError):
            get_message(bad)


# -- topic verbs -------------------------------------------------------------------------------


def test_echo_once_prints_the_real_yaml_layout(graph: Graph) -> None:
    result = ros2("topic", "echo", "--once", "/joint_states", launcher=True)
    assert result.returncode == 0, result.stderr
    assert echoed(result).startswith("header:\n  stamp:\n    sec: 12\n    nanosec: 345\n"
                                    "  frame_id: base\nname:\n- j1\n- j2\n")
    document, separator, rest = echoed(result).partition("---\n")
    assert separator and rest == ""
    assert yaml.safe_load(document) == {
        "header": {"stamp": {"sec": 12, "nanosec": 345}, "frame_id": "base"},
        "name": ["j1", "j2"], "position": [0.5, -1.25], "velocity": [1e-05], "effort": []}


def test_echo_field_and_transient_local(graph: Graph) -> None:
    name = ros2("topic", "echo", "--once", "/joint_states", "--field", "name")
    assert (name.returncode, echoed(name)) == (0, "['j1', 'j2']\n---\n"), name.stderr
    stamp = ros2("topic", "echo", "--once", "/joint_states", "sensor_msgs/msg/JointState",
                 "--field", "header.stamp")
    assert (stamp.returncode, stamp.stdout) == (0, "sec: 12\nnanosec: 345\n---\n")
    # Published once, before this process existed: needs the adapted transient-local QoS.
    latched = ros2("topic", "echo", "--once", "/robot_description")
    assert latched.returncode == 0 and echoed(latched).endswith("\n---\n"), latched.stderr
    assert yaml.safe_load(echoed(latched)[:-4]) == {"data": DESCRIPTION}


def test_echo_errors(graph: Graph) -> None:
    missing = ros2("topic", "echo", "/nope", "--once", "--timeout", "1")
    assert missing.returncode == 1
    assert "WARNING: topic [/nope] does not appear to be published yet" in missing.stdout
    assert "Could not determine the type for the passed topic" in missing.stderr
    bad_field = ros2("topic", "echo", "--once", "/joint_states", "sensor_msgs/JointState",
                     "--field", "nope")
    assert bad_field.returncode == 1 and "Invalid field 'nope'" in bad_field.stderr


def test_topic_list_and_info(graph: Graph) -> None:
    listing = None
    for _ in range(3):  # each call is a fresh participant: discovery may miss a 3 s window
        listing = ros2("topic", "list", "-t")
        if "/joint_states [sensor_msgs/msg/JointState]\n" in listing.stdout:
            break
    assert listing is not None and "/joint_states [sensor_msgs/msg/JointState]\n" in \
        listing.stdout, listing.stdout
    assert "/robot_description [std_msgs/msg/String]\n" in listing.stdout
    assert "/_action/" not in listing.stdout  # hidden topics need -a
    info = ros2("topic", "info", "/joint_states")
    assert info.returncode == 0, info.stderr
    assert info.stdout.startswith("Type: sensor_msgs/msg/JointState\nPublisher count: 1\n"
                                  "Subscription count: ")
    unknown = ros2("topic", "info", "/nope", "--spin-time", "1")
    assert (unknown.returncode, unknown.stderr) == (1, "Unknown topic '/nope'\n")


def test_hz_prints_the_rate_every_second(graph: Graph) -> None:
    live = Live("topic", "hz", "/joint_states", "--window", "15")
    try:
        wait_until(lambda: "window: 15" in live.text(), 30, what="a full-window hz report")
    finally:
        rc, out, err = live.interrupt()
    reports = re.findall(r"average rate: (\d+\.\d{3})\n\tmin: \d+\.\d{3}s max: \d+\.\d{3}s "
                         r"std dev: \d+\.\d{5}s window: (\d+)\n", out)
    assert reports, out
    assert 12.0 < float(reports[-1][0]) < 30.0  # published at 20 Hz
    assert rc == 2 and "Traceback" not in err, err  # ros2cli exits with SIGINT's number


# -- action verbs ------------------------------------------------------------------------------


def test_send_goal_succeeds_with_feedback(graph: Graph) -> None:
    result = ros2("action", "send_goal", ACTION, ACTION_TYPE,
                  "{object_name: kettle, theta_initial_rad: 0.5}", "--feedback", launcher=True)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert out.startswith("Waiting for an action server to become available...\n"
                          "Sending goal:\n     object_name: kettle\ntheta_initial_rad: 0.5\n")
    assert re.search(r"\nGoal accepted with ID: [0-9a-f]{32}\n\n", out)
    assert out.count("Feedback:\n    progress: ") == 3
    result_yaml = out.split("Result:\n    ", 1)[1].split("\nGoal finished with status:")[0]
    assert yaml.safe_load(result_yaml)["theta_target_rad"] == 1.5
    assert out.endswith("Goal finished with status: SUCCEEDED\n")
    positions = [out.index(s) for s in ("Sending goal:", "Goal accepted", "Feedback:",
                                        "Result:", "Goal finished")]
    assert positions == sorted(positions)


def test_send_goal_aborted_and_bad_goals(graph: Graph) -> None:
    aborted = ros2("action", "send_goal", ACTION, "pregrasp_msgs/SelectTransition",
                   "{object_name: bad}")
    assert aborted.returncode == 0, aborted.stderr
    assert "error_message: no grasp\n" in aborted.stdout
    assert aborted.stdout.endswith("Goal finished with status: ABORTED\n")
    unknown_field = ros2("action", "send_goal", ACTION, ACTION_TYPE, "{nope: 1}")
    assert unknown_field.returncode == 1
    assert unknown_field.stderr.startswith("Failed to populate message fields: AttributeError(")
    bad_type = ros2("action", "send_goal", ACTION, "pregrasp_msgs/action/Nope", "{}")
    assert (bad_type.returncode, bad_type.stderr) == (1, "The passed action type is invalid\n")


def test_ctrl_c_cancels_the_goal(graph: Graph) -> None:
    graph.cancel_seen.clear()
    live = Live("action", "send_goal", ACTION, ACTION_TYPE, "{object_name: slow}")
    try:
        wait_until(lambda: "Goal accepted with ID" in live.text(), 30, what="goal accepted")
    finally:
        rc, out, err = live.interrupt()
    assert "Canceling goal...\nGoal canceled.\n" in out, (out, err)
    assert graph.cancel_seen.wait(5), "the server never saw the cancel request"
    assert rc == 2 and "Traceback" not in err


def test_action_list(graph: Graph) -> None:
    listing = None
    for _ in range(3):
        listing = ros2("action", "list", "-t")
        if listing.stdout:
            break
    assert listing is not None and listing.returncode == 0
    assert listing.stdout == f"{ACTION} [{ACTION_TYPE}]\n"


# -- bag info and usage ------------------------------------------------------------------------


def test_bag_info_lists_topics_and_counts(tmp_path: Path) -> None:
    t0 = 1_700_000_000_250_000_000
    path = tmp_path / "run.mcap"
    writer = McapRecordingWriter(path)
    writer.add_topic("/robot_description", "std_msgs/msg/String",
                     get_full_text("std_msgs/msg/String"),
                     [OfferedQos(durability="transient_local", depth=1)])
    writer.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                     get_full_text("sensor_msgs/msg/JointState"), [OfferedQos()])
    event_type = "pregrasp_msgs/srv/StartRecording_Event"
    writer.add_topic("/recorder/start/_service_event", event_type, get_full_text(event_type))
    writer.write("/robot_description", serialize_message(String(data=DESCRIPTION)), t0)
    for i in range(10):
        writer.write("/joint_states", serialize_message(sample_joint_state()),
                     t0 + i * 150_000_000 + 150_000_000)
    for i in range(2):
        writer.write("/recorder/start/_service_event",
                     serialize_message(StartRecording.Event()), t0 + i)
    writer.close()

    result = ros2("bag", "info", str(path))
    assert result.returncode == 0, result.stderr

    def when(ns: int) -> str:
        sec, frac = divmod(ns, 10**9)
        local = time.localtime(sec)
        return f"{time.strftime('%b %e %Y %H:%M:%S', local)}.{frac:09d} ({sec}.{frac:09d})"

    size = path.stat().st_size
    assert result.stdout == "\n".join([
        "",
        f"Files:             {path}",
        f"Bag size:          {size / 1024:.1f} KiB",
        "Storage id:        mcap",
        "ROS Distro:        jazzy",
        "Duration:          1.500000000s",
        f"Start:             {when(t0)}",
        f"End:               {when(t0 + 1_500_000_000)}",
        "Messages:          11",
        "Topic information: Topic: /joint_states | Type: sensor_msgs/msg/JointState | "
        "Count: 10 | Serialization Format: cdr",
        "                   Topic: /robot_description | Type: std_msgs/msg/String | Count: 1 "
        "| Serialization Format: cdr",
        "Service:           1",
        "Service information: Service: /recorder/start | Type: "
        "pregrasp_msgs/srv/StartRecording | Event Count: 2 | Serialization Format: cdr",
        "", ""])

    # A recorder killed before closing: no summary, still listed from its complete chunks.
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-200])
    damaged = ros2("bag", "info", str(cut))
    assert damaged.returncode == 0 and "was not finalized" in damaged.stderr
    assert "Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: 10 |" in \
        damaged.stdout


def test_usage_errors_exit_2_and_list_the_supported_verbs(tmp_path: Path) -> None:
    unknown_command = ros2("node", "list")
    assert unknown_command.returncode == 2
    assert "invalid choice: 'node'" in unknown_command.stderr
    assert "ros2 topic list|echo|hz|info" in unknown_command.stderr
    unknown_verb = ros2("topic", "pub", "/x")
    assert unknown_verb.returncode == 2 and "invalid choice: 'pub'" in unknown_verb.stderr
    unknown_option = ros2("topic", "echo", "/x", "--bogus")
    assert unknown_option.returncode == 2 and "--bogus" in unknown_option.stderr
    missing_bag = ros2("bag", "info", str(tmp_path / "none.mcap"))
    assert missing_bag.returncode == 2 and "does not exist" in missing_bag.stderr
