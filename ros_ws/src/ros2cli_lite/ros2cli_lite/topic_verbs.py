"""``ros2 topic list | echo | hz | info`` with ros2cli (Jazzy) syntax and output.

Verbs return None (exit 0) or a string (printed to stderr, exit 1), or raise RuntimeError
(same), as ros2cli verbs do; `ros2_cli` maps them.
"""
from __future__ import annotations

import argparse
import math
import threading
from collections import deque
from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.exceptions import InvalidTopicNameException
from rclpy.expand_topic_name import expand_topic_name
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSPresetProfiles,
                       QoSReliabilityPolicy, qos_profile_sensor_data)
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.validate_full_topic_name import validate_full_topic_name

from ros2cli_lite.cli_node import DEFAULT_PROFILE, CliNode, add_spin_time_argument, choose_qos
from ros2cli_lite.msg_types import InterfaceTypeError, get_message
from ros2cli_lite.msg_yaml import message_to_yaml

__all__ = ["add_topic_verbs"]

DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000
_FIRST_LOOK_S = 0.5  # ros2cli's no-daemon discovery spin before it warns
# `topic info` stops waiting as soon as the topic is discovered, so a long bound costs nothing
# when the topic exists; 3 s was too short for a fresh participant on a busy CI machine.
INFO_WAIT_S = 10.0


def _checked_number(cast: Callable[[str], float], ok: Callable[[float], bool],
                    message: str) -> Callable[[str], Any]:
    """An argparse ``type``: `cast` the text, reject it with `message` unless `ok`."""
    def parse(text: str) -> Any:
        try:
            value = cast(text)
        except ValueError:
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(message)
        return value
    return parse


_unsigned_int = _checked_number(int, lambda v: v >= 0, "value must be non-negative integer")
_positive_int = _checked_number(int, lambda v: v > 0, "value must be a positive integer")
_positive_float = _checked_number(float, lambda v: math.isfinite(v) and v > 0,
                                  "value must be a positive number")


def _print(text: str, end: str = "\n") -> None:
    # Flush per message: echo/hz output is read live through pipes (`| head`, tests).
    print(text, end=end, flush=True)


# -- graph helpers -----------------------------------------------------------------------------


def _names_and_types(cli: CliNode, include_hidden: bool) -> list[tuple[str, list[str]]]:
    return [(n, t) for n, t in cli.node.get_topic_names_and_types()
            if include_hidden or not topic_or_service_is_hidden(n)]


def _expand(cli: CliNode, topic: str) -> str:
    """``joint_states`` -> ``/joint_states`` (relative to the CLI node), validated."""
    try:
        name = expand_topic_name(topic, cli.node.get_name(), cli.node.get_namespace())
        validate_full_topic_name(name)
    except (ValueError, InvalidTopicNameException) as exc:
        raise RuntimeError(str(exc)) from None
    return name


def _topic_types(cli: CliNode, topic: str) -> list[str] | None:
    for name, types in cli.node.get_topic_names_and_types():
        if name == topic:
            return types
    return None


def _wait_for_topic(cli: CliNode, topic: str, timeout_s: float | None) -> list[str] | None:
    """The topic's types once it is in the graph; warns (as ros2cli) if it is not at first."""
    types: list[str] | None = None

    def found() -> bool:
        nonlocal types
        types = _topic_types(cli, topic)
        return types is not None

    first = _FIRST_LOOK_S if timeout_s is None else min(_FIRST_LOOK_S, timeout_s)
    if cli.spin_until(found, first):
        return types
    _print(f"WARNING: topic [{topic}] does not appear to be published yet")
    left = None if timeout_s is None else max(0.0, timeout_s - first)
    return types if cli.spin_until(found, left) else None


def _message_class(type_name: str) -> type:
    try:
        return get_message(type_name)
    except InterfaceTypeError:
        raise RuntimeError("The passed message type is invalid") from None


def _resolve_type(cli: CliNode, topic: str, message_type: str | None,
                  timeout_s: float | None) -> type | None:
    if message_type is not None:
        return _message_class(message_type)
    types = _wait_for_topic(cli, topic, timeout_s)
    if types is None:
        return None
    if len(types) > 1:
        raise RuntimeError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                           f"[{', '.join(types)}]")
    return _message_class(types[0])


# -- list --------------------------------------------------------------------------------------


def _list(args: argparse.Namespace) -> str | None:
    with CliNode() as cli:
        cli.spin_for(args.spin_time)
        topics = _names_and_types(cli, args.include_hidden_topics)
        counts = {n: (cli.node.count_publishers(n), cli.node.count_subscribers(n))
                  for n, _ in topics} if args.verbose else {}
    if args.count_topics:
        _print(str(len(topics)))
        return None
    if args.verbose:
        for is_pub, label, what in ((True, "Published", "publisher"),
                                    (False, "Subscribed", "subscriber")):
            lines = [f"{label} topics:"]
            for name, types in topics:
                count = counts[name][0 if is_pub else 1]
                if count:
                    lines.append(f" * {name} [{', '.join(types)}] {count} {what}"
                                 f"{'s' if count > 1 else ''}")
            _print("\n".join(lines) + "\n")
        return None
    for name, types in topics:
        _print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return None


