"""The short-lived node every ``ros2`` verb runs in, and graph-waiting helpers.

ros2cli normally answers graph queries from its daemon, which has been discovering for a
long time. Without a daemon a fresh process needs discovery time: on these machines a new
participant saw an existing publisher after 0.01 s to ~3 s. Verbs that wait for something
specific (a topic to echo, an action server) poll for it; verbs that list the graph spin for
``--spin-time`` seconds (default `DEFAULT_SPIN_TIME_S`; ros2cli's no-daemon default of 0.5 s
misses most of the graph here).
"""
from __future__ import annotations

import argparse
import os
import time
from typing import Any, Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSPresetProfiles, QoSProfile,
                       QoSReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions

__all__ = ["CliNode", "DEFAULT_PROFILE", "DEFAULT_SPIN_TIME_S", "NODE_NAME_PREFIX",
           "add_spin_time_argument", "choose_qos"]

NODE_NAME_PREFIX = "_ros2cli"  # leading '_': a hidden node, as ros2cli's own
DEFAULT_SPIN_TIME_S = 3.0
DEFAULT_PROFILE = "sensor_data"  # ros2 topic echo's preset before adapting to publishers
_TICK_S = 0.05


def add_spin_time_argument(parser: Any, default: float = DEFAULT_SPIN_TIME_S) -> None:
    """ros2cli's ``--spin-time`` option (seconds to wait for discovery)."""
    parser.add_argument("--spin-time", type=float, default=default,
                        help=f"Spin time in seconds to wait for discovery (default: {default})")


class CliNode:
    """``with CliNode() as cli:`` - rclpy context, hidden node ``cli.node`` and an executor.

    rclpy's own SIGINT handler is not installed: it would shut the context down on Ctrl-C,
    and ``send_goal`` still needs the context to cancel its goal. Ctrl-C arrives as
    KeyboardInterrupt instead; every wait below uses short timeouts so that it does promptly.
    """

    def __init__(self, suffix: str | None = None) -> None:
        self._name = f"{NODE_NAME_PREFIX}_{suffix if suffix else os.getpid()}"
        self.node: Node
        self.executor: SingleThreadedExecutor

    def __enter__(self) -> "CliNode":
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(self._name, start_parameter_services=False)
            self.executor = SingleThreadedExecutor()
            self.executor.add_node(self.node)
        except BaseException:
            rclpy.shutdown()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if rclpy.ok():
                rclpy.shutdown()

    def spin_once(self, timeout_s: float = _TICK_S) -> None:
        """Run at most one ready callback, waiting up to `timeout_s`."""
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_for(self, seconds: float) -> None:
        """Process callbacks (and let discovery run) for `seconds`."""
        deadline = time.monotonic() + max(0.0, seconds)
        while (remaining := deadline - time.monotonic()) > 0:
            self.spin_once(min(remaining, _TICK_S))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float | None) -> bool:
        """Spin until `predicate()` is true (True) or `timeout_s` passes (False; None: never)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not predicate():
            if deadline is not None and time.monotonic() >= deadline:
                return False
            self.spin_once(_TICK_S)
        return True


def _copy_profile(profile: QoSProfile) -> QoSProfile:
    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=profile.reliability, durability=profile.durability,
                      lifespan=profile.lifespan, deadline=profile.deadline,
                      liveliness=profile.liveliness,
                      liveliness_lease_duration=profile.liveliness_lease_duration)


def choose_qos(cli: CliNode, topic: str, args: argparse.Namespace) -> QoSProfile:
    """ros2cli echo's rule: explicit --qos-* options (over --qos-profile, default
    sensor_data) win; otherwise reliable / transient local only if every publisher offers it,
    so that the subscription matches all of them (and gets latched data when it can)."""
    explicit = any(getattr(args, k) is not None for k in
                   ("qos_profile", "qos_reliability", "qos_durability", "qos_depth",
                    "qos_history"))
    profile = _copy_profile(QoSPresetProfiles.get_from_short_key(
        args.qos_profile or DEFAULT_PROFILE))
    if explicit:
        if args.qos_reliability:
            profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
        if args.qos_durability:
            profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
        if args.qos_history:
            profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
        if args.qos_depth is not None:
            profile.depth = args.qos_depth
        return profile
    offers = [i.qos_profile for i in cli.node.get_publishers_info_by_topic(topic)]
    if not offers:
        return profile
    profile.reliability = _offered_by_all(
        [q.reliability for q in offers], QoSReliabilityPolicy.RELIABLE,
        QoSReliabilityPolicy.BEST_EFFORT, "QoSReliabilityPolicy")
    profile.durability = _offered_by_all(
        [q.durability for q in offers], QoSDurabilityPolicy.TRANSIENT_LOCAL,
        QoSDurabilityPolicy.VOLATILE, "QoSDurabilityPolicy")
    return profile


def _offered_by_all(offered: list[Any], strong: Any, fallback: Any, kind: str) -> Any:
    """`strong` if every publisher offers it, else `fallback`, warning in ros2cli's words
    (`kind`: the policy class name it prints) when only some do."""
    count = sum(policy == strong for policy in offered)
    if count == len(offered):
        return strong
    if count:
        print(f"Some, but not all, publishers are offering {kind}.{strong.name}. Falling back "
              f"to {kind}.{fallback.name} as it will connect to all publishers", flush=True)
    return fallback
