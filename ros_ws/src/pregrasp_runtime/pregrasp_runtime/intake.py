"""Subscriptions served by a thread of their own instead of the node's executor (issue 14).

Why: rclpy's executors rebuild their wait set in Python on every wake-up, walking every entity
of the node (subscriptions, their QoS event handlers, services, action clients and servers,
timers). For the orchestrator (five action clients, an action server, parameter services) and
the recorder (one subscription per topic of the graph, each with its event handlers) that walk,
not the callback, is what a 50 Hz /joint_states costs: py-spy showed over 95 % of their idle
CPU in `Executor._wait_for_ready_callbacks` (the recorder at about 28 % of one core, the
orchestrator at about 21 %). rclpy's EventsExecutor, which avoids the walk, is no way out in
rclpy 7.1.5: a callback taking the message info fails with "SystemError: null argument to
internal routine", and `spin()` on a thread other than the main one delivered nothing.

An `Intake` waits on its own rcl wait set holding only its subscriptions and one guard
condition, so a message costs one wait, one take and its callback. Every message is still
taken and handed to the callback, in order per subscription; callbacks run on the intake's
single thread (one subscription's messages never run concurrently, as with a mutually
exclusive callback group), so they must be quick and thread-safe against the executor's
callbacks. The subscriptions are ordinary rcl subscriptions of the node: the graph
(``ros2 topic info``, ``get_subscriptions_info_by_topic``) lists them under the node.
"""
from __future__ import annotations

import threading
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any, Callable

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

__all__ = ["Intake", "IntakeSubscription", "Ticker"]

#: At most this many messages are taken from one subscription per wake-up, so one busy topic
#: cannot starve the others (the wait returns again at once while messages are queued).
MAX_TAKES_PER_WAKE = 100
#: The longest wait [s] before the thread checks whether its context still runs: rclpy calls
#: on-shutdown callbacks (which `close()` the intake) after rcl's context is shut down, when
#: the guard condition may no longer wake the wait. One wake-up a second is negligible.
WAIT_TIMEOUT_S = 1.0


@dataclass(eq=False)
class IntakeSubscription:
    """One subscription of an `Intake`: `callback(msg)` or, with `with_info`,
    `callback(msg, info)` (info: rmw's message info dict, e.g. ``source_timestamp`` in ns);
    `msg` is the CDR bytes if `raw`."""

    topic: str
    msg_type: type
    callback: Callable[..., None]
    raw: bool
    with_info: bool
    handle: Any = field(repr=False)

    def get_publisher_count(self) -> int:
        """Publishers currently matched with this subscription."""
        with self.handle:
            return self.handle.get_publisher_count()