# -- echo --------------------------------------------------------------------------------------


def _echo(args: argparse.Namespace) -> str | None:
    fields = None
    if args.field is not None:
        fields = [f for f in args.field.split(".") if f]
        if not fields:
            raise RuntimeError(f"Invalid field value '{args.field}'")
    truncate = None if args.full_length else args.truncate_length
    filter_fn = _compile_filter(args.filter_expr)
    done = threading.Event()

    def callback(msg: Any) -> None:
        sub = msg  # bytes with --raw
        for name in fields if fields and not args.raw else ():
            try:
                sub = getattr(sub, name)
            except AttributeError as exc:
                raise RuntimeError(f"Invalid field '{'.'.join(fields)}': {exc}") from None
        if filter_fn is not None and not filter_fn(sub):
            return
        done.set()
        if hasattr(sub, "__slots__"):
            _print(message_to_yaml(sub, truncate_length=truncate, no_arr=args.no_arr,
                                   no_str=args.no_str, flow_style=args.flow_style), end="---\n")
        else:  # a plain field (or raw bytes): Python's str, as ros2cli prints it
            _print(str(sub), end="\n---\n")

    with CliNode() as cli:
        topic = _expand(cli, args.topic_name)
        msg_class = _resolve_type(cli, topic, args.message_type, args.timeout)
        if msg_class is None:
            return "Could not determine the type for the passed topic"
        qos = choose_qos(cli, topic, args)
        events = None if args.no_lost_messages else SubscriptionEventCallbacks(
            message_lost=_report_lost)
        try:
            cli.node.create_subscription(msg_class, topic, callback, qos,
                                         event_callbacks=events, raw=args.raw)
        except UnsupportedEventTypeError:
            cli.node.create_subscription(msg_class, topic, callback, qos, raw=args.raw)
        if args.once:
            cli.spin_until(done.is_set, args.timeout)
        else:
            cli.spin_until(lambda: False, args.timeout)
    return None


def _report_lost(status: Any) -> None:
    _print("A message was lost!!!\n\ttotal count change:"
           f"{status.total_count_change}\n\ttotal count: {status.total_count}", end="---\n")


def _compile_filter(expr: str | None) -> Callable[[Any], bool] | None:
    if not expr:
        return None
    code = compile(expr, "<filter>", "eval")
    return lambda m: bool(eval(code, {}, {"m": m}))  # noqa: S307 - the user's own expression


# -- hz ----------------------------------------------------------------------------------------


class _RateMeter:
    """ros2cli's ROSTopicHz for one topic: intervals between receptions on the node clock."""

    def __init__(self, clock: Clock, window: int) -> None:
        self._clock = clock
        self._window = window
        self._lock = threading.Lock()
        self._times: deque[int] = deque(maxlen=window)
        self._t0 = -1
        self._tn = 0
        self._last_printed = 0

    def on_message(self, _msg: Any) -> None:
        with self._lock:
            now = self._clock.now().nanoseconds
            if now == 0:  # simulated time reset
                if self._times:
                    _print("time has reset, resetting counters")
                    self._times.clear()
                return
            if self._t0 < 0 or self._t0 > now:
                self._t0 = self._tn = now
                self._times.clear()
            else:
                self._times.append(now - self._tn)
                self._tn = now

    def report(self) -> str | None:
        """The rate text once per second of received messages, else None."""
        with self._lock:
            if not self._times:
                return None
            if self._last_printed == 0:
                self._last_printed = self._tn
                return None
            if self._tn < self._last_printed + 1e9:
                return None
            n = len(self._times)
            mean = sum(self._times) / n
            rate = 1.0 / mean if mean > 0 else 0.0
            std_dev = math.sqrt(sum((x - mean) ** 2 for x in self._times) / n)
            self._last_printed = self._tn
            return (f"average rate: {rate * 1e9:.3f}\n\tmin: {min(self._times) * 1e-9:.3f}s "
                    f"max: {max(self._times) * 1e-9:.3f}s std dev: {std_dev * 1e-9:.5f}s "
                    f"window: {n}")


def _hz(args: argparse.Namespace) -> str | None:
    filter_fn = _compile_filter(args.filter_expr)
    with CliNode() as cli:
        topic = _expand(cli, args.topic_name)
        msg_class = _resolve_type(cli, topic, None, None)
        if msg_class is None:
            return None
        clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.use_wtime else cli.node.get_clock()
        meter = _RateMeter(clock, args.window_size)

        def callback(msg: Any) -> None:
            if filter_fn is None or filter_fn(msg):
                meter.on_message(msg)

        cli.node.create_subscription(msg_class, topic, callback, qos_profile_sensor_data,
                                     raw=filter_fn is None)
        while True:
            cli.spin_once(0.1)
            text = meter.report()
            if text is not None:
                _print(text)


# -- info --------------------------------------------------------------------------------------


