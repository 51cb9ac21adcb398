"""The orchestrator's /joint_states watch: subscribed only between start and stop, the newest
well-formed state wins over spoofs, nothing survives a stop (issue 14). No ROS graph: a fake
intake records (un)subscriptions and the test hands CDR bytes to the callback."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from pregrasp_planner.nodes.joint_state_watch import RAW_JOINT_STATES_KEPT, JointStateWatch

ARM = tuple(f"wam_j{i}" for i in range(1, 8))


@dataclass
class FakeIntake:
    live: list[Any] = field(default_factory=list)
    subscribed: int = 0

    def subscribe(self, msg_type: type, topic: str, callback: Any, qos: Any, *,
                  raw: bool = False) -> object:
        assert msg_type is JointState and topic == "/joint_states" and raw
        self.subscribed += 1
        sub = object()
        self.live.append(sub)
        return sub

    def unsubscribe(self, sub: object) -> None:
        self.live.remove(sub)


class QuietLogger:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, text: str, **_: Any) -> None:
        self.warnings.append(text)


class Clock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        self.now_s += 0.02
        return self.now_s


def _state(position: float, names: tuple[str, ...] = ARM) -> bytes:
    msg = JointState(name=list(names), position=[position] * len(names))
    return serialize_message(msg)


def _watch() -> tuple[JointStateWatch, FakeIntake, QuietLogger]:
    intake, logger = FakeIntake(), QuietLogger()
    return JointStateWatch(intake, ARM, logger, clock_s=Clock()), intake, logger  # type: ignore


def test_subscribed_only_between_start_and_stop() -> None:
    watch, intake, _ = _watch()
    assert not watch.watching and intake.live == []
    watch.start()
    watch.start()
    assert watch.watching and intake.subscribed == 1 and len(intake.live) == 1
    watch.stop()
    assert not watch.watching and intake.live == []
    watch.stop()   # idempotent


def test_the_newest_well_formed_state_is_read_and_spoofs_are_skipped() -> None:
    watch, _, logger = _watch()
    watch.start()
    assert watch.latest() == (None, -math.inf)
    watch.receive(_state(0.1))
    watch.receive(_state(0.2))
    watch.receive(_state(9.0, ARM[:6]))           # an arm joint missing
    watch.receive(_state(9.0, ARM + ("wam_j1",)))  # wam_j1 twice
    watch.receive(b"\x00\x01garbage")
    msg, received_s = watch.latest()
    assert list(msg.position) == [0.2] * 7
    assert received_s == 0.04                      # the second message's reception time
    assert len(logger.warnings) == 3
    # A later read with only spoofs since keeps the good state it found.
    watch.receive(_state(float("nan")))
    assert list(watch.latest()[0].position) == [0.2] * 7


def test_a_good_state_survives_one_window_of_spoofs() -> None:
    watch, _, _ = _watch()
    watch.start()
    watch.receive(_state(0.3))
    for _ in range(RAW_JOINT_STATES_KEPT - 1):
        watch.receive(_state(1.0, ARM[:3]))
    assert list(watch.latest()[0].position) == [0.3] * 7


def test_stop_forgets_every_state() -> None:
    watch, _, _ = _watch()
    watch.start()
    watch.receive(_state(0.5))
    assert watch.latest()[0] is not None
    watch.stop()
    watch.start()
    assert watch.latest() == (None, -math.inf)
