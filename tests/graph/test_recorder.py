"""The MCAP recorder: definitions, file layout, the recorder node in a separate process.

The node tests publish from this process (its own rclpy context, spun in a thread) and read
the files back with two independent readers: `mcap_ros2` and `rosbags`.
"""
from __future__ import annotations

import dataclasses
import re
import signal
import threading
import time
from pathlib import Path
from typing import Any, Iterator

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from mcap.reader import NonSeekingReader, make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from mcap_ros2.reader import read_ros2_messages  # noqa: E402
from rclpy.action import ActionClient, ActionServer  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from geometry_msgs.msg import TransformStamped  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from graph_utils import NodeProcess, wait_until  # noqa: E402
from pregrasp_msgs.action import FetchObject  # noqa: E402
from pregrasp_msgs.msg import FetchObjectGoalFeedback  # noqa: E402
from pregrasp_runtime.goal_feedback import GoalFeedbackPublisher, goal_feedback_type  # noqa: E402,E501
from pregrasp_msgs.srv import StartRecording, StopRecording  # noqa: E402
from wam_sim.mcap_reader import open_recording  # noqa: E402
from wam_sim.mcap_reader import RecordingError  # noqa: E402
from wam_sim.mcap_recording import McapRecordingWriter, OfferedQos  # noqa: E402
from wam_sim.mcap_recovery import recover_recording, unfinished_recordings  # noqa: E402
from wam_sim.message_definitions import (MessageDefinitionNotFoundError,  # noqa: E402
                                         MessageDefinitionSource, UndecodableTypeError,
                                         check_decodable, get_full_text)
from wam_sim.recorder_topics import import_message_type  # noqa: E402

JS, TL, MARKERS = "/joint_states", "/robot_description", "/world_markers"
TF, TF_STATIC = "/tf", "/tf_static"   # our tf2_msgs package's type, as the simulator sends it
# The action's own feedback topic is not recorded (mcap_ros2 cannot parse its type name); the
# server publishes the same content on FEEDBACK (pregrasp_runtime.goal_feedback).
HIDDEN_FEEDBACK = "/fetch_object/_action/feedback"
FEEDBACK, STATUS = "/fetch_object/feedback", "/fetch_object/_action/status"
HIDDEN_FEEDBACK_TYPE = "pregrasp_msgs/action/FetchObject_FeedbackMessage"
FEEDBACK_TYPE = "pregrasp_msgs/msg/FetchObjectGoalFeedback"
QOS_FIELDS = {"history", "depth", "reliability", "durability", "deadline", "lifespan",
              "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


def plain(value: Any) -> Any:
    """rclpy, mcap_ros2 and rosbags messages -> comparable dicts/lists/scalars."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # rosbags dataclasses also carry the constants (upper case, unlike ROS field names).
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "__msgtype__" and not f.name.isupper()}
    if hasattr(value, "__slots__") and not isinstance(value, (str, bytes)):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if hasattr(value, "tolist"):
        return plain(value.tolist())
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    return value


# -- no processes ---------------------------------------------------------------------------


def test_feedback_message_definition_follows_rosidl() -> None:
    """The hidden feedback topic's definition, for readers of files rosbag2 wrote."""
    text = get_full_text(HIDDEN_FEEDBACK_TYPE)
    assert text.startswith("unique_identifier_msgs/UUID goal_id\n"
                           "pregrasp_msgs/FetchObject_Feedback feedback\n")
    assert "\nMSG: pregrasp_msgs/FetchObject_Feedback\nstring stage" in text
    assert "\nMSG: unique_identifier_msgs/UUID\n" in text
    message = FetchObject.Impl.FeedbackMessage()
    message.goal_id.uuid = list(range(16))
    message.feedback = FetchObject.Feedback(stage="reach", progress=0.25, message="m")
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, HIDDEN_FEEDBACK_TYPE))
    assert plain(store.deserialize_cdr(serialize_message(message), HIDDEN_FEEDBACK_TYPE)) == \
        plain(message)


@pytest.mark.parametrize("action", ["ExecuteTrajectory", "FetchObject", "PlanReach",
                                    "PlanRotation", "PlanTransport", "SelectTransition"])
