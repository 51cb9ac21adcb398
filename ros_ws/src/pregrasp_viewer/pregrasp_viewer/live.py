"""The running graph on a view: subscribes to the topics a recording holds and draws them as
they come (the only module of this package that imports rclpy).

A fetch's goal on /fetch_object/runs or a StageResult of another run (by run_id: the
executor does not keep the order of messages across topics) clears the paths of the previous
fetch; each StageResult draws its path; once the run's goal and its selection StageResult are
both in, the s(theta) plot shows the recorded scores (scores_panel) for the object's yaw /objects
gave when the goal came. /joint_states (50 Hz) is drawn at most
DRAW_PERIOD_S apart.
"""
from __future__ import annotations

import math
import threading
from typing import Any

from pregrasp_msgs.msg import FetchObjectGoalFeedback, FetchRecord, ObjectStates, StageResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from pregrasp_viewer.camera import default_camera
from pregrasp_viewer.fetch_view import FetchView
from pregrasp_viewer.scores_panel import show_scores

__all__ = ["LiveView", "DRAW_PERIOD_S"]

DRAW_PERIOD_S = 0.05   # the robot is redrawn at most 20 times a second


def _qos(transient_local: bool = False, depth: int = 10) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient_local
                                  else DurabilityPolicy.VOLATILE))


class LiveView(Node):
    """A node drawing the graph's state on `view`."""

    def __init__(self, view: FetchView, **node_kwargs: Any) -> None:
        super().__init__("viewer", **node_kwargs)
        self.view = view
        self._lock = threading.Lock()
        self._joints: dict[str, float] = {}
        self._joints_dirty = False
        self._aimed = False
        self._objects: Any | None = None
        self._goal: Any | None = None
        self._goal_objects: Any | None = None
        self._results: list[Any] = []
        self._scored_run = ""
        self.create_subscription(String, "/robot_description", self._on_urdf, _qos(True, 1))
        self.create_subscription(JointState, "/joint_states", self._on_joints, _qos())
        self.create_subscription(MarkerArray, "/scene_markers", self._on_markers, _qos())
        self.create_subscription(ObjectStates, "/objects", self._on_objects, _qos())
        self.create_subscription(StageResult, "/fetch_object/stage_results", self._on_stage,
                                 _qos(depth=50))
        self.create_subscription(FetchRecord, "/fetch_object/runs", self._on_run, _qos())
        self.create_subscription(FetchObjectGoalFeedback, "/fetch_object/feedback",
                                 self._on_feedback, _qos())
        self.create_timer(DRAW_PERIOD_S, self._draw_joints)
        view.title_md.content = "**live** (the running graph)"

    def _on_urdf(self, msg: String) -> None:
        self.view.set_robot(msg.data)

    def _on_joints(self, msg: JointState) -> None:
        with self._lock:
            self._joints.update(zip(msg.name, msg.position))
            self._joints_dirty = True

    def _draw_joints(self) -> None:
        with self._lock:
            if not self._joints_dirty:
                return
            joints, self._joints_dirty = dict(self._joints), False
        self.view.set_joints(joints)

    def _on_markers(self, msg: MarkerArray) -> None:
        self.view.set_markers(msg)
        if not self._aimed and self.view.robot is not None:
            self.view.aim_camera(*default_camera(msg, self.view.robot_base()))
            self._aimed = True

    def _on_objects(self, msg: ObjectStates) -> None:
        self._objects = msg
        self.view.set_objects(msg)

    def _on_run(self, msg: FetchRecord) -> None:
        if msg.event == "goal":
            self._goal, self._goal_objects = msg, self._objects
            self._results = [r for r in self._results if r.run_id == msg.run_id]
            self.view.reset_paths(self._objects, self.view.markers)
            self.view.set_stage_results(list(self._results), msg.object_name)
            self.view.plot_md.content = "s(θ): waiting for the selection"
            self.view.set_status(f"fetch {msg.object_name}: started")
            self._maybe_scores()
        elif msg.event == "result":
            outcome = "success" if msg.success else f"failed: {msg.error_message}"
            self.view.set_status(f"fetch {msg.object_name}: {outcome}")

    def _on_feedback(self, msg: FetchObjectGoalFeedback) -> None:
        self.view.set_status(f"stage: {msg.stage} ({100 * msg.progress:.0f}%) {msg.message}")

    def _on_stage(self, msg: StageResult) -> None:
        if self._results and self._results[0].run_id != msg.run_id:
            self._results = []
            self.view.reset_paths(self._objects, self.view.markers)
        self._results.append(msg)
        current = self._goal is not None and self._goal.run_id == msg.run_id
        self.view.set_stage_results(list(self._results),
                                    self._goal.object_name if current else None)
        self._maybe_scores()

    def _maybe_scores(self) -> None:
        """Start the s(theta) plot once per run, when its goal and selection are both in."""
        goal = self._goal
        selection = next((r for r in self._results if r.stage == "selection"), None)
        if (goal is None or selection is None or selection.run_id != goal.run_id
                or self._scored_run == goal.run_id or not self.view.markers):
            return
        self._scored_run = goal.run_id
        theta_i = self._theta_of(self._goal_objects, goal.object_name)
        if theta_i is None or goal.method == "direct":
            self.view.plot_md.content = "s(θ): a direct fetch samples only θi"
            return
        show_scores(self.view, self.view.markers, goal.object_name, theta_i,
                    goal.destination, selection)

    @staticmethod
    def _theta_of(states: Any | None, name: str) -> float | None:
        for s in (states.objects if states is not None else []):
            if s.name == name:
                return float(s.theta_rad) % (2 * math.pi)
        return None
