"""scripts/replay (ros2cli_lite.replay): recordings republished as if live.

Recordings are written with the project's MCAP writer (explicit log times); the replay runs
as a separate process and a subscriber in this process (its own rclpy context, spun in a
thread) checks payloads byte for byte, timing, QoS and the file-error handling.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Iterator

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from graph_utils import REPO_ROOT, ros_env, wait_until  # noqa: E402
from wam_sim.mcap_reader import open_recording  # noqa: E402
from wam_sim.mcap_recording import McapRecordingWriter, OfferedQos  # noqa: E402
from wam_sim.message_definitions import get_full_text  # noqa: E402
from ros2cli_lite.replay import qos_from_offers  # noqa: E402

pytestmark = pytest.mark.graph

T0 = 1_700_000_000_000_000_000  # ns
JS, TL, OTHER = "/joint_states", "/robot_description", "/other"
JS_TIMES_S = [0.0, 0.1, 0.25, 0.3, 0.5, 0.8, 1.0, 1.2, 1.5]
LATCHED = OfferedQos(durability="transient_local", depth=1)


def joint_state(i: int) -> bytes:
    msg = JointState(name=["j1", "j2"], position=[float(i), -0.5 * i])
    msg.header.stamp.sec, msg.header.frame_id = 100 + i, "base"
    return serialize_message(msg)


def text(value: str) -> bytes:
    return serialize_message(String(data=value))


# Serialized once: CDR padding bytes are not initialized by the serializer, so two
# serializations of one message can differ; "byte-equal" compares against what was written.
JS_DATA = [joint_state(i) for i in range(max(len(JS_TIMES_S), 8))]
TEXT_DATA = {v: text(v) for v in ("a", "b", "<robot name='wam'/>")}


def same_payloads(received: list[tuple[bytes, float]], written: list[bytes]) -> bool:
    """Received payloads equal the written ones, up to the transport's alignment padding.

    Fast DDS pads a serialized payload with zeros to a multiple of 4 bytes (a String 'a' is
    10 CDR bytes, 12 on the wire); every byte the replay published must arrive unchanged.
    """
    if len(received) != len(written):
        return False
    for (data, _), original in zip(received, written):
        extra = data[len(original):]
        if data[:len(original)] != original or len(extra) > 3 or extra.strip(b"\0"):
            return False
    return True


def add_topics(writer: McapRecordingWriter) -> None:
    writer.add_topic(JS, "sensor_msgs/msg/JointState",
                     get_full_text("sensor_msgs/msg/JointState"), [OfferedQos()])
    writer.add_topic(TL, "std_msgs/msg/String", get_full_text("std_msgs/msg/String"), [LATCHED])
    writer.add_topic(OTHER, "std_msgs/msg/String", get_full_text("std_msgs/msg/String"),
                     [OfferedQos(reliability="best_effort")])


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """/robot_description at 0 s, /joint_states at JS_TIMES_S, /other at 0.2 s and 0.9 s."""
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    writer = McapRecordingWriter(path)
    add_topics(writer)
    writer.write(TL, TEXT_DATA["<robot name='wam'/>"], T0)
    for i, t in enumerate(JS_TIMES_S):
        writer.write(JS, JS_DATA[i], T0 + int(t * 1e9))
    writer.write(OTHER, TEXT_DATA["a"], T0 + 200_000_000)
    writer.write(OTHER, TEXT_DATA["b"], T0 + 900_000_000)
    writer.close()
    return path


class Listener:
    """Raw subscriptions in this process; records (topic, payload, publication time in s).

    The time is the DDS source timestamp (when the replay wrote the sample): it measures the
    replay's timing without this process's scheduling or a retransmission adding noise.
    """

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("replay_listener", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        # Held while spinning: subscriptions are created/destroyed only between spins, so
        # the executor never takes from one that is being destroyed.
        self.spin_lock = threading.Lock()
        self.received: list[tuple[str, bytes, float]] = []
        self.subscriptions: list = []
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            with self.spin_lock:
                try:
                    self.executor.spin_once(timeout_sec=0.05)
                except Exception:  # noqa: BLE001 - shutdown races end the thread
                    return
            time.sleep(0.001)  # let subscribe()/reset() take the lock

    def subscribe(self, topic: str, msg_type: type, qos: QoSProfile) -> None:
        def callback(data: bytes, info: dict) -> None:
            with self.lock:
                self.received.append((topic, data, info["source_timestamp"] * 1e-9))
        with self.spin_lock:
            self.subscriptions.append(
                self.node.create_subscription(msg_type, topic, callback, qos, raw=True))

    def reset(self) -> None:
        with self.spin_lock:
            for sub in self.subscriptions:
                self.node.destroy_subscription(sub)
            self.subscriptions.clear()
        with self.lock:
            self.received.clear()

    def on(self, topic: str) -> list[tuple[bytes, float]]:
        with self.lock:
            return [(d, t) for name, d, t in self.received if name == topic]

    def close(self) -> None:
        with self.spin_lock:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)
        self.thread.join(timeout=2.0)


@pytest.fixture(scope="module")
def listener() -> Iterator[Listener]:
    node = Listener()
    yield node
    node.close()


@pytest.fixture
def fresh(listener: Listener) -> Iterator[Listener]:
    listener.reset()
    yield listener
    listener.reset()


_started: list[subprocess.Popen] = []


def start_replay(*args: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "ros2cli_lite.replay", *args],
                            env=ros_env(), cwd=REPO_ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _started.append(proc)
    return proc


@pytest.fixture(autouse=True)
def no_replay_left_behind() -> Iterator[None]:
    """A test that fails half-way must not leave its replay running."""
    yield
    while _started:
        proc = _started.pop()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def finish(proc: subprocess.Popen, timeout_s: float = 20.0) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"replay did not finish in {timeout_s} s:\n{err}")
    return proc.returncode, out, err


RELIABLE = QoSProfile(depth=100)
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
LATE_LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_qos_follows_the_recorded_offers() -> None:
    latched = qos_from_offers("- reliability: reliable\n  durability: transient_local\n"
                              "  depth: 1\n")
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    mixed = qos_from_offers("- durability: transient_local\n- durability: volatile\n")
    assert mixed.durability == DurabilityPolicy.VOLATILE
    assert qos_from_offers("- reliability: best_effort\n").reliability == \
        ReliabilityPolicy.BEST_EFFORT
    old_style = qos_from_offers("- reliability: 2\n  durability: 1\n  depth: 5\n")  # rosbag2 < 9
    assert (old_style.reliability, old_style.durability, old_style.depth) == \
        (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL, 5)
    assert qos_from_offers("").reliability == ReliabilityPolicy.RELIABLE


def test_replay_is_byte_equal_and_timed(recording: Path, fresh: Listener) -> None:
    fresh.subscribe(JS, JointState, RELIABLE)
    fresh.subscribe(OTHER, String, BEST_EFFORT)
    fresh.subscribe(TL, String, LATE_LATCHED)
    rc, _, err = finish(start_replay(str(recording), "--wait-for-subscribers", "15"))
    assert rc == 0, err
    assert "[replay] done: published 12 messages" in err

    received = fresh.on(JS)
    assert same_payloads(received, JS_DATA[:len(JS_TIMES_S)])
    for k in range(1, len(JS_TIMES_S)):
        gap = received[k][1] - received[k - 1][1]
        expected = JS_TIMES_S[k] - JS_TIMES_S[k - 1]
        assert abs(gap - expected) <= 0.2 * expected + 0.02, (k, gap, expected)
    assert same_payloads(fresh.on(OTHER), [TEXT_DATA["a"], TEXT_DATA["b"]])
    assert same_payloads(fresh.on(TL), [TEXT_DATA["<robot name='wam'/>"]])


def test_a_late_subscriber_gets_the_latched_description(recording: Path,
                                                        fresh: Listener) -> None:
    """A subscriber to the transient-local topic that joins mid-replay still gets the
    description. Timing is judged above, with every subscriber there from the start: here the
    replay's writer matches a new reader while it publishes, and a fresh-clone run (load 1.3)
    saw the /joint_states message right after the join 278 ms late. (Another run saw message
    2, before the join, 228 ms late; that one this split does not explain.)"""
    fresh.subscribe(JS, JointState, RELIABLE)
    proc = start_replay(str(recording), "--wait-for-subscribers", "15")
    wait_until(lambda: len(fresh.on(JS)) >= 3, 20, what="first /joint_states")
    fresh.subscribe(TL, String, LATE_LATCHED)
    wait_until(lambda: fresh.on(TL), 5, what="latched /robot_description for a late joiner")
    rc, _, err = finish(proc)
    assert rc == 0, err
    assert same_payloads(fresh.on(JS), JS_DATA[:len(JS_TIMES_S)])
    assert same_payloads(fresh.on(TL), [TEXT_DATA["<robot name='wam'/>"]])


def test_rate_two_halves_the_duration_and_topics_filter(recording: Path,
                                                         fresh: Listener) -> None:
    fresh.subscribe(JS, JointState, RELIABLE)
    fresh.subscribe(OTHER, String, BEST_EFFORT)
    rc, _, err = finish(start_replay(str(recording), "--rate", "2", "--topics", JS,
                                     "--wait-for-subscribers", "15"))
    assert rc == 0, err
    times = [t for _, t in fresh.on(JS)]
    assert len(times) == len(JS_TIMES_S)
    expected = JS_TIMES_S[-1] / 2
    assert abs((times[-1] - times[0]) - expected) <= 0.2 * expected + 0.02
    assert fresh.on(OTHER) == []  # filtered out


def write_truncated(tmp_path: Path) -> tuple[Path, Path, int]:
    """Two flushed chunks of 4 messages each; returns (cut after chunk 2, cut inside it,
    messages in complete chunks of the second file)."""
    now = [0.0]
    path = tmp_path / "crash.mcap"
    writer = McapRecordingWriter(path, compression="", monotonic=lambda: now[0])
    add_topics(writer)
    sizes = []
    for batch in range(2):
        for i in range(4):
            k = batch * 4 + i
            writer.write(JS, JS_DATA[k], T0 + k * 50_000_000)
        now[0] += 1.0
        assert writer.flush_if_due()
        sizes.append(path.stat().st_size)
    writer.write(JS, joint_state(99), T0 + 10**9)  # still in memory: lost in a crash
    data = path.read_bytes()
    writer.close()
    whole, cut = tmp_path / "killed.mcap", tmp_path / "cut.mcap"
    whole.write_bytes(data[:sizes[1]])
    # Halfway into the second flush: inside chunk 2 (its message index follows it).
    cut.write_bytes(data[:(sizes[0] + sizes[1]) // 2])
    return whole, cut, 4


def test_truncated_file_replays_its_complete_chunks(tmp_path: Path, fresh: Listener) -> None:
    whole, cut, in_first_chunk = write_truncated(tmp_path)
    assert [m.data for m in open_recording(whole).messages()] == JS_DATA[:8]
    fresh.subscribe(JS, JointState, RELIABLE)
    rc, _, err = finish(start_replay(str(cut), "--wait-for-subscribers", "15"))
    assert rc == 0, err
    assert "was not finalized" in err
    assert same_payloads(fresh.on(JS), JS_DATA[:in_first_chunk])


def test_ctrl_c_stops_a_looping_replay(recording: Path, fresh: Listener) -> None:
    fresh.subscribe(JS, JointState, RELIABLE)
    proc = start_replay(str(recording), "--loop", "--rate", "4", "--topics", JS,
                        "--wait-for-subscribers", "15")
    try:
        wait_until(lambda: len(fresh.on(JS)) > len(JS_TIMES_S) + 2, 20,
                   what="a second loop")
    finally:
        proc.send_signal(signal.SIGINT)
    rc, _, err = finish(proc, 10)
    assert rc == 0 and "interrupted" in err and "Traceback" not in err, err


@pytest.mark.parametrize("make_args, expected", [
    (lambda d, rec: [str(d / "missing.mcap")], "does not exist"),
    (lambda d, rec: [str(d)], "without an .mcap file"),
    (lambda d, rec: [str(d / "notes.txt")], "is not an MCAP file"),
    (lambda d, rec: [str(rec), "--rate", "0"], "must be a positive finite number"),
    (lambda d, rec: [str(rec), "--rate", "nan"], "must be a positive finite number"),
    (lambda d, rec: [str(rec), "--rate", "-2"], "must be a positive finite number"),
    (lambda d, rec: [str(rec), "--topics", "/nope"], "recorded topics: /joint_states, /other,"
                                                     " /robot_description"),
], ids=["missing", "empty-dir", "not-mcap", "rate-0", "rate-nan", "rate-negative",
        "unknown-topic"])
def test_bad_inputs_exit_2_with_a_message(tmp_path: Path, recording: Path, make_args: object,
                                          expected: str) -> None:
    (tmp_path / "notes.txt").write_text("not a recording\n")
    args = make_args(tmp_path, recording)  # type: ignore[operator]
    result = subprocess.run([sys.executable, "-m", "ros2cli_lite.replay", *args],
                            env=ros_env(), cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=30)
    assert result.returncode == 2, result.stderr
    assert expected in result.stderr and "Traceback" not in result.stderr


def test_wrapper_script_reports_errors_like_the_module(tmp_path: Path) -> None:
    result = subprocess.run([str(REPO_ROOT / "scripts" / "replay"), str(tmp_path / "x.mcap")],
                            env=ros_env(), cwd=REPO_ROOT, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2 and "does not exist" in result.stderr, result.stderr