def test_goal_feedback_is_the_feedback_message_under_a_decodable_name(action: str) -> None:
    """pkg/msg/XGoalFeedback has X_FeedbackMessage's fields in order (the feedback's inlined),
    so it has the same CDR layout; mcap_ros2 parses its definition, not the action's."""
    import pregrasp_msgs.action
    action_type = getattr(pregrasp_msgs.action, action)
    mirror = goal_feedback_type(action_type)
    feedback = action_type.Feedback.get_fields_and_field_types()
    assert mirror.get_fields_and_field_types() == {"goal_id": "unique_identifier_msgs/UUID",
                                                   **feedback}
    message = action_type.Impl.FeedbackMessage()
    message.goal_id.uuid = list(range(16))
    copy = mirror(goal_id=message.goal_id,
                  **{k: getattr(message.feedback, k) for k in feedback})
    # Each reads the other's CDR (bytes equal up to the serializer's uninitialized padding).
    assert deserialize_message(serialize_message(copy), type(message)) == message
    assert deserialize_message(serialize_message(message), mirror) == copy
    check_decodable(f"pregrasp_msgs/msg/{action}GoalFeedback",
                    get_full_text(f"pregrasp_msgs/msg/{action}GoalFeedback"))
    hidden = f"pregrasp_msgs/action/{action}_FeedbackMessage"
    with pytest.raises(UndecodableTypeError, match="invalid message name"):
        check_decodable(hidden, get_full_text(hidden))


def test_definition_like_rosbag2_and_clear_error(tmp_path: Path) -> None:
    text = get_full_text("sensor_msgs/msg/JointState")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert f"\n\n{'=' * 80}\nMSG: std_msgs/Header\n" in text
    with pytest.raises(MessageDefinitionNotFoundError,
                       match=r"nope_msgs/msg/X.*searched.*" + re.escape(str(tmp_path))):
        MessageDefinitionSource([tmp_path]).full_text("nope_msgs/msg/X")


def test_writer_file_is_readable_at_every_cut(tmp_path: Path) -> None:
    path = tmp_path / "w.mcap"
    writer = McapRecordingWriter(path, chunk_size_bytes=1024)
    writer.add_topic("/s", "std_msgs/msg/String", get_full_text("std_msgs/msg/String"),
                     [OfferedQos(durability="transient_local")], "RIHS01_0")
    for i in range(200):
        writer.write("/s", serialize_message(String(data=f"message {i:04d}")), 1000 + i)
    assert writer.close().message_count == 200
    with pytest.raises(FileExistsError):
        McapRecordingWriter(path)
    data = path.read_bytes()
    counts = []
    # From 1 byte: an empty file is no recording (the writer writes the magic at once).
    for cut in range(1, len(data), 13):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        recording = open_recording(tmp_path / "cut.mcap")
        assert not recording.finalized
        counts.append(len(list(recording.messages())))
    # Grows chunk by chunk (never a torn message); complete once the last chunk is whole.
    assert counts == sorted(counts) and counts[0] == 0 and counts[-1] == 200
    assert len(set(counts)) > 3
    assert open_recording(path).finalized and len(list(open_recording(path).messages())) == 200


def test_recover_makes_a_torn_file_readable_by_mcap(tmp_path: Path, capsys) -> None:
    """issue 14: a SIGKILLed recorder's file (no footer) is refused by mcap's reader."""
    from ros2cli_lite.ros2_cli import main as ros2

    path = tmp_path / "w.mcap"
    writer = McapRecordingWriter(path, chunk_size_bytes=1024)
    qos = [OfferedQos(durability="transient_local", depth=3)]
    writer.add_topic("/s", "std_msgs/msg/String", get_full_text("std_msgs/msg/String"), qos,
                     "RIHS01_0")
    for i in range(200):
        writer.write("/s", serialize_message(String(data=f"message {i:04d}")), 1000 + i)
    writer.close()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    assert unfinished_recordings(tmp_path) == [torn]
    with torn.open("rb") as stream, pytest.raises(Exception):
        list(make_reader(stream).iter_messages())
    kept = [m.data for m in open_recording(torn).messages()]
    assert 0 < len(kept) < 200
    assert ros2(["bag", "recover", str(torn)]) == 0
    out = tmp_path / "torn.recovered.mcap"
    assert f"recovered {len(kept)} messages of 1 topics into {out}" in capsys.readouterr().out
    with out.open("rb") as stream:
        assert [m.data for _, _, m in make_reader(stream).iter_messages()] == kept
    recovered = open_recording(out)
    assert recovered.finalized and unfinished_recordings(tmp_path) == [torn]
    topic = recovered.topics["/s"]
    assert topic.type_hash == "RIHS01_0" and "depth: 3" in topic.offered_qos_yaml
    with pytest.raises(RecordingError, match="exists"):
        recover_recording(torn, out)   # never overwrites


