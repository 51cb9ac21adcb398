"""Recorder node: every topic of the graph, one MCAP file per run.

    python -m wam_sim.recorder_node [--ros-args -p output_dir:=runs -p autostart:=true
                                     -p label:=demo]

Services (node ``recorder``):

* ``/recorder/start`` (pregrasp_msgs/srv/StartRecording): open ``<output_dir>/<UTC
  time>_<label>.mcap`` (never overwriting: ``_2``, ``_3`` ... on a name clash) and reply its
  recording id. The open recording belongs to its caller (`wam_sim.recording_ownership`):
  another caller's start is refused while it is open, its owner's start replaces it, a start
  with its id is answered with the same file, and it is finalized by the next start once its
  owner has left the graph. An autostarted recording has the id ``autostart``.
* ``/recorder/stop`` (pregrasp_msgs/srv/StopRecording): finalize the recording with the given
  id; reply path and count.

Every topic with at least one publisher is subscribed as raw CDR, hidden action status topics
(``/x/_action/status``) and ``/rosout`` included, except the types `mcap_ros2` cannot decode
(``/x/_action/feedback``'s ``X_FeedbackMessage``, service events: one such channel would stop
its reader midway; the project's action servers publish the feedback on ``/x/feedback`` too,
`pregrasp_runtime.goal_feedback`), with the QoS
rosbag2 adapts to the offers (reliable / transient local only if every publisher offers it),
so latched topics such as ``/robot_description`` are received. Between recordings only the
transient-local topics stay subscribed (a volatile one is subscribed when a recording starts:
the start rescans the graph and replies once every new subscription has matched its
publishers, bounded by MATCH_WAIT_S; receiving the 50 Hz /joint_states to drop it was most of
the idle recorder's cost, issue 14); the latest message of each transient-local topic is kept
(one per latched publisher) and written at the start of every file, stamped with the file's start time
as rosbag2's repeat-transient-local design does, so every run's file has
``/robot_description``. ``/rosout`` is transient local too but is not repeated (old log lines
are not state). Log time is the time of reception in rmw (the system clock, which is the
ROS clock unless use_sim_time; with use_sim_time the ROS clock when taken); publish time is the
DDS source timestamp. Messages are taken in batches, every 0.1 s (INTAKE_BATCH_PERIOD_S).

The file is finalized on stop, SIGINT and SIGTERM; after SIGKILL it is readable up to its last
flushed chunk: at most the open chunk is lost (< 64 KiB, at most 1.2 x flush_period_s = 0.6 s of
messages). Bad parameters exit with status 2.

Parameters: output_dir (default <PREGRASP_ROOT or cwd>/runs), autostart (false), label ("run",
for autostart and for a start request with an empty label), discovery_period_s (0.5 s),
flush_period_s (0.5 s), chunk_size_bytes (65536), compression (zstd | lz4 | none).
"""
from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Callable, Mapping, Sequence

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node

from pregrasp_msgs.srv import StartRecording, StopRecording
from pregrasp_runtime.intake import Intake, Ticker
from pregrasp_runtime.node_runtime import declare_start_up_parameter, print_error, run_nodes
from wam_sim.mcap_recording import McapRecordingWriter, RecordingSummary
from wam_sim.mcap_recovery import unfinished_recordings
from wam_sim.recorder_topics import RecordedTopic, TopicTable
from wam_sim.recording_ownership import (OpenRecording, StartDecision, decide_start,
                                         new_recording_id, stop_refusal)
from wam_sim.recorder_config import (ParameterError, RecorderConfig, default_output_dir,
                                     sanitize_label, validated_config)

# The intake wakes at most every INTAKE_BATCH_PERIOD_S [s] and takes what queued meanwhile: one
# wake-up per period instead of one per message (a 50 Hz /joint_states alone woke it 50 times
# a second; issue 14). Messages wait in rmw's queue, not lost; the log time is their reception
# time in rmw, not the (up to one period later) time of the take.
INTAKE_BATCH_PERIOD_S = 0.1
# Transient local, but history rather than state: repeating another run's last log line at
# the start of a file would read as if it happened in this run.
NOT_REPEATED_TOPICS = frozenset({"/rosout"})
AUTOSTART_RECORDING_ID = "autostart"  # stop an autostarted recording with this id
MAX_EXPECT_TIMEOUT_S = 30.0  # longest wait for a stop's expected messages [s]



