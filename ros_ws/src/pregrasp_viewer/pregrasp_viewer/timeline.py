"""What the world looked like at a time of a recording: the state each topic last gave.

A time is in seconds from the recording's first message. At time t the robot stands at the
last /joint_states sample logged at or before t (before the first sample: the first), the
world is the last /scene_markers array at or before t, and so on: what a live subscriber
would have had on screen at that moment.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from pregrasp_viewer.recording import Recording

__all__ = ["Frame", "Timeline"]


@dataclass(frozen=True)
class Frame:
    """The recording at one time.

    Attributes:
        t_s: seconds from the recording's first message.
        joint_positions: joint name -> position [rad] (prismatic: m).
        markers: the visualization_msgs/MarkerArray on screen (None before the first).
        stage: the fetch stage /fetch_object/feedback last named ('' before the first).
        stage_results: the StageResult messages published so far, in order.
    """

    t_s: float
    joint_positions: dict[str, float]
    markers: Any | None
    stage: str
    stage_results: tuple[Any, ...]


def _last_at_or_before(stamps: Sequence[int], t_ns: int) -> int:
    """Index of the last stamp <= t_ns, or -1 when every stamp is later."""
    return bisect.bisect_right(stamps, t_ns) - 1


class Timeline:
    """Frames of a `Recording` at any time in [0, duration_s]."""

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self._joint_ns = recording.joint_stamps_ns.tolist()
        self._marker_ns = [t for t, _ in recording.markers]
        self._stage_ns = [t for t, _ in recording.fetch_stages]
        self._result_ns = [t for t, _ in recording.stage_results]

    @property
    def duration_s(self) -> float:
        """The recording's length [s]."""
        return self.recording.duration_s

    def time_of(self, t_ns: int) -> float:
        """A log time [ns] as seconds on this timeline."""
        return (t_ns - self.recording.start_ns) / 1e9

    def stage_starts_s(self) -> list[tuple[str, float]]:
        """(stage, time [s]) where /fetch_object/feedback first names each stage."""
        out: list[tuple[str, float]] = []
        for t, stage in self.recording.fetch_stages:
            if not out or out[-1][0] != stage:
                out.append((stage, self.time_of(t)))
        return out

    def frame_at(self, t_s: float) -> Frame:
        """The recording at `t_s` seconds (clamped to [0, duration_s])."""
        rec = self.recording
        t_s = float(np.clip(t_s, 0.0, self.duration_s))
        t_ns = rec.start_ns + int(round(t_s * 1e9))
        joints: dict[str, float] = {}
        if len(self._joint_ns):
            i = max(_last_at_or_before(self._joint_ns, t_ns), 0)
            joints = dict(zip(rec.joint_names, rec.joint_positions[i].tolist()))
        i = _last_at_or_before(self._marker_ns, t_ns)
        markers = rec.markers[i][1] if i >= 0 else None
        i = _last_at_or_before(self._stage_ns, t_ns)
        stage = rec.fetch_stages[i][1] if i >= 0 else ""
        n = _last_at_or_before(self._result_ns, t_ns) + 1
        results = tuple(msg for _, msg in rec.stage_results[:n])
        return Frame(t_s, joints, markers, stage, results)