# -- the graph ------------------------------------------------------------------------------


class Graph:
    """Publishers, an action server and recorder service clients in this test process."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("recorder_test_graph", context=self.context)
        group = ReentrantCallbackGroup()
        self.js = self.node.create_publisher(JointState, JS, 10)
        self.tl = self.node.create_publisher(
            String, TL, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.markers = self.node.create_publisher(MarkerArray, MARKERS, 10)
        self.tf = self.node.create_publisher(TFMessage, TF, 100)
        self.tf_static = self.node.create_publisher(
            TFMessage, TF_STATIC, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.feedback_sent: list[Any] = []
        self.feedback_pub = GoalFeedbackPublisher(self.node, FetchObject, "/fetch_object")
        self.server = ActionServer(self.node, FetchObject, "/fetch_object", self._execute,
                                   callback_group=group)
        self.client = ActionClient(self.node, FetchObject, "/fetch_object", callback_group=group)
        self.start = self.node.create_client(StartRecording, "/recorder/start",
                                             callback_group=group)
        self.stop = self.node.create_client(StopRecording, "/recorder/stop",
                                            callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _execute(self, goal_handle: Any) -> Any:
        for i in range(3):
            feedback = FetchObject.Feedback(stage="reach", progress=i / 3.0, message=f"step {i}")
            self.feedback_pub.publish(goal_handle, feedback)  # as the project's servers do
            self.feedback_sent.append(FetchObjectGoalFeedback(
                goal_id=goal_handle.goal_id, stage=feedback.stage, progress=feedback.progress,
                message=feedback.message))
            time.sleep(0.02)
        goal_handle.succeed()
        return FetchObject.Result(success=True)

    def call(self, client: Any, request: Any, timeout_s: float = 10.0) -> Any:
        assert client.wait_for_service(timeout_sec=timeout_s), "recorder service missing"
        future = client.call_async(request)
        wait_until(future.done, timeout_s, what="service reply")
        return future.result()

    def fetch(self) -> None:
        assert self.client.wait_for_server(timeout_sec=10.0)
        goal = self.client.send_goal_async(FetchObject.Goal(object_name="kettle"))
        wait_until(goal.done, 10.0, what="goal accepted")
        result = goal.result().get_result_async()
        wait_until(result.done, 10.0, what="action result")

    def recorder_on(self, topic: str) -> bool:
        return any(i.node_name == "recorder"
                   for i in self.node.get_subscriptions_info_by_topic(topic))

    def wait_recorder_on(self, topics: list[str], timeout_s: float = 15.0) -> None:
        wait_until(lambda: all(self.recorder_on(t) for t in topics), timeout_s,
                   what=f"recorder subscribed to {topics}")

    def wait_recorder_off(self, topics: list[str], timeout_s: float = 15.0) -> None:
        wait_until(lambda: not any(self.recorder_on(t) for t in topics), timeout_s,
                   what=f"recorder unsubscribed from {topics}")

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        self.server.destroy()
        self.client.destroy()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def joint_state(i: int, tag: str) -> JointState:
    # Equal-length arrays, as a real /joint_states has.
    return JointState(name=[f"{tag}_j1", f"{tag}_j2"], position=[0.1 * i, -0.2 * i],
                      velocity=[1.5 + i, 2.0], effort=[0.0, -float(i)])


def tf_message(i: int, *children: str) -> TFMessage:
    out = TFMessage(transforms=[TransformStamped(child_frame_id=c) for c in children])
    for k, t in enumerate(out.transforms):
        t.header.frame_id, t.header.stamp.sec, t.header.stamp.nanosec = "world", i, 1000 * k
        t.transform.translation.x, t.transform.rotation.z = 0.1 * i, 1.0
    return out


def markers(i: int) -> MarkerArray:
    return MarkerArray(markers=[Marker(ns="world", id=i, type=Marker.CUBE, text=f"m{i}"),
                                Marker(ns="world", id=100 + i, type=Marker.SPHERE)])


@pytest.fixture(scope="module")
def graph() -> Iterator[Graph]:
    g = Graph()
    g.tl.publish(String(data="<robot name='wam'/>"))  # latched before any recorder exists
    g.tf_static.publish(tf_message(0, "base", "tool"))
    yield g
    g.close()


def start_recorder(tmp_path: Path, *params: str, name: str = "recorder") -> NodeProcess:
    args = ["--ros-args", "-p", f"output_dir:={tmp_path}"]
    for p in params:
        args += ["-p", p]
    return NodeProcess("wam_sim.recorder_node", args, log_dir=tmp_path, name=name)


def summary_of(path: Path) -> Any:
    with path.open("rb") as stream:
        return make_reader(stream).get_summary()


def counts(path: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    for m in open_recording(path).messages():
        out[m.topic] = out.get(m.topic, 0) + 1
    return out


def wait_counts(path: Path, expected: dict[str, int], timeout_s: float = 10.0) -> None:
    # Reads the file while it is being written: only flushed chunks are visible.
    wait_until(lambda: path.exists() and all(counts(path).get(t, 0) >= n
                                             for t, n in expected.items()),
               timeout_s, period_s=0.1, what=f"{expected} in {path}")


@dataclasses.dataclass
class Runs:
    paths: list[Path]
    stop_counts: list[int]
    start_messages: list[str]
    published: dict[str, list[Any]]


OWNER = "/recorder_test_graph"  # the test node's fully qualified name


@pytest.fixture(scope="module")
def runs(graph: Graph, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Runs]:
    """Three files by service: start/stop, start/start by the same owner (which finalizes the
    owner's file), stop; between them, starts and stops the ownership rules refuse."""
    out = tmp_path_factory.mktemp("runs")
    with start_recorder(out) as proc:
        try:
            # Between recordings only the latched topics are subscribed (issue 14: the idle
            # recorder received /joint_states only to drop it).
            graph.wait_recorder_on([TL, STATUS, TF_STATIC])
            subscribed_idle = {t: graph.recorder_on(t) for t in (JS, MARKERS, FEEDBACK)}
            for i in range(3):  # not recording: dropped
                graph.js.publish(joint_state(i, "before"))
            time.sleep(0.3)  # let them arrive before the start (localhost delivery ~1 ms)
            first = graph.call(graph.start, StartRecording.Request(label="first run!"))
            # The reply comes once the new subscriptions have matched: nothing published
            # from here on is missed.
            subscribed_recording = {t: graph.recorder_on(t) for t in (JS, MARKERS, FEEDBACK)}
            published: dict[str, list[Any]] = {JS: [], MARKERS: [], TF: []}
            for i in range(20):
                published[JS].append(joint_state(i, "first"))
                graph.js.publish(published[JS][-1])
            for i in range(3):
                published[MARKERS].append(markers(i))
                graph.markers.publish(published[MARKERS][-1])
                published[TF].append(tf_message(i, "link1", "kettle"))
                graph.tf.publish(published[TF][-1])
            graph.fetch()
            path1 = Path(first.path)
            wait_counts(path1, {JS: 20, MARKERS: 3, FEEDBACK: 3, TL: 1, TF: 3, TF_STATIC: 1})
            wrong_stop = graph.call(graph.stop, StopRecording.Request(recording_id="other"))
            stop1 = graph.call(graph.stop, StopRecording.Request(recording_id=first.recording_id))
            # The stopped recorder's subscriptions leave this node's view of the graph after
            # discovery's round trip (ms; a fresh clone's run at load 2.9 still saw all three
            # right after the reply): wait for that, bounded.
            graph.wait_recorder_off([JS, MARKERS, FEEDBACK])
            for i in range(3):  # between runs: dropped
                graph.js.publish(joint_state(i, "between"))
            time.sleep(0.3)
            second = graph.call(graph.start, StartRecording.Request(label="second",
                                                                    owner=OWNER))
            for i in range(5):
                graph.js.publish(joint_state(i, "second"))
            wait_counts(Path(second.path), {JS: 5, TL: 1})
            intruder = graph.call(graph.start, StartRecording.Request(label="intruder"))
            retry = graph.call(graph.start, StartRecording.Request(
                label="second", recording_id=second.recording_id))
            third = graph.call(graph.start, StartRecording.Request(label="second", owner=OWNER))
            stop3 = graph.call(graph.stop, StopRecording.Request(recording_id=third.recording_id))
            again = graph.call(graph.stop, StopRecording.Request(recording_id=third.recording_id))
        except BaseException:
            print(proc.output())
            raise
    assert proc.proc.returncode == 0, proc.output()  # NodeProcess stops it with SIGINT
    assert all(r.success for r in (first, stop1, second, retry, third, stop3)), proc.output()
    assert not any(subscribed_idle.values()), subscribed_idle
    assert all(subscribed_recording.values()), subscribed_recording
    assert len({first.recording_id, second.recording_id, third.recording_id}) == 3
    # Ownership: the wrong id stops nothing, another caller's start is refused and told whose
    # file is open, a retry with the open id gets the same file.
    assert not wrong_stop.success and first.recording_id in wrong_stop.message
    assert not intruder.success and OWNER in intruder.message and not intruder.recording_id
    assert intruder.path == second.path
    assert retry.path == second.path and retry.recording_id == second.recording_id
    assert not again.success and again.message == "not recording"
    published[FEEDBACK] = list(graph.feedback_sent)
    yield Runs([path1, Path(second.path), Path(third.path)],
               [stop1.message_count, -1, stop3.message_count],  # -1: implicitly stopped
               [first.message, second.message, third.message], published)


@pytest.mark.graph
def test_start_stop_by_service_makes_separate_files(runs: Runs) -> None:
    assert len(set(runs.paths)) == 3 and all(p.parent == runs.paths[0].parent for p in runs.paths)
    assert runs.paths[0].name.endswith("_firstrun.mcap")  # label sanitized
    assert "_second" in runs.paths[1].name and "_second" in runs.paths[2].name
    assert "finalized the previous file" in runs.start_messages[2]
    for path in runs.paths:  # all finalized, the second one by the third start
        summary = summary_of(path)
        assert summary is not None and summary.statistics is not None
    for k in (0, 2):
        assert runs.stop_counts[k] == sum(counts(runs.paths[k]).values())
    joint_tags = {m.name[0].split("_")[0] for p in runs.paths
                  for m in (r.ros_msg for r in read_ros2_messages(p, topics=[JS]))}
    assert joint_tags == {"first", "second"}  # nothing from before or between the runs
    assert counts(runs.paths[1]).get(JS) == 5


@pytest.mark.graph
def test_recording_decodes_to_equal_messages_with_mcap_ros2(runs: Runs) -> None:
    got: dict[str, list[Any]] = {JS: [], MARKERS: [], FEEDBACK: [], TF: []}
    for record in read_ros2_messages(runs.paths[0], topics=list(got)):
        got[record.channel.topic].append(plain(record.ros_msg))
        assert record.schema.encoding == "ros2msg" and record.channel.message_encoding == "cdr"
    for topic in got:
        assert got[topic] == [plain(m) for m in runs.published[topic]]


@pytest.mark.graph
def test_recording_decodes_to_equal_messages_with_rosbags(runs: Runs) -> None:
    got: dict[str, list[Any]] = {JS: [], MARKERS: [], FEEDBACK: [], TF: []}
    with AnyReader([runs.paths[0]]) as reader:  # types from the embedded definitions only
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types[FEEDBACK] == FEEDBACK_TYPE
        assert types[STATUS] == "action_msgs/msg/GoalStatusArray"
        for connection, _, raw in reader.messages():
            if connection.topic in got:
                got[connection.topic].append(plain(reader.deserialize(raw, connection.msgtype)))
    assert HIDDEN_FEEDBACK not in types  # its type name would stop mcap_ros2 (see FEEDBACK)
    for topic in got:
        assert got[topic] == [plain(m) for m in runs.published[topic]], topic


def _decoded_counts_mcap_ros2(path: Path) -> tuple[dict[str, int], list[Any]]:
    """Every message through mcap_ros2's DecoderFactory (the obvious Python loop), per topic;
    plus the decoded FetchObject feedback messages."""
    per_topic: dict[str, int] = {}
    feedback: list[Any] = []
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _, message in reader.iter_decoded_messages():
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
            if schema.name.startswith("pregrasp_msgs/") and hasattr(message, "stage"):
                feedback.append(message)
    return per_topic, feedback


@pytest.mark.graph
def test_every_message_decodes_with_mcap_ros2_rosbags_and_our_reader(runs: Runs) -> None:
    """Issue 16, item 5: a fetch recording (the action's feedback and status included) decodes
    whole with each reader, and they agree on every topic's count."""
    path = runs.paths[0]
    by_mcap_ros2, feedback = _decoded_counts_mcap_ros2(path)
    by_rosbags: dict[str, int] = {}
    with AnyReader([path]) as reader:  # types from the embedded definitions only
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            by_rosbags[connection.topic] = by_rosbags.get(connection.topic, 0) + 1
    recording = open_recording(path)
    by_ours: dict[str, int] = {}
    for m in recording.messages():  # raw CDR: decoded with the recorded type's rclpy class
        deserialize_message(m.data, import_message_type(recording.topics[m.topic].type_name))
        by_ours[m.topic] = by_ours.get(m.topic, 0) + 1
    stored = {t: info.message_count for t, info in recording.topics.items()
              if info.message_count}
    assert by_mcap_ros2 == by_rosbags == by_ours == stored
    assert by_ours.get(STATUS, 0) >= 1
    assert by_ours[TF] == 3 and by_ours[TF_STATIC] == 1   # tf2_msgs/msg/TFMessage (item 1)
    assert [(m.stage, m.message) for m in feedback] == [
        (m.stage, m.message) for m in runs.published[FEEDBACK]]


@pytest.mark.graph
def test_every_channel_has_rosbag2_qos_metadata(runs: Runs) -> None:
    summary = summary_of(runs.paths[0])
    assert summary is not None
    channels = {c.topic: c for c in summary.channels.values()}
    assert {JS, TL, MARKERS, FEEDBACK, STATUS, "/rosout"} <= set(channels)
    for channel in channels.values():
        profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and profiles, channel.topic
        for profile in profiles:
            assert set(profile) == QOS_FIELDS
            assert profile["reliability"] in ("reliable", "best_effort")
            assert set(profile["deadline"]) == {"sec", "nsec"}
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    assert yaml.safe_load(channels[TL].metadata["offered_qos_profiles"])[0][
        "durability"] == "transient_local"
    with runs.paths[0].open("rb") as stream:
        metadata = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    bag = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert bag["version"] == 9 and bag["ros_distro"] == "jazzy"
    assert bag["message_count"] == runs.stop_counts[0]


@pytest.mark.graph
def test_transient_local_topic_in_every_file(runs: Runs) -> None:
    for path in runs.paths:
        latched = [r for r in read_ros2_messages(path, topics=[TL])]
        assert [r.ros_msg.data for r in latched] == ["<robot name='wam'/>"], path


def _recording_file(directory: Path) -> Path:
    wait_until(lambda: any(directory.glob("*.mcap")), 10.0, what="recording file")
    return next(directory.glob("*.mcap"))


@pytest.mark.graph
def test_a_recording_whose_owner_left_is_finalized_by_the_next_start(graph: Graph,
                                                                     tmp_path: Path) -> None:
    owner = Node("short_lived_owner", context=graph.context)
    with start_recorder(tmp_path) as proc:
        wait_until(lambda: "short_lived_owner" in graph.node.get_node_names(), 10.0,
                   what="the owner node in the graph")
        owned = graph.call(graph.start, StartRecording.Request(label="owned",
                                                               owner="/short_lived_owner"))
        refused = graph.call(graph.start, StartRecording.Request(label="other"))
        owner.destroy_node()
        wait_until(lambda: "short_lived_owner" not in graph.node.get_node_names(), 10.0,
                   what="the owner node gone from the graph")
        time.sleep(0.5)  # the recorder's graph cache sees the same update (localhost)
        taken = graph.call(graph.start, StartRecording.Request(label="other"))
        stopped = graph.call(graph.stop, StopRecording.Request(recording_id=taken.recording_id))
    assert owned.success and not refused.success, proc.output()
    assert "/short_lived_owner" in refused.message and refused.path == owned.path
    assert taken.success and "its owner left the graph" in taken.message, taken.message
    assert summary_of(Path(owned.path)).statistics is not None  # finalized, not torn
    assert stopped.success and stopped.path == taken.path


@pytest.mark.graph
def test_a_stop_waits_for_the_messages_its_caller_published(graph: Graph,
                                                           tmp_path: Path) -> None:
    """Issue 13: the end of a run must not be cut off by the recorder's receive lag. A burst
    published right before the stop is all in the file when the stop names its count; a count
    that never arrives is reported as missing after the timeout, and the file is finalized."""
    with start_recorder(tmp_path) as proc:
        started = graph.call(graph.start, StartRecording.Request(label="burst"))
        assert started.success, proc.output()
        for i in range(40):
            graph.js.publish(joint_state(i, "burst"))
        stopped = graph.call(graph.stop, StopRecording.Request(
            recording_id=started.recording_id, expect_topics=[JS], expect_counts=[40],
            expect_timeout_s=5.0))
        again = graph.call(graph.start, StartRecording.Request(label="short"))
        graph.js.publish(joint_state(0, "short"))
        t0 = time.monotonic()
        short = graph.call(graph.stop, StopRecording.Request(
            recording_id=again.recording_id, expect_topics=[JS], expect_counts=[5],
            expect_timeout_s=0.5))
        waited_s = time.monotonic() - t0
        bad = graph.call(graph.stop, StopRecording.Request(
            recording_id="nothing-open", expect_topics=[JS], expect_counts=[]))
    assert stopped.success and stopped.missing == "", stopped.missing
    counts = summary_of(Path(stopped.path)).statistics.channel_message_counts
    channels = summary_of(Path(stopped.path)).channels
    assert {channels[c].topic: n for c, n in counts.items()}[JS] == 40
    assert short.success and short.missing == f"{JS}: 1 of 5 messages after 0.5 s", short.missing
    assert waited_s >= 0.5 and summary_of(Path(short.path)).statistics is not None
    assert not bad.success and "equal lengths" in bad.message


@pytest.mark.graph
def test_sigterm_finalizes_the_file(graph: Graph, tmp_path: Path) -> None:
    with start_recorder(tmp_path, "autostart:=true", "label:=term") as proc:
        graph.wait_recorder_on([JS])
        path = _recording_file(tmp_path)
        for i in range(10):
            graph.js.publish(joint_state(i, "term"))
        wait_counts(path, {JS: 10})
        proc.signal(signal.SIGTERM)
        assert proc.proc.wait(timeout=10.0) == 0, proc.output()
    summary = summary_of(path)
    assert summary is not None and summary.statistics.message_count == sum(counts(path).values())
    assert len(list(read_ros2_messages(path, topics=[JS]))) == 10
    with AnyReader([path]) as reader:
        assert sum(1 for c, _, _ in reader.messages() if c.topic == JS) == 10


@pytest.mark.graph
def test_kill_9_leaves_a_file_readable_up_to_its_last_chunk(graph: Graph, tmp_path: Path) -> None:
    with start_recorder(tmp_path, "autostart:=true", "label:=crash") as proc:
        graph.wait_recorder_on([JS])
        path = _recording_file(tmp_path)
        deadline, i = time.monotonic() + 2.0, 0
        while time.monotonic() < deadline:  # 50 Hz for 2 s
            graph.js.publish(joint_state(i, "crash"))
            i += 1
            time.sleep(0.02)
        wait_counts(path, {JS: 1})
        proc.signal(signal.SIGKILL)
        proc.proc.wait(timeout=10.0)
    with path.open("rb") as stream:
        assert stream.read()[-8:] != b"\x89MCAP0\r\n"  # no footer: really cut off
        stream.seek(0)
        reader = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        positions = []
        try:
            for _, channel, _, message in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == JS:
                    positions.append(message.position[0])
        except Exception:  # the torn last chunk; everything before it was yielded
            pass
    assert len(positions) > 0
    first = round(positions[0] / 0.1)
    assert positions == pytest.approx([0.1 * k for k in range(first, first + len(positions))])
    # the next recorder names the unfinished file when it starts
    with start_recorder(tmp_path, name="recorder_after_crash") as proc:
        wait_until(lambda: "unfinished recording" in proc.output(), 30.0,
                   what="the recorder to report the unfinished file")
        assert path.name in proc.output() and "ros2 bag recover" in proc.output()


@pytest.mark.graph
def test_bad_parameters_exit_with_status_2(tmp_path: Path) -> None:
    bad = [start_recorder(tmp_path, "chunk_size_bytes:=10", name="bad_chunk"),
           start_recorder(tmp_path, "autostart:=maybe", name="bad_type")]
    for proc, needle in zip(bad, ("chunk_size_bytes", "autostart")):
        with proc:
            assert proc.proc.wait(timeout=20.0) == 2
            assert "bad parameter" in proc.output() and needle in proc.output()
