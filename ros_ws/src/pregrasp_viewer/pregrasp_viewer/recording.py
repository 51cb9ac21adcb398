"""An MCAP recording of a fetch, read whole into memory (mcap + mcap_ros2; no rclpy).

The messages are mcap_ros2's decoded objects, which carry the same field names as the rclpy
classes, so the drawing code reads both alike. Every time is the MCAP log time [ns] (the
recorder's receive time), one clock for all topics.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap_ros2.reader import read_ros2_messages

__all__ = ["Recording", "read_recording", "TOPICS"]

#: The topics the view reads.
TOPICS = ("/robot_description", "/joint_states", "/scene_markers", "/objects",
          "/fetch_object/stage_results", "/fetch_object/runs", "/fetch_object/feedback")


@dataclass
class Recording:
    """What the view needs of one recorded fetch.

    Attributes:
        path: the MCAP file.
        urdf_xml: the /robot_description URDF.
        joint_stamps_ns: (N,) log times of /joint_states [ns].
        joint_names: the /joint_states joint order.
        joint_positions: (N, J) joint positions [rad] (prismatic: m).
        markers: (log_time_ns, visualization_msgs/MarkerArray) in order.
        objects: (log_time_ns, pregrasp_msgs/ObjectStates) in order.
        stage_results: (log_time_ns, pregrasp_msgs/StageResult) in order.
        runs: pregrasp_msgs/FetchRecord (the goal, then the result) in order.
        fetch_stages: (log_time_ns, stage name) of /fetch_object/feedback, in order.
        start_ns, end_ns: the first and last log time of any message read [ns].
    """

    path: Path
    urdf_xml: str
    joint_stamps_ns: np.ndarray
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    markers: list[tuple[int, Any]] = field(default_factory=list)
    objects: list[tuple[int, Any]] = field(default_factory=list)
    stage_results: list[tuple[int, Any]] = field(default_factory=list)
    runs: list[Any] = field(default_factory=list)
    fetch_stages: list[tuple[int, str]] = field(default_factory=list)
    start_ns: int = 0
    end_ns: int = 0

    @property
    def duration_s(self) -> float:
        """From the first to the last message [s]."""
        return (self.end_ns - self.start_ns) / 1e9

    def result(self) -> Any | None:
        """The run's FetchRecord with event "result", if the recording holds it."""
        return next((r for r in self.runs if r.event == "result"), None)

    def goal(self) -> Any | None:
        """The run's FetchRecord with event "goal", if the recording holds it."""
        return next((r for r in self.runs if r.event == "goal"), None)


def read_recording(path: str | Path) -> Recording:
    """Read the view's topics of the MCAP file at `path`.

    Raises:
        ValueError: the file has no /robot_description (nothing to draw the robot from), or
            /joint_states changes its joint order.
    """
    path = Path(path)
    urdf = None
    stamps: list[int] = []
    positions: list[list[float]] = []
    names: tuple[str, ...] | None = None
    rec_lists: dict[str, list] = {t: [] for t in TOPICS}
    first = last = None
    for m in read_ros2_messages(str(path), topics=list(TOPICS)):
        t, topic, msg = int(m.log_time_ns), m.channel.topic, m.ros_msg
        first = t if first is None else min(first, t)
        last = t if last is None else max(last, t)
        if topic == "/robot_description":
            urdf = msg.data
        elif topic == "/joint_states":
            if names is None:
                names = tuple(msg.name)
            elif tuple(msg.name) != names:
                raise ValueError(f"{path}: /joint_states changed its joints to {list(msg.name)}")
            stamps.append(t)
            positions.append(list(msg.position))
        elif topic == "/fetch_object/runs":
            rec_lists[topic].append(msg)
        elif topic == "/fetch_object/feedback":
            rec_lists[topic].append((t, msg.stage))
        else:
            rec_lists[topic].append((t, msg))
    if urdf is None:
        raise ValueError(f"{path}: no /robot_description: the robot cannot be drawn")
    return Recording(
        path=path, urdf_xml=urdf, joint_stamps_ns=np.asarray(stamps, dtype=np.int64),
        joint_names=names or (),
        joint_positions=np.asarray(positions, dtype=float).reshape(len(stamps), len(names or ())),
        markers=rec_lists["/scene_markers"], objects=rec_lists["/objects"],
        stage_results=rec_lists["/fetch_object/stage_results"],
        runs=rec_lists["/fetch_object/runs"], fetch_stages=rec_lists["/fetch_object/feedback"],
        start_ns=first or 0, end_ns=last or 0)