class RecorderNode(Node):
    """See the module docstring. All recorder state is guarded by `_lock`."""

    def __init__(self, config: RecorderConfig | None = None) -> None:
        super().__init__("recorder")
        try:
            self.config = config if config is not None else self._read_parameters()
        except ParameterError:
            self.destroy_node()
            raise
        self._lock = threading.RLock()
        self._writer: McapRecordingWriter | None = None
        self._open: OpenRecording | None = None  # set exactly when _writer is
        # Messages arrive on the intake's thread, not the executor: on the executor a 50 Hz
        # /joint_states cost 28 % of one core in wait-set rebuilds alone (pregrasp_runtime.intake).
        self._intake = Intake(self, "messages", batch_period_s=INTAKE_BATCH_PERIOD_S)
        self._table = TopicTable(self, self._intake, self._lock,
                                 on_message=self._message_callback,
                                 on_new_topic=self._on_new_topic,
                                 recording=lambda: self._writer is not None)
        # The services are serialized with each other. Discovery and flushing run on ticker
        # threads (pregrasp_runtime.intake.Ticker: the 10 Hz flush timer alone cost 1.4 % of one
        # core on the executor), concurrently with the services: every change of recorder
        # state, theirs and discovery's, is made under `_lock`.
        self._control = MutuallyExclusiveCallbackGroup()
        self.create_service(StartRecording, "~/start", self._on_start,
                            callback_group=self._control)
        self.create_service(StopRecording, "~/stop", self._on_stop, callback_group=self._control)
        self._report_unfinished()
        self._table.discover()
        self._tickers = [
            Ticker(self, "discovery", self.config.discovery_period_s, self._table.discover),
            # Checks 5x per flush period, so a chunk reaches the disk at most 1.2 periods old.
            Ticker(self, "flush", self.config.flush_period_s / 5.0, self._flush)]
        if self.config.autostart:
            self.start_recording(self.config.label, AUTOSTART_RECORDING_ID)

    def _report_unfinished(self) -> None:
        """Warn about recordings an earlier, killed recorder left without footer: mcap and
        rosbag2 refuse them until ``ros2 bag recover`` rewrites them."""
        unfinished = unfinished_recordings(self.config.output_dir)
        if unfinished:
            self.get_logger().warning(
                f"{len(unfinished)} unfinished recording(s) in {self.config.output_dir} (a "
                f"recorder was killed): {', '.join(p.name for p in unfinished)}; repair with "
                "'ros2 bag recover FILE'")

    # -- parameters ----------------------------------------------------------------------------

    def _read_parameters(self) -> RecorderConfig:
        defaults = RecorderConfig(output_dir=default_output_dir())
        try:
            get = {name: declare_start_up_parameter(self, name, value, description)
                   for name, value, description in (
                ("output_dir", str(defaults.output_dir), "where recordings are written"),
                ("autostart", defaults.autostart, "open a recording of every topic at start"),
                ("label", defaults.label, "the autostarted recording's file label"),
                ("discovery_period_s", defaults.discovery_period_s,
                 "how often a recording looks for new topics [s]"),
                ("flush_period_s", defaults.flush_period_s, "how often the file is flushed [s]"),
                ("chunk_size_bytes", defaults.chunk_size_bytes, "MCAP chunk size [bytes]"),
                ("compression", defaults.compression, "MCAP chunk compression"))}
        except (ParameterException, InvalidParameterTypeException,
                InvalidParameterValueException) as exc:
            raise ParameterError(str(exc)) from None
        return validated_config(get)

    # -- messages ------------------------------------------------------------------------------

    def _message_callback(self, topic: str) -> Callable[[bytes, dict[str, Any]], None]:
        def callback(data: bytes, info: dict[str, Any]) -> None:
            self._on_message(topic, data, info)
        return callback

    def _on_message(self, name: str, data: bytes, info: dict[str, Any]) -> None:
        # Log time [ns]: rmw's reception time of the message (Fast DDS stamps it with the
        # system clock, CLOCK_REALTIME), which is the ROS clock the recorder read here before
        # batching (RCL_ROS_TIME is system time unless use_sim_time). Under simulated time, or
        # without a reception stamp, the ROS clock at the take is used instead.
        clock = self.get_clock()
        log_time = int(info.get("received_timestamp") or 0)
        if not log_time or clock.ros_time_is_active:
            log_time = clock.now().nanoseconds
        publish_time = int(info.get("source_timestamp") or log_time)
        with self._lock:
            topic = self._table.topics.get(name)
            if (topic is not None and topic.transient_local
                    and name not in NOT_REPEATED_TOPICS):
                topic.latched.append((bytes(data), publish_time))
            writer = self._writer
        if writer is not None:
            writer.write(name, data, log_time, publish_time)

    def _flush(self) -> None:
        writer = self._writer
        if writer is not None:
            writer.flush_if_due()

    def destroy_node(self) -> None:
        """Stop the tickers and the intake thread (and its subscriptions) before the node
        goes."""
        for ticker in getattr(self, "_tickers", ()):
            ticker.stop()
        intake = getattr(self, "_intake", None)   # absent if the parameters were refused
        if intake is not None:
            intake.close()
        super().destroy_node()

    # -- recordings ----------------------------------------------------------------------------

    def _add_to_writer(self, writer: McapRecordingWriter, topic: RecordedTopic) -> None:
        writer.add_topic(topic.name, topic.type_name, topic.definition, topic.offered,
                         topic.type_hash)

    def _on_new_topic(self, topic: RecordedTopic) -> None:
        if self._writer is not None:   # called under _lock
            self._add_to_writer(self._writer, topic)

    def start_recording(self, label: str, recording_id: str = "",
                        owner: str = "") -> StartReply:
        """Decide a start by `owner` for `recording_id` (recording_ownership.decide_start) and
        open a new file unless it is the open one or refused. Raises OSError."""
        with self._lock:
            decision = decide_start(self._open, recording_id, owner,
                                    self.get_fully_qualified_node_names() if self._open else ())
            if decision in (StartDecision.SAME, StartDecision.REFUSE):
                return StartReply(decision, None, self._open)
            previous = self._close_locked()
            stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
            base = f"{stamp}_{sanitize_label(label)}"
            recording_id = recording_id or new_recording_id()
            for attempt in range(1, 1000):
                path = self.config.output_dir / (base + (f"_{attempt}" if attempt > 1 else "")
                                                 + ".mcap")
                try:
                    writer = McapRecordingWriter(
                        path, chunk_size_bytes=self.config.chunk_size_bytes,
                        flush_period_s=self.config.flush_period_s,
                        compression=self.config.compression,
                        custom_data={"label": sanitize_label(label), "recorder": "wam_sim",
                                     "recording_id": recording_id, "owner": owner})
                    break
                except FileExistsError:
                    continue
            else:
                raise FileExistsError(f"no free file name for {base} in {self.config.output_dir}")
            start_time = self.get_clock().now().nanoseconds
            try:
                for topic in self._table.topics.values():
                    self._add_to_writer(writer, topic)
                    for data, publish_time in topic.latched:
                        writer.write(topic.name, data, start_time, publish_time)
            except BaseException:
                writer.close()  # leave a valid (if short) file rather than a torn one
                raise
            self._writer = writer
            self._open = OpenRecording(recording_id, owner, str(path))
        opened = self._open
        self._table.subscribe_volatile()
        self.get_logger().info(f"recording to {path} (id {recording_id}, owner "
                               f"{owner or 'anonymous'})")
        return StartReply(decision, previous, opened)

    def stop_recording(self, recording_id: str, expected: Mapping[str, int] | None = None,
                       timeout_s: float = 0.0) -> tuple[RecordingSummary, str] | str:
        """Finalize the open file if `recording_id` is its id, after waiting up to `timeout_s`
        [s] for the `expected` message counts per topic (what the caller published); the
        summary and which expected messages did not arrive ('' = none), or why not."""
        with self._lock:
            refusal = stop_refusal(self._open, recording_id)
            if refusal:
                return refusal
            writer = self._writer
        missing = self._wait_for(writer, dict(expected or {}), timeout_s)
        with self._lock:
            summary = self._close_locked()
        self._table.unsubscribe_volatile()
        if missing:
            self.get_logger().warning(f"finalized {summary.path} without {missing}")
        return summary, missing

    @staticmethod
    def _wait_for(writer: McapRecordingWriter, expected: dict[str, int],
                  timeout_s: float) -> str:
        """Poll (every 10 ms, the messages arrive on other threads) until the file holds the
        expected counts or `timeout_s` passed; what is still missing ('' = nothing)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            counts = writer.summary().topic_message_counts
            short = {t: (n, counts.get(t, 0)) for t, n in expected.items() if counts.get(t, 0) < n}
            if not short or time.monotonic() >= deadline:
                return "; ".join(f"{t}: {got} of {n} messages after {timeout_s:g} s"
                                 for t, (n, got) in sorted(short.items()))
            time.sleep(0.01)

    def prepare_shutdown(self) -> None:
        """Finalize the open file before the executor stops (called by the node runtime on
        SIGINT/SIGTERM), so no message callback races a closing context."""
        with self._lock:
            self._close_locked()

    def _close_locked(self) -> RecordingSummary | None:
        writer, self._writer, self._open = self._writer, None, None
        if writer is None:
            return None
        summary = writer.close()
        self.get_logger().info(f"finalized {summary.path} ({summary.message_count} messages)")
        return summary

    def _on_start(self, request: StartRecording.Request,
                  response: StartRecording.Response) -> StartRecording.Response:
        try:
            reply = self.start_recording(request.label or self.config.label,
                                         request.recording_id, request.owner)
        except OSError as exc:
            response.success, response.message = False, f"cannot start recording: {exc}"
            return response
        opened = reply.recording
        response.path, response.recording_id = opened.path, opened.recording_id
        if reply.decision is StartDecision.REFUSE:
            response.success = False
            response.recording_id = ""  # the id is the owner's key: not handed to others
            response.message = (f"recording {opened.recording_id!r} by "
                                f"{opened.owner or 'an anonymous caller'} is in progress "
                                f"({opened.path}); only its owner can stop it")
            return response
        response.success = True
        response.message = ("already recording (this id)" if reply.decision is StartDecision.SAME
                            else "recording")
        if reply.previous is not None:
            why = ("its owner left the graph" if reply.decision is StartDecision.REPLACE_ORPHAN
                   else "same owner")
            response.message += (f" (finalized the previous file {reply.previous.path} first, "
                                 f"{reply.previous.message_count} messages: {why})")
        return response

    def _on_stop(self, request: StopRecording.Request,
                 response: StopRecording.Response) -> StopRecording.Response:
        if len(request.expect_topics) != len(request.expect_counts) \
                or not math.isfinite(request.expect_timeout_s) \
                or not 0.0 <= request.expect_timeout_s <= MAX_EXPECT_TIMEOUT_S:
            response.success = False
            response.message = (f"expect_topics ({len(request.expect_topics)}) and expect_counts "
                                f"({len(request.expect_counts)}) need equal lengths and "
                                f"expect_timeout_s must be in [0, {MAX_EXPECT_TIMEOUT_S:g}] s, "
                                f"got {request.expect_timeout_s}")
            return response
        reply = self.stop_recording(request.recording_id,
                                    dict(zip(request.expect_topics, request.expect_counts)),
                                    request.expect_timeout_s)
        if isinstance(reply, str):
            response.success, response.message = False, reply
            return response
        summary, response.missing = reply
        response.success, response.path = True, str(summary.path)
        response.message_count = summary.message_count
        response.message = (f"{summary.message_count} messages on "
                            f"{len(summary.topic_message_counts)} topics")
        return response


@dataclass(frozen=True)
class StartReply:
    """What a start did: its decision, the file it finalized first (if any), and the open
    recording (the new one, or on SAME/REFUSE the one already open)."""

    decision: StartDecision
    previous: RecordingSummary | None
    recording: OpenRecording


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; 0 on a clean stop, 2 on bad parameters."""
    return run_nodes([RecorderNode], argv, report_bad_args=print_error("recorder: bad arguments: "),
                     report_bad_config=print_error("recorder: bad parameter: "))


if __name__ == "__main__":
    sys.exit(main())
