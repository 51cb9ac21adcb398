"""Shared shape of the planner action servers.

Each planner node is a `PlannerServer` subclass that only converts its goal to a library call
and the library's result to its action result (`plan`). This base does the ROS part the same
way for all four:

- its stage configs are ROS parameters (`node_params.NODE_PARAMS`, `config_params`): each goal
  is planned with the configs current when it started (a parameter set during a goal applies
  to the next one);

- one goal at a time (planning contexts are not thread-safe): a goal arriving while another is
  being planned is rejected in the goal callback, with the reason logged;
- every other goal is accepted and validated by the library; invalid input ends the goal
  ABORTED with a specific `error_code` and `error_message` (a rejection carries no reason in
  ROS 2, so accept-then-abort is what lets the client see why);
- cancel requests are always accepted; the library polls `should_stop`, so planning stops at
  the next check and the goal ends CANCELED;
- any exception becomes an INTERNAL_ERROR result with the exception text; the node keeps
  serving.
"""
from __future__ import annotations

import threading
import time
import traceback
from typing import Any, Callable, Mapping, Sequence

from pregrasp_runtime.action_qos import action_server_qos
from pregrasp_runtime.goal_feedback import GoalFeedbackPublisher
from pregrasp_runtime.node_runtime import (RESULT_TIMEOUT_S, SCENE_DESCRIPTION, ConfigError,
                                           declare_start_up_parameter, print_error, run_nodes)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from wam_description.scene import SceneError, default_scene_name

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from .config_params import NodeConfigs
from .node_params import NODE_PARAMS


class PlannerServer(Node):
    """Base class: subclasses set `action_type`, `action_name`, `stage` and implement `plan`."""

    action_type: Any = None
    action_name: str = ""
    stage: str = ""

    def __init__(self, node_name: str) -> None:
        super().__init__(node_name)
        scene = declare_start_up_parameter(self, "scene", default_scene_name(),
                                           SCENE_DESCRIPTION)
        try:
            self.ctx = PlanningContext.from_scene(str(scene))
        except SceneError as err:
            raise ConfigError(f"parameter scene: {err}") from None
        self.params = NodeConfigs(self, NODE_PARAMS[node_name])
        self._busy = threading.Lock()
        # Before the action server exists: no goal finds the node until it is ready, and none
        # runs beside its warm-up (on 2 cores the warm-up's CPU slowed the other nodes).
        self._warm_up()
        self._server = ActionServer(
            self, self.action_type, self.action_name,
            execute_callback=self._execute, goal_callback=self._on_goal,
            cancel_callback=self._on_cancel, callback_group=ReentrantCallbackGroup(),
            result_timeout=RESULT_TIMEOUT_S, **action_server_qos())
        self._feedback_pub = GoalFeedbackPublisher(self, self.action_type, self.action_name)
        self.get_logger().info(f"{self.action_name} ready (scene {self.ctx.scene.name})")

    def _warm_up(self) -> None:
        """Run `prepare` and log what it made with its time. A PlanningError is logged, not
        fatal: the goals get their own errors."""
        start = time.perf_counter()
        try:
            made = self.prepare()
        except PlanningError as err:
            self.get_logger().warning(f"{self.stage} warm-up for "
                                      f"{self.ctx.scene.default_task.object!r}: {err}")
            return
        if made is not None:
            self.get_logger().info(f"{self.stage} warm-up: {made} in "
                                   f"{time.perf_counter() - start:.2f} s")

    # Subclasses ----------------------------------------------------------------
    def prepare(self) -> str | None:
        """Fill the context's caches for the scene's default task before the first goal, so
        that it costs what every later one does; says what it made (None: nothing to do).
        Runs before the action server is created (`self.ctx` and `self.params` exist)."""
        return None

    def plan(self, goal: Any, result: Any, feedback: Callable[[float, str], None],
             should_stop: Callable[[], bool], configs: Mapping[str, Any]) -> None:
        """Fill `result` from `goal` with `configs` (parameter group prefix -> config, taken
        when the goal started); raise PlanningError on failure."""
        raise NotImplementedError

    def make_feedback(self, fraction: float, status: str) -> Any:
        """The action's Feedback message for a progress report (override per action)."""
        raise NotImplementedError

    # ROS plumbing --------------------------------------------------------------
    def _on_goal(self, _goal: Any) -> GoalResponse:
        if self._busy.locked():
            self.get_logger().warning(f"{self.action_name}: rejected a goal: busy planning "
                                      "another goal (one at a time)")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, _goal_handle: ServerGoalHandle) -> CancelResponse:
        return CancelResponse.ACCEPT

    def _execute(self, gh: ServerGoalHandle) -> Any:
        result = self.action_type.Result()
        if not self._busy.acquire(blocking=False):
            result.error_code = int(ErrorCode.BUSY)
            result.error_message = f"{self.stage}: busy planning another goal"
            gh.abort()
            return result
        start = time.monotonic()
        try:
            def feedback(fraction: float, status: str) -> None:
                self._feedback_pub.publish(gh, self.make_feedback(fraction, status))

            self.plan(gh.request, result, feedback, lambda: gh.is_cancel_requested,
                      self.params.snapshot())
            if gh.is_cancel_requested:
                raise PlanningCanceled(self.stage)
            result.error_code = int(ErrorCode.SUCCESS)
            gh.succeed()
        except PlanningCanceled as err:
            result.error_code = int(ErrorCode.CANCELED)
            result.error_message = str(err)
            gh.canceled()
        except PlanningError as err:
            result.error_code = int(err.code)
            detail = ("; " + "; ".join(err.details[:12])) if err.details else ""
            result.error_message = f"{err}{detail}"
            self.get_logger().warning(f"{self.action_name}: {result.error_message}")
            gh.abort()
        except Exception as err:  # noqa: BLE001 - a bug must not take the node down
            result.error_code = int(ErrorCode.INTERNAL_ERROR)
            result.error_message = f"{self.stage}: internal error: {type(err).__name__}: {err}"
            self.get_logger().error(f"{self.action_name}: {traceback.format_exc()}")
            gh.abort()
        finally:
            self._busy.release()
        if hasattr(result, "planning_time_s") and not result.planning_time_s:
            result.planning_time_s = time.monotonic() - start
        return result


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Run one planner node in the graph's node runtime; exit code 0 on a clean stop, 2 on a
    ConfigError (bad parameters), printed as ``[ERROR] <reason>``."""
    return run_nodes([factory], args, report_bad_config=print_error("[ERROR] "))
