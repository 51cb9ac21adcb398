"""The orchestrator's view of /joint_states: subscribed only while a fetch runs, kept raw,
checked when read (issue 14).

Why subscribed only during a fetch: a fetch reads the arm's state once, at its start, from a
message received after it began (`FetchRun.fetch`); between fetches nothing reads it, and
receiving the simulator's 50 Hz stream to throw it away was the idle orchestrator's largest
cost (2.7 % of one core, most of it DDS delivery). A fresh subscription matches the local
simulator's publisher within milliseconds; the fetch waits for its first message anyway.

Why raw and checked when read: deserializing and checking every message cost about 1 % of one
core (issue 14). The last `RAW_JOINT_STATES_KEPT` messages are kept as CDR bytes; a read looks
for the newest well-formed one among them (arm joints each once, equal array lengths, finite),
so spoofed states at up to 49 times the simulator's rate cannot hide the real one, and a
malformed state is never planned from.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Callable

from pregrasp_runtime.intake import Intake, IntakeSubscription
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from pregrasp_planner.errors import PlanningError
from .conversions import joint_state_to_q

__all__ = ["JointStateWatch", "RAW_JOINT_STATES_KEPT"]

#: Messages kept: the last second of the simulator's 50 Hz.
RAW_JOINT_STATES_KEPT = 50


class JointStateWatch:
    """/joint_states between `start()` and `stop()`, read through `latest()`.

    Thread-safe: the intake thread appends, the executor's threads read.
    """

    def __init__(self, intake: Intake, arm_joints: tuple[str, ...], logger: RcutilsLogger,
                 topic: str = "/joint_states",
                 clock_s: Callable[[], float] = time.monotonic) -> None:
        """`clock_s` [s]: the reception clock (monotonic; a test may pass its own)."""
        self._intake, self._arm_joints, self._logger = intake, arm_joints, logger
        self._topic, self._clock_s = topic, clock_s
        self._lock = threading.Lock()
        self._subscription: IntakeSubscription | None = None
        # (arrival number, reception time [s], CDR bytes), newest last.
        self._raw: deque[tuple[int, float, bytes]] = deque(maxlen=RAW_JOINT_STATES_KEPT)
        self._arrived = 0
        self._checked = 0    # arrival number of the newest message checked (none twice)
        self._good: tuple[JointState | None, float] = (None, -math.inf)
        self._generation = 0  # counts stops: a read that straddles one keeps nothing

    @property
    def watching(self) -> bool:
        """Whether subscribed (between `start()` and `stop()`)."""
        return self._subscription is not None

    def start(self) -> None:
        """Subscribe (idempotent): messages received from now on are kept."""
        if self._subscription is None:
            self._subscription = self._intake.subscribe(JointState, self._topic, self.receive,
                                                        QoSProfile(depth=10), raw=True)

    def stop(self) -> None:
        """Unsubscribe and forget every state: the next fetch must not plan from this one's."""
        sub, self._subscription = self._subscription, None
        if sub is not None:
            self._intake.unsubscribe(sub)
        with self._lock:
            self._raw.clear()
            self._checked = self._arrived
            self._good = (None, -math.inf)
            self._generation += 1

    def receive(self, raw: bytes) -> None:
        """Keep one message as received (CDR bytes); the intake's callback."""
        with self._lock:
            self._arrived += 1
            self._raw.append((self._arrived, self._clock_s(), raw))

    def latest(self) -> tuple[JointState | None, float]:
        """The newest well-formed state received and its reception time [s] ((None, -inf)
        before the first). Checks the messages that arrived since the last read, newest first;
        if none of them is well-formed, the newest well-formed one an earlier read found."""
        with self._lock:
            pending = [entry for entry in self._raw if entry[0] > self._checked]
            self._checked = max(self._checked, self._arrived)
            generation = self._generation
        found = None
        for _, received_s, raw in reversed(pending):   # newest first
            try:
                msg = deserialize_message(raw, JointState)
                joint_state_to_q(msg, self._arm_joints, "goal")
            except PlanningError as err:
                self._logger.warning(f"ignored a malformed {self._topic}: {err.reason}",
                                     throttle_duration_sec=5.0)
                continue
            except Exception as err:  # noqa: BLE001 - undecodable bytes are malformed too
                self._logger.warning(f"ignored an undecodable {self._topic}: {err}",
                                     throttle_duration_sec=5.0)
                continue
            found = (msg, received_s)
            break
        with self._lock:   # concurrent reads: the newest result stays
            if (found is not None and generation == self._generation
                    and found[1] > self._good[1]):
                self._good = found
            return self._good