class Intake:
    """A thread serving subscriptions of `node` outside its executor (see the module
    docstring). `close()` (also run at context shutdown) stops the thread and destroys the
    subscriptions; call it before the node is destroyed."""

    def __init__(self, node: Node, name: str = "intake", *, batch_period_s: float = 0.0) -> None:
        """`batch_period_s` [s]: with 0 (the default) the thread wakes for every message;
        above 0 it wakes at most once per `batch_period_s` and takes what queued meanwhile
        (each subscription's queue, its QoS depth, must then hold one period of messages), so a
        50 Hz topic costs one wake-up per period instead of 50 a second. A wake-up that leaves
        a queue full (`MAX_TAKES_PER_WAKE` taken) is followed by the next at once."""
        if not batch_period_s >= 0.0:
            raise ValueError(f"batch_period_s must be >= 0, got {batch_period_s}")
        self._batch_period_s = batch_period_s
        self._closing = threading.Event()   # ends a batch pause at once
        self._node = node
        self._context = node.context
        self._lock = threading.Lock()
        self._subs: list[IntakeSubscription] = []
        self._changed = True        # the subscription set changed since the last wait
        self._closed = False
        with self._context.handle:
            self._wake = _rclpy.GuardCondition(self._context.handle)
        self._context.on_shutdown(self.close)
        self._thread = threading.Thread(target=self._run, name=f"{node.get_name()}_{name}",
                                        daemon=True)
        self._thread.start()

    def subscribe(self, msg_type: type, topic: str, callback: Callable[..., None],
                  qos: QoSProfile, *, raw: bool = False,
                  with_info: bool = False) -> IntakeSubscription:
        """Create a subscription of the node served by this intake (from the next wait on)."""
        check_is_valid_msg_type(msg_type)
        with self._node.handle:
            handle = _rclpy.Subscription(self._node.handle, msg_type,
                                         self._node.resolve_topic_name(topic),
                                         qos.get_c_qos_profile())
        sub = IntakeSubscription(topic, msg_type, callback, raw, with_info, handle)
        with self._lock:
            if self._closed:
                handle.destroy_when_not_in_use()
                raise RuntimeError(f"intake of {self._node.get_name()} is closed")
            self._subs.append(sub)
            self._changed = True
        self._wake.trigger_guard_condition()
        return sub

    def unsubscribe(self, sub: IntakeSubscription) -> None:
        """Stop serving `sub` and destroy it (at once, or when the running wait returns); no
        callback of it starts after this returns, except one already being delivered."""
        with self._lock:
            if sub not in self._subs:
                return
            self._subs.remove(sub)
            self._changed = True
        sub.handle.destroy_when_not_in_use()   # deferred while the thread holds it
        self._wake.trigger_guard_condition()

    def close(self) -> None:
        """Stop the thread and destroy every subscription (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            subs, self._subs = self._subs, []
        self._closing.set()
        for sub in subs:
            sub.handle.destroy_when_not_in_use()
        try:
            self._wake.trigger_guard_condition()
        except Exception:  # noqa: BLE001 - the context is already gone: the wait has ended
            pass
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    # -- the thread ------------------------------------------------------------------------

    def _run(self) -> None:
        with ExitStack() as held:
            held.enter_context(self._wake)
            try:
                self._serve()
            except Exception as err:  # noqa: BLE001 - a shut-down context ends the thread
                if self._context.ok() and not self._closed:
                    self._node.get_logger().error(f"subscription intake stopped: "
                                                  f"{type(err).__name__}: {err}")

    def _serve(self) -> None:
        subs: list[IntakeSubscription] = []
        wait_set = None
        while True:
            woke_s = time.monotonic()
            with self._lock:
                if self._closed or not self._context.ok():
                    return
                if self._changed or wait_set is None:
                    subs, self._changed = list(self._subs), False
                    wait_set = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self._context.handle)
            with ExitStack() as in_use:   # no handle is destroyed while it is waited on
                live = []
                for sub in subs:
                    try:
                        in_use.enter_context(sub.handle)
                    except Exception:  # noqa: BLE001 - InvalidHandle: unsubscribed meanwhile
                        continue
                    live.append(sub)
                wait_set.clear_entities()
                for sub in live:
                    wait_set.add_subscription(sub.handle)
                wait_set.add_guard_condition(self._wake)
                wait_set.wait(int(WAIT_TIMEOUT_S * 1e9))
                ready = set(wait_set.get_ready_entities("subscription"))
                backlog = False
                for sub in live:
                    if sub.handle.pointer in ready:
                        backlog |= self._deliver(sub)
            if self._batch_period_s > 0.0 and not backlog:
                # Let messages queue (in rmw) until the period is over; close() ends the pause.
                self._closing.wait(max(0.0, woke_s + self._batch_period_s - time.monotonic()))

    def _deliver(self, sub: IntakeSubscription) -> bool:
        """Take and hand on `sub`'s queued messages, at most MAX_TAKES_PER_WAKE; True if that
        many were taken (more may be queued)."""
        for _ in range(MAX_TAKES_PER_WAKE):
            with self._lock:
                if sub not in self._subs:
                    return False     # unsubscribed during this wake
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return False
            try:
                if sub.with_info:
                    sub.callback(taken[0], taken[1])
                else:
                    sub.callback(taken[0])
            except Exception as err:  # noqa: BLE001 - one bad message must not stop the intake
                self._node.get_logger().error(
                    f"callback for {sub.topic} raised {type(err).__name__}: {err}",
                    throttle_duration_sec=5.0)
        return True


class Ticker:
    """Calls `fn()` every `period_s` seconds on a thread of its own until `stop()`.

    Why not an executor timer: in rclpy 7.1.5 a timer wake-up of an executor costs about
    1.4 ms of CPU in its Python wait-set machinery: the recorder's 10 Hz flush timer took
    1.4 % of one core on its MultiThreadedExecutor, 0.1 % as a Ticker (nothing recorded, load
    average about 2 on 2 cores); a sleeping thread costs microseconds per wake-up. A call
    that raises is logged (at most every 5 s) and the ticking goes on; a call that overruns
    its period delays the next one rather than bursting."""

    def __init__(self, node: Node, name: str, period_s: float, fn: Callable[[], None]) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self._node, self._period_s, self._fn = node, period_s, fn
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{node.get_name()}_{name}",
                                        daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop ticking; waits (up to 2 s) for a running call to end (idempotent)."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        next_s = time.monotonic() + self._period_s
        while not self._stop.wait(max(0.0, next_s - time.monotonic())):
            try:
                self._fn()
            except Exception as err:  # noqa: BLE001 - keep ticking; say why
                if self._stop.is_set() or not self._node.context.ok():
                    return
                self._node.get_logger().error(
                    f"{self._thread.name}: {type(err).__name__}: {err}",
                    throttle_duration_sec=5.0)
            next_s = max(next_s + self._period_s, time.monotonic())
