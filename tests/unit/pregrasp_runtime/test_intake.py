"""pregrasp_runtime.intake: subscriptions on a thread of their own, and the Ticker.

One rclpy context in this process, in a domain of its own; no executor spins: the intake's
thread alone must deliver (that it does not need the executor is the point of it).
"""
from __future__ import annotations

import os
import random
import threading
import time
from typing import Any, Callable, Iterator

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from pregrasp_runtime.intake import Intake, Ticker  # noqa: E402

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def wait_until(predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


@pytest.fixture
def node() -> Iterator[Node]:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("INTAKE_TEST_DOMAIN",
                                                             random.randint(100, 140))))
    n = Node("intake_test", context=context)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=context)


def test_every_message_in_order_with_info_and_listed_in_the_graph(node: Node) -> None:
    intake = Intake(node)
    got: list[tuple[Any, dict[str, Any]]] = []
    sub = intake.subscribe(String, "/intake_t", lambda m, i: got.append((m, i)), RELIABLE,
                           with_info=True)
    pub = node.create_publisher(String, "/intake_t", RELIABLE)
    assert wait_until(lambda: sub.get_publisher_count() == 1)
    for i in range(50):
        pub.publish(String(data=str(i)))
    assert wait_until(lambda: len(got) == 50), len(got)
    assert [m.data for m, _ in got] == [str(i) for i in range(50)]
    assert all(info["source_timestamp"] > 0 for _, info in got)
    assert [i.node_name for i in node.get_subscriptions_info_by_topic("/intake_t")] == \
        ["intake_test"]
    intake.close()


def test_raw_bytes_and_unsubscribe_stops_delivery(node: Node) -> None:
    intake = Intake(node)
    got: list[bytes] = []
    sub = intake.subscribe(String, "/intake_raw", got.append, RELIABLE, raw=True)
    pub = node.create_publisher(String, "/intake_raw", RELIABLE)
    assert wait_until(lambda: sub.get_publisher_count() == 1)
    pub.publish(String(data="abc"))
    assert wait_until(lambda: len(got) == 1)
    assert isinstance(got[0], bytes) and b"abc" in got[0]
    intake.unsubscribe(sub)
    assert wait_until(lambda: not node.get_subscriptions_info_by_topic("/intake_raw"))
    pub.publish(String(data="late"))
    time.sleep(0.2)
    assert len(got) == 1
    intake.unsubscribe(sub)   # twice: no error
    intake.close()
    intake.close()            # idempotent


def test_a_raising_callback_does_not_stop_the_intake(node: Node) -> None:
    intake = Intake(node)
    got: list[str] = []

    def callback(msg: String) -> None:
        if msg.data == "bad":
            raise ValueError("bad message")
        got.append(msg.data)

    sub = intake.subscribe(String, "/intake_bad", callback, RELIABLE)
    pub = node.create_publisher(String, "/intake_bad", RELIABLE)
    assert wait_until(lambda: sub.get_publisher_count() == 1)
    for data in ("a", "bad", "b"):
        pub.publish(String(data=data))
    assert wait_until(lambda: got == ["a", "b"]), got
    intake.close()


def test_transient_local_message_reaches_a_late_subscription(node: Node) -> None:
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(String, "/intake_latched", latched)
    pub.publish(String(data="state"))
    intake = Intake(node)
    got: list[str] = []
    intake.subscribe(String, "/intake_latched", lambda m: got.append(m.data), latched)
    assert wait_until(lambda: got == ["state"]), got
    intake.close()


def test_context_shutdown_ends_the_thread() -> None:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.randint(100, 140))
    n = Node("intake_shutdown", context=context)
    intake = Intake(n)
    intake.subscribe(String, "/intake_s", lambda m: None, RELIABLE)
    thread = intake._thread
    n.destroy_node()
    rclpy.shutdown(context=context)   # runs intake.close() (Context.on_shutdown)
    thread.join(timeout=3.0)
    assert not thread.is_alive()
    intake.close()   # again, after the context: no error


def test_ticker_calls_periodically_survives_errors_and_stops(node: Node) -> None:
    calls: list[float] = []
    failed = threading.Event()

    def tick() -> None:
        calls.append(time.monotonic())
        if len(calls) == 2:
            failed.set()
            raise RuntimeError("one bad tick")

    ticker = Ticker(node, "test", 0.02, tick)
    assert wait_until(lambda: len(calls) >= 6)
    assert failed.is_set()
    ticker.stop()
    n = len(calls)
    time.sleep(0.1)
    assert len(calls) == n
    with pytest.raises(ValueError):
        Ticker(node, "bad", 0.0, tick)


def test_batched_intake_takes_every_message_in_order_with_reception_stamps(node: Node) -> None:
    # A pause of 0.2 s: messages queue in rmw meanwhile (depth 1000 holds them all) and are
    # all delivered, in order, with rmw's reception time on the system clock (the ROS clock
    # without use_sim_time), which the recorder logs instead of the later time of the take.
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    intake = Intake(node, batch_period_s=0.2)
    got: list[tuple[str, int, int]] = []
    sub = intake.subscribe(
        String, "/intake_batch",
        lambda m, i: got.append((m.data, i["received_timestamp"], time.time_ns())), deep,
        with_info=True)
    pub = node.create_publisher(String, "/intake_batch", deep)
    assert wait_until(lambda: sub.get_publisher_count() == 1)
    sent_ns = time.time_ns()
    n = 3 * 100 + 7   # more than MAX_TAKES_PER_WAKE in one pause: the backlog is taken too
    for i in range(n):
        pub.publish(String(data=str(i)))
    assert wait_until(lambda: len(got) == n), len(got)
    assert [data for data, _, _ in got] == [str(i) for i in range(n)]
    assert all(sent_ns <= received <= taken for _, received, taken in got)
    intake.close()
    with pytest.raises(ValueError):
        Intake(node, batch_period_s=-1.0)


def test_close_ends_a_batch_pause(node: Node) -> None:
    intake = Intake(node, batch_period_s=60.0)
    intake.subscribe(String, "/intake_pause", lambda m: None, RELIABLE)
    time.sleep(0.3)   # the subscribe wakes the thread, which then pauses for 60 s
    thread = intake._thread
    intake.close()    # joins for up to 2 s: only an ended pause lets the thread finish
    assert not thread.is_alive()
