"""Republish an MCAP recording as if it were live (``scripts/replay``, ``ros2 bag play``).

    python -m ros2cli_lite.replay RUN.mcap [--rate R] [--loop] [--topics T ...]
                                   [--delay S] [--start-offset S] [--wait-for-subscribers [S]]

* Timing: a message is published when the wall time since the start reaches its log-time
  offset from the recording's first message, divided by `--rate` (so ``--rate 2`` plays twice
  as fast). ``--topics`` selects topics without shifting the time line, as rosbag2 does.
* Payloads: the stored CDR bytes are published unchanged (rclpy publishes ``bytes`` as a
  serialized message), so subscribers receive byte-identical messages.
* QoS: each topic is offered what its recorded publishers offered (``offered_qos_profiles``
  channel metadata): reliable unless every recorded publisher was best effort, transient
  local only if every recorded publisher was (then late subscribers still get the latest
  ``/robot_description``; the publisher keeps it until the replay ends).
* A file cut off by a crash replays up to its last complete chunk (see `wam_sim.mcap_reader`).
* Errors a user can make (missing, unreadable or non-MCAP file, unknown ``--topics``,
  rate <= 0 or nan) exit with status 2 and one message, no traceback. Ctrl-C (or SIGTERM)
  stops the replay and exits 0. Progress goes to stderr; stdout stays empty.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from types import FrameType
from typing import Any, Sequence, TextIO

import yaml

from wam_sim.mcap_reader import Recording, RecordingError, TopicInfo, open_recording
from ros2cli_lite.msg_types import InterfaceTypeError, get_message

__all__ = ["add_play_arguments", "main", "play", "qos_from_offers"]

DEFAULT_DEPTH = 10  # rosbag2's default when the recorded history depth is unknown (0)
ACK_TIMEOUT_S = 1.0  # at the end, let reliable subscribers acknowledge the last messages
_PROGRESS_PERIOD_TTY_S = 0.1
_PROGRESS_PERIOD_LOG_S = 1.0
_TICK_S = 0.05  # longest sleep, so Ctrl-C and progress stay responsive
MIN_LOOP_PERIOD_S = 0.1


def positive_rate(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got '{text}'") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got '{text}'")
    return value


def non_negative_seconds(text: str) -> float:
    """argparse type: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got '{text}'") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got '{text}'")
    return value


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    """The options shared by ``scripts/replay`` and ``ros2 bag play`` (rosbag2 spellings)."""
    parser.add_argument("bag_path", help="MCAP file (or a bag directory holding one)")
    parser.add_argument("-r", "--rate", type=positive_rate, default=1.0,
                        help="playback speed factor (default 1.0; 2 = twice as fast)")
    parser.add_argument("-l", "--loop", action="store_true",
                        help="play again from the start when the end is reached")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="play only these topics (default: all recorded topics)")
    parser.add_argument("-d", "--delay", type=non_negative_seconds, default=0.0,
                        help="seconds to wait after creating the publishers (default 0)")
    parser.add_argument("--start-offset", type=non_negative_seconds, default=0.0,
                        help="skip the first SECONDS of the recording")
    parser.add_argument("--wait-for-subscribers", type=non_negative_seconds, nargs="?",
                        const=10.0, default=None, metavar="SECONDS",
                        help="before playing, wait (up to SECONDS, default 10) until every "
                             "played volatile topic has a subscriber, so none misses the "
                             "start (transient-local topics keep their data for late joiners)")
    parser.add_argument("-s", "--storage", choices=["mcap"], default="mcap",
                        help="storage plugin (only mcap)")


def _policy(value: Any, names: dict[str, str], numbers: dict[int, str]) -> str:
    """A recorded policy: a name (rosbag2 metadata v9) or an enum number (older bags)."""
    if isinstance(value, bool):
        return "unknown"
    if isinstance(value, int):
        return numbers.get(value, "unknown")
    return names.get(str(value).strip().lower(), "unknown")


