"""A recording on a timeline: a slider over its time [s], a play button and a speed.

Moving the slider (in the browser or with `Replay.show`) puts the robot, the world and the
stage paths published so far where they were at that time (timeline.Timeline).
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any

from pregrasp_viewer.camera import default_camera
from pregrasp_viewer.fetch_view import FetchView
from pregrasp_viewer.recording import Recording
from pregrasp_viewer.scores_panel import show_scores
from pregrasp_viewer.timeline import Timeline

__all__ = ["Replay"]

PLAY_PERIOD_S = 0.05   # how often playing advances the slider (20 frames per second)
SLIDER_STEP_S = 0.01


class Replay:
    """`recording` shown on `view`, with the timeline controls in its panel."""

    def __init__(self, view: FetchView, recording: Recording) -> None:
        self.view, self.recording = view, recording
        self.timeline = Timeline(recording)
        goal, result = recording.goal(), recording.result()
        self.object_name = (goal.object_name if goal else
                            recording.objects[0][1].objects[0].name if recording.objects else "")
        outcome = ("" if result is None else
                   " - success" if result.success else f" - failed: {result.error_message}")
        view.title_md.content = (f"**{recording.path.name}**<br/>fetch {self.object_name}"
                                 f"{outcome}")
        view.set_robot(recording.urdf_xml)
        if recording.objects:
            view.set_objects(recording.objects[0][1])
        if recording.markers:
            view.set_markers(recording.markers[0][1])
            view.aim_camera(*default_camera(recording.markers[0][1], view.robot_base()))
        gui = view.server.gui
        duration = max(self.timeline.duration_s, SLIDER_STEP_S)
        marks = tuple((round(t, 2), s) for s, t in self.timeline.stage_starts_s()
                      if s in ("rotation", "reach", "transport"))
        self.slider = gui.add_slider("t [s]", 0.0, round(duration, 2), SLIDER_STEP_S, 0.0,
                                     marks=marks or None, order=-10.0)
        self.play_button = gui.add_button("Play", order=-9.0)
        self.speed = gui.add_dropdown("Speed", ("0.25", "0.5", "1", "2", "4"),
                                      initial_value="1", order=-8.0)
        self.slider.on_update(lambda _: self.show(self.slider.value))
        self.play_button.on_click(lambda _: self.toggle_play())
        self._playing = threading.Event()
        self._player: threading.Thread | None = None
        self.show(0.0)

    def show(self, t_s: float) -> None:
        """Everything as it was `t_s` seconds into the recording."""
        frame = self.timeline.frame_at(t_s)
        self.view.set_joints(frame.joint_positions)
        self.view.set_markers(frame.markers)
        self.view.set_stage_results(frame.stage_results, self.object_name)
        self.view.set_status(f"t = {frame.t_s:.2f} s of {self.timeline.duration_s:.2f} s"
                             f" - stage: {frame.stage or '(before the goal)'}")

    def start_scores(self, wait: bool = False) -> threading.Thread | None:
        """Compute and show s(theta) (see scores_panel); None when the recording has no
        selection (a direct fetch or one that failed before it)."""
        rec = self.recording
        selection = next((r for _, r in rec.stage_results if r.stage == "selection"), None)
        goal, result = rec.goal(), rec.result()
        if selection is None or not rec.markers:
            self.view.plot_md.content = "s(θ): the recording has no selection stage"
            return None
        theta_i = (result.theta_initial_rad if result is not None else
                   self._object_theta_at_start())
        if theta_i is None or (goal is not None and goal.method == "direct"):
            self.view.plot_md.content = "s(θ): a direct fetch samples only θi"
            return None
        return show_scores(self.view, rec.markers[0][1], self.object_name, theta_i,
                           goal.destination if goal else "", selection, wait=wait)

    def _object_theta_at_start(self) -> float | None:
        for _, states in self.recording.objects:
            for s in states.objects:
                if s.name == self.object_name:
                    return float(s.theta_rad)
        return None

    def toggle_play(self) -> None:
        """Start playing from the slider's time (from 0 at the end), or pause."""
        if self._playing.is_set():
            self._playing.clear()
            self.play_button.label = "Play"
            return
        if self.slider.value >= self.slider.max - 1e-9:
            self.slider.value = 0.0
        self._playing.set()
        self.play_button.label = "Pause"
        self._player = threading.Thread(target=self._play, name="replay", daemon=True)
        self._player.start()

    def _play(self) -> None:
        last = time.monotonic()
        while self._playing.is_set():
            time.sleep(PLAY_PERIOD_S)
            now = time.monotonic()
            t = self.slider.value + (now - last) * float(self.speed.value)
            last = now
            if t >= self.slider.max:
                t = self.slider.max
                self._playing.clear()
                self.play_button.label = "Play"
            # Setting the value runs the slider's on_update, which shows the frame.
            self.slider.value = math.floor(t / SLIDER_STEP_S) * SLIDER_STEP_S
