"""The recorder's topics: what the graph offers, what is subscribed, and when (issue 14).

Every topic with at least one publisher is known (type, full definition, type hash, offered
QoS, the QoS rosbag2 would request: reliable / transient local only if every publisher offers
it). Transient-local topics are always subscribed, so their latest messages can start every
file; volatile ones only while a recording is open (`subscribe_volatile` when one starts, with
a wait until the new subscriptions have matched their publishers; `unsubscribe_volatile` when
it ends): receiving the 50 Hz /joint_states only to drop it was most of the idle recorder's
cost.

The table shares the recorder's lock (its state is recorder state); scans and (un)subscribing
are serialized by a lock of their own, so the discovery ticker and a start's rescan never both
subscribe one topic.
"""
from __future__ import annotations

import importlib
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from pregrasp_runtime.intake import Intake, IntakeSubscription
from wam_sim.mcap_recording import OfferedQos
from wam_sim.message_definitions import (MessageDefinitionNotFoundError, MessageDefinitionSource,
                                         UndecodableTypeError, check_decodable)

__all__ = ["RecordedTopic", "TopicTable", "import_message_type", "offered_qos"]

# Messages queued per topic. The old intake, taking each message at once, kept bursts of up
# to 100 queued messages; a batch pause adds at most one period of arrivals, so 1000 keeps the
# same bursts for any topic up to 9 kHz. Fast DDS allocates the queue as it fills.
SUBSCRIPTION_DEPTH = 1000
FULL_RESCAN_PERIOD_S = 5.0  # discovery re-reads every offer at least this often (s)
# A start waits at most this long [s] for its new subscriptions to match their publishers
# (local matching takes milliseconds; a publisher that vanished meanwhile must not stall it).
MATCH_WAIT_S = 3.0


def import_message_type(type_name: str) -> type:
    """Python class of ``pkg/msg/T``, ``pkg/srv/T_Event``, ``pkg/action/T_FeedbackMessage``..."""
    package, namespace, name = type_name.split("/")
    module = importlib.import_module(f"{package}.{namespace}")
    if hasattr(module, name):
        return getattr(module, name)
    owner, _, part = name.partition("_")  # e.g. FetchObject + FeedbackMessage (only in Impl)
    interface = getattr(module, owner)
    return getattr(getattr(interface, "Impl", interface), part)