def _info(args: argparse.Namespace) -> str | None:
    with CliNode() as cli:
        topic = _expand(cli, args.topic_name)
        if not cli.spin_until(lambda: _topic_types(cli, topic) is not None, args.spin_time):
            return f"Unknown topic '{args.topic_name}'"
        # Endpoints in other processes may be discovered a little later than the first one.
        cli.spin_for(_FIRST_LOOK_S)
        types = _topic_types(cli, topic) or []
        end = "\n\n" if args.verbose else "\n"
        _print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        publishers = cli.node.get_publishers_info_by_topic(topic)
        _print(f"Publisher count: {len(publishers)}", end=end)
        if args.verbose:
            for info in publishers:
                _print(str(info), end=end)
        subscriptions = cli.node.get_subscriptions_info_by_topic(topic)
        _print(f"Subscription count: {len(subscriptions)}", end=end)
        if args.verbose:
            for info in subscriptions:
                _print(str(info), end=end)
    return None


# -- argparse ----------------------------------------------------------------------------------


def add_topic_verbs(subparsers: Any) -> None:
    """Add the ``topic`` command and its verbs to the top-level subparsers."""
    topic = subparsers.add_parser("topic", help="Various topic related sub-commands")
    verbs = topic.add_subparsers(title="Commands", metavar="<verb>", dest="verb")
    topic.set_defaults(_help=topic.print_help)

    p = verbs.add_parser("list", help="Output a list of available topics")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the topic type")
    p.add_argument("-c", "--count-topics", action="store_true",
                   help="Only display the number of topics discovered")
    p.add_argument("-a", "--include-hidden-topics", "--all", action="store_true",
                   help="Consider hidden topics as well")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="List full details about each topic")
    add_spin_time_argument(p)
    p.set_defaults(_main=_list)

    _add_echo_verb(verbs)

    p = verbs.add_parser("hz", help="Print the average receiving rate to screen")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("-w", "--window", dest="window_size", type=_positive_int,
                   default=DEFAULT_WINDOW_SIZE, metavar="WINDOW",
                   help=f"window size, in # of messages, for calculating rate (default: "
                        f"{DEFAULT_WINDOW_SIZE})")
    p.add_argument("--filter", dest="filter_expr", metavar="EXPR",
                   help="only measure messages matching the specified Python expression")
    p.add_argument("--wall-time", dest="use_wtime", action="store_true",
                   help="calculates rate using wall time")
    p.set_defaults(_main=_hz)

    p = verbs.add_parser("info", help="Print information about a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="Prints detailed information like the node name, node namespace, "
                        "topic type, GUID and QoS Profile of the publishers and subscribers")
    add_spin_time_argument(p, default=INFO_WAIT_S)
    p.set_defaults(_main=_info)


def _add_echo_verb(verbs: Any) -> None:
    """``ros2 topic echo`` and its options (ros2cli Jazzy's names, defaults and help)."""
    p = verbs.add_parser("echo", help="Output messages from a topic")
    p.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument("message_type", nargs="?",
                   help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    p.add_argument("--qos-profile", choices=QoSPresetProfiles.short_keys(),
                   help=f"Quality of service preset profile to subscribe with (default: "
                        f"{DEFAULT_PROFILE})")
    p.add_argument("--qos-depth", metavar="N", type=int, help="Queue size setting")
    p.add_argument("--qos-history", choices=QoSHistoryPolicy.short_keys())
    p.add_argument("--qos-reliability", choices=QoSReliabilityPolicy.short_keys(),
                   help="default: match the publishers")
    p.add_argument("--qos-durability", choices=QoSDurabilityPolicy.short_keys(),
                   help="default: match the publishers")
    p.add_argument("--field", help="Echo a selected field of a message; '.' selects "
                                   "sub-fields (e.g. 'header.stamp')")
    p.add_argument("-f", "--full-length", action="store_true",
                   help="Output all elements of arrays, bytes and strings")
    p.add_argument("-l", "--truncate-length", type=_unsigned_int,
                   default=DEFAULT_TRUNCATE_LENGTH,
                   help=f"The length to truncate arrays, bytes, and string to (default: "
                        f"{DEFAULT_TRUNCATE_LENGTH})")
    p.add_argument("--no-arr", action="store_true", help="Don't print array fields of messages")
    p.add_argument("--no-str", action="store_true",
                   help="Don't print string fields of messages")
    p.add_argument("--flow-style", action="store_true", help="Print collections in flow style")
    p.add_argument("--no-lost-messages", action="store_true",
                   help="Don't report when a message is lost")
    p.add_argument("--raw", action="store_true", help="Echo the raw binary representation")
    p.add_argument("--filter", dest="filter_expr",
                   help="Python expression to filter messages (uses m, the message)")
    p.add_argument("--once", action="store_true",
                   help="Print the first message received and then exit.")
    p.add_argument("--timeout", type=_positive_float, metavar="N",
                   help="Set a timeout in seconds for waiting (for the topic and messages)")
    p.set_defaults(_main=_echo)