def qos_from_offers(offered_qos_yaml: str) -> Any:
    """The QoSProfile to publish a recorded topic with (see the module docstring)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        offers = yaml.safe_load(offered_qos_yaml) if offered_qos_yaml else []
    except yaml.YAMLError:
        offers = []
    offers = [o for o in offers if isinstance(o, dict)] if isinstance(offers, list) else []
    reliabilities = {_policy(o.get("reliability"), {"reliable": "reliable",
                                                    "best_effort": "best_effort"},
                             {1: "reliable", 2: "best_effort"}) for o in offers}
    durabilities = {_policy(o.get("durability"), {"transient_local": "transient_local",
                                                  "volatile": "volatile"},
                            {1: "transient_local", 2: "volatile"}) for o in offers}
    depths = [o.get("depth") for o in offers if isinstance(o.get("depth"), int)]
    depth = max([d for d in depths if d > 0], default=DEFAULT_DEPTH)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        # A reliable publisher also serves best-effort subscribers; the reverse fails.
        reliability=(ReliabilityPolicy.BEST_EFFORT if reliabilities == {"best_effort"}
                     else ReliabilityPolicy.RELIABLE),
        # Mixed offers fall back to volatile, as rosbag2 does: no stale re-delivery.
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if durabilities == {"transient_local"}
                    else DurabilityPolicy.VOLATILE))


class _Progress:
    """One status line on stderr: rewritten in place on a terminal, a line per second else."""

    def __init__(self, stream: TextIO, total: int, duration_s: float) -> None:
        self._stream = stream
        self._tty = stream.isatty()
        self.total = total
        self._duration_s = duration_s
        self._last = 0.0
        self._dirty = False

    def update(self, position_s: float, published: int, loop: int, force: bool = False) -> None:
        now = time.monotonic()
        period = _PROGRESS_PERIOD_TTY_S if self._tty else _PROGRESS_PERIOD_LOG_S
        if not force and now - self._last < period:
            return
        self._last = now
        loop_text = f"  loop {loop + 1}" if loop else ""
        line = (f"[replay] {position_s:8.2f} / {self._duration_s:.2f} s  "
                f"{published}/{self.total} msgs{loop_text}")
        self._stream.write(("\r" + line + "\x1b[K") if self._tty else line + "\n")
        self._stream.flush()
        self._dirty = self._tty

    def finish(self, text: str) -> None:
        if self._dirty:
            self._stream.write("\n")
        self._stream.write(f"[replay] {text}\n")
        self._stream.flush()


def _select_topics(recording: Recording, requested: Sequence[str] | None,
                   parser: argparse.ArgumentParser) -> list[TopicInfo]:
    if not requested:
        return list(recording.topics.values())
    unknown = [t for t in requested if t not in recording.topics]
    if unknown:
        parser.error(f"topic(s) not in '{recording.path.name}': {', '.join(unknown)}; "
                     f"recorded topics: {', '.join(sorted(recording.topics)) or '(none)'}")
    return [recording.topics[t] for t in dict.fromkeys(requested)]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def _importable_topics(topics: list[TopicInfo], parser: argparse.ArgumentParser,
                       err: TextIO) -> dict[str, type]:
    """Message class per topic; topics whose type cannot be imported are skipped (warned)."""
    classes: dict[str, type] = {}
    for topic in topics:
        if topic.serialization_format != "cdr":
            print(f"[replay] skipping {topic.name}: encoding '{topic.serialization_format}' "
                  "is not cdr", file=err)
            continue
        try:
            classes[topic.name] = get_message(topic.type_name)
        except InterfaceTypeError as exc:
            print(f"[replay] skipping {topic.name}: {exc}", file=err)
    if topics and not classes:
        parser.error("none of the selected topics has an importable message type")
    return classes


def play(args: argparse.Namespace, parser: argparse.ArgumentParser,
         err: TextIO = sys.stderr) -> int:
    """Run a replay for parsed `add_play_arguments` options. Usage errors -> parser.error."""
    try:
        recording = open_recording(args.bag_path)
    except RecordingError as exc:
        parser.error(str(exc))
    classes = _importable_topics(_select_topics(recording, args.topics, parser), parser, err)
    if not recording.finalized:
        print(f"[replay] '{recording.path.name}' was not finalized (recorder killed?): "
              f"replaying its {recording.message_count} readable messages", file=err)
    total = sum(recording.topics[t].message_count for t in classes)
    if total == 0:
        print(f"[replay] nothing to replay in '{recording.path.name}'", file=err)
        return 0

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    # No rclpy signal handlers: Ctrl-C must reach this loop as KeyboardInterrupt, with the
    # context still alive for the final acknowledgement wait.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("rosbag2_player", start_parameter_services=False)
    player = _Player(recording, args, err, total)
    try:
        player.run(node, classes)
    except KeyboardInterrupt:
        player.interrupted = True
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    player.finish()
    return 0


class _Player:
    """The publishing loop of one replay."""

    def __init__(self, recording: Recording, args: argparse.Namespace, err: TextIO,
                 total: int) -> None:
        self.recording = recording
        self.args = args
        self.err = err
        self.start_ns = recording.start_time_ns + int(args.start_offset * 1e9)
        self.duration_s = max(0.0, recording.duration_ns / 1e9 - args.start_offset)
        self.progress = _Progress(err, total, self.duration_s)
        self.published = 0
        self.loops = 0
        self.interrupted = False

    def run(self, node: Any, classes: dict[str, type]) -> None:
        from rclpy.duration import Duration

        args, recording = self.args, self.recording
        publishers = {name: node.create_publisher(
            cls, name, qos_from_offers(recording.topics[name].offered_qos_yaml))
            for name, cls in classes.items()}
        print(f"[replay] {recording.path.name}: {self.progress.total} messages on "
              f"{len(publishers)} topics, {recording.duration_ns / 1e9:.2f} s, rate "
              f"{args.rate:g}{', looping' if args.loop else ''}", file=self.err)
        if args.wait_for_subscribers is not None:
            # Topics without messages have nothing to miss: do not wait for them.
            _wait_for_subscribers({n: p for n, p in publishers.items()
                                   if recording.topics[n].message_count},
                                  args.wait_for_subscribers, self.err)
        _sleep_until(time.monotonic() + args.delay)
        while True:
            wall_start = time.monotonic()
            self._play_once(publishers, wall_start)
            if not args.loop:
                break
            self.loops += 1
            # A zero-length recording would otherwise be republished in a busy loop.
            _sleep_until(wall_start + MIN_LOOP_PERIOD_S)
        self.progress.update(self.duration_s, self.progress.total, self.loops, force=True)
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for publisher in publishers.values():
            left = max(0.0, deadline - time.monotonic())
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    def _play_once(self, publishers: dict[str, Any], wall_start: float) -> None:
        in_loop = 0
        rate = self.args.rate
        for message in self.recording.messages(publishers):
            if message.log_time_ns < self.start_ns:
                continue
            offset_s = (message.log_time_ns - self.start_ns) / 1e9
            due = wall_start + offset_s / rate
            while (remaining := due - time.monotonic()) > 0:
                self.progress.update(max(0.0, offset_s - remaining * rate), in_loop, self.loops)
                time.sleep(min(remaining, _TICK_S))
            publishers[message.topic].publish(message.data)
            in_loop += 1
            self.published += 1
            self.progress.update(offset_s, in_loop, self.loops)

    def finish(self) -> None:
        loops = f" in {self.loops + 1} loops" if self.loops else ""
        self.progress.finish(f"{'interrupted' if self.interrupted else 'done'}: published "
                             f"{self.published} messages{loops}")


def _wait_for_subscribers(publishers: dict[str, Any], timeout_s: float, err: TextIO) -> None:
    """Wait until every volatile topic has a subscriber. Transient-local topics are not
    waited for: their publisher keeps the data for subscribers that join later."""
    from rclpy.qos import DurabilityPolicy

    waited = {n: p for n, p in publishers.items()
              if p.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in waited.values()):
            return
        time.sleep(_TICK_S)
    missing = [n for n, p in waited.items() if p.get_subscription_count() == 0]
    if missing:
        print(f"[replay] no subscriber after {timeout_s:g} s on: {', '.join(missing)}; "
              "playing anyway", file=err)


def _sleep_until(deadline: float) -> None:
    while (remaining := deadline - time.monotonic()) > 0:
        time.sleep(min(remaining, _TICK_S))


def build_parser(prog: str = "replay") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description="Republish an MCAP recording with its original timing and QoS.")
    add_play_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return play(args, parser)
    except KeyboardInterrupt:  # before the publishers exist: nothing to clean up
        return 0


if __name__ == "__main__":
    sys.exit(main())