def offered_qos(profile: QoSProfile) -> OfferedQos:
    """rclpy's view of a publisher's offer -> rosbag2's string vocabulary."""
    return OfferedQos(
        history=profile.history.name.lower(), depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=profile.deadline.nanoseconds, lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


@dataclass
class RecordedTopic:
    """One topic of the graph as recorded: its type, definition, offers, the subscription
    (None while not subscribed) and the latest messages of a transient-local topic."""

    name: str
    type_name: str
    definition: str
    type_hash: str
    reliable: bool
    transient_local: bool
    offered: list[OfferedQos]
    msg_type: type
    latched: deque[tuple[bytes, int]] = field(default_factory=lambda: deque(maxlen=1))
    # Served by the node's intake thread (one thread: each topic's messages in order).
    subscription: IntakeSubscription | None = None


class TopicTable:
    """The graph's topics for one recorder node (module docstring)."""

    def __init__(self, node: Node, intake: Intake, lock: threading.RLock, *,
                 on_message: Callable[[str], Callable[[bytes, dict[str, Any]], None]],
                 on_new_topic: Callable[[RecordedTopic], None],
                 recording: Callable[[], bool]) -> None:
        """`on_message(name)` makes a topic's message callback; `on_new_topic(topic)` is
        called under `lock` when a topic is first seen (to add it to an open file);
        `recording()` says whether a file is open."""
        self._node, self._intake, self._lock = node, intake, lock
        self._on_message, self._on_new_topic, self._recording = on_message, on_new_topic, recording
        self._discovery_lock = threading.RLock()
        self.topics: dict[str, RecordedTopic] = {}   # guarded by `lock`
        self._skipped: set[str] = set()
        self._definitions = MessageDefinitionSource()
        self._graph_signature: tuple[tuple[str, tuple[str, ...], int], ...] = ()
        self._last_full_scan_s = -math.inf

    def discover(self, force: bool = False) -> None:
        """Subscribe to new topics; refresh offers and re-subscribe when they change.

        The per-topic publisher queries are the cost of a scan; they run only when the topics,
        their types or their publisher counts changed, or ``FULL_RESCAN_PERIOD_S`` passed (a
        publisher replaced by one with another QoS keeps the count) or ``force``."""
        with self._discovery_lock:
            self._discover_locked(force)

    def _discover_locked(self, force: bool) -> None:
        topics = self._node.get_topic_names_and_types()
        signature = tuple((name, tuple(types), self._node.count_publishers(name))
                          for name, types in topics)
        now_s = time.monotonic()
        if not force and signature == self._graph_signature and \
                now_s - self._last_full_scan_s < FULL_RESCAN_PERIOD_S:
            return
        self._graph_signature, self._last_full_scan_s = signature, now_s
        for name, types in topics:
            if name in self._skipped:
                continue
            type_name = types[0]
            publishers = [p for p in self._node.get_publishers_info_by_topic(name)
                          if p.topic_type == type_name]
            if not publishers:
                continue  # wait for a publisher: its offer decides reliability and durability
            if len(types) > 1 and name not in self.topics:
                self._node.get_logger().warning(f"{name} has several types {types}; recording "
                                          f"{type_name} only")
            try:
                self._update_topic(name, type_name, publishers)
            except UndecodableTypeError as exc:
                # By design (an action's feedback is on <action>/feedback too): not a fault.
                self._skipped.add(name)
                self._node.get_logger().info(f"not recording {name}: {exc}")
            except (ImportError, AttributeError, ValueError,
                    MessageDefinitionNotFoundError) as exc:
                self._skipped.add(name)
                self._node.get_logger().warning(f"not recording {name} ({type_name}): {exc}")

    def _update_topic(self, name: str, type_name: str,
                      publishers: Sequence[TopicEndpointInfo]) -> None:
        offers = [offered_qos(p.qos_profile) for p in publishers]
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
        latched = [p for p in publishers
                   if p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL]
        transient_local = len(latched) == len(publishers)
        with self._lock:
            topic = self.topics.get(name)
            if topic is not None:
                topic.offered = offers
                if transient_local and topic.latched.maxlen != len(latched):
                    topic.latched = deque(topic.latched, maxlen=len(latched))
                if (topic.reliable, topic.transient_local) == (reliable, transient_local):
                    return
                # A new publisher changed what we must request (rosbag2 keeps the first
                # subscription and silently misses such publishers).
                old, topic.subscription = topic.subscription, None
                topic.reliable, topic.transient_local = reliable, transient_local
                if not transient_local:
                    topic.latched.clear()
            else:
                # These raise before anything is created, so a bad type is just skipped; a type
                # mcap_ros2 cannot decode would make the whole file unreadable to it.
                msg_type = import_message_type(type_name)
                definition = self._definitions.full_text(type_name)
                check_decodable(type_name, definition)
                topic = RecordedTopic(name, type_name, definition,
                               str(publishers[0].topic_type_hash), reliable, transient_local,
                               offers, msg_type, deque(maxlen=max(1, len(latched))))
                old = None
                self.topics[name] = topic
                self._on_new_topic(topic)
        if old is not None:
            self._intake.unsubscribe(old)
        if not (transient_local or self._recording()):
            return  # a volatile topic is subscribed when a recording starts
        self._subscribe(topic)

    def _subscribe(self, topic: RecordedTopic) -> IntakeSubscription:
        reliable, transient_local, name = topic.reliable, topic.transient_local, topic.name
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                        else DurabilityPolicy.VOLATILE))
        subscription = self._intake.subscribe(topic.msg_type, name,
                                              self._on_message(name), qos, raw=True,
                                              with_info=True)
        with self._lock:
            topic.subscription = subscription
        self._node.get_logger().debug(
            f"subscribed to {name} [{topic.type_name}] ({'reliable' if reliable else 'best effort'}"
            f", {'transient local' if transient_local else 'volatile'})")
        return subscription

    def subscribe_volatile(self) -> None:
        """Subscribe to every known volatile topic not subscribed yet (a recording starts) and
        wait, at most MATCH_WAIT_S, until each new subscription has matched its publishers."""
        with self._discovery_lock:
            self._discover_locked(force=True)
            with self._lock:
                missing = [t for t in self.topics.values() if t.subscription is None]
            new = [(self._subscribe(t), len(t.offered)) for t in missing]
        deadline_s = time.monotonic() + MATCH_WAIT_S
        while new and time.monotonic() < deadline_s:
            new = [(sub, n) for sub, n in new if sub.get_publisher_count() < n]
            if new:
                time.sleep(0.002)
        for sub, n in new:
            self._node.get_logger().warning(f"recording {sub.topic}: {sub.get_publisher_count()} of "
                                      f"{n} publishers matched after {MATCH_WAIT_S:g} s")

    def unsubscribe_volatile(self) -> None:
        """Drop the volatile topics' subscriptions (no recording is open)."""
        with self._discovery_lock, self._lock:
            if self._recording():
                return
            subs = []
            for topic in self.topics.values():
                if not topic.transient_local and topic.subscription is not None:
                    subs.append(topic.subscription)
                    topic.subscription = None
        for sub in subs:
            self._intake.unsubscribe(sub)

