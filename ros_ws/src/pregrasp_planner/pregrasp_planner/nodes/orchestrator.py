"""Node `orchestrator`: action /fetch_object (pregrasp_msgs/action/FetchObject).

Runs the fetch sequence (`task.sequence.run_fetch`, the one the library's `plan_fetch` runs:
selection -> rotation, falling back to a direct grasp when the rotation is impossible -> reach
-> transport) over the planner actions (`fetch_run.FetchRun`) and, unless `plan_only`,
executes every stage on the simulator (/wam/execute_trajectory): approach, rotation with the
object caged, reach, hand close (object fixtured), transport, release. Every run is recorded
to its own MCAP file when a recorder is running, and every stage's output is published on
/fetch_object/stage_results.

One fetch at a time: a goal arriving while another runs is rejected (logged). Invalid goals are
accepted and aborted with a specific error, so the client sees why. A cancel request cancels
the child goal (which stops the arm on the simulator) and ends the fetch CANCELED.

    python -m pregrasp_planner.nodes.orchestrator --ros-args -p scene:=kettle_counter
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any

from pregrasp_msgs.action import (ExecuteTrajectory, FetchObject, PlanReach, PlanRotation,
                                  PlanTransport, SelectTransition)
from pregrasp_msgs.msg import ObjectStates, StageResult
from pregrasp_msgs.srv import StartRecording, StopRecording
from pregrasp_runtime.action_qos import action_service_qos
from pregrasp_runtime.node_runtime import ConfigError
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState

from wam_description.scene import SceneError, default_scene_name, load_scene

from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.reach.config import ReachConfig
from pregrasp_planner.planners.transport.config import TransportConfig
from .async_calls import AsyncCalls, ParentCanceled, SafeActionClient
from .conversions import joint_state_to_q
from .fetch_run import ARM_JOINTS, DEFAULT_EXECUTION_TIMEOUT_S, DEFAULT_PLANNING_TIMEOUT_S, FetchRun
from .planner_server import run_node

SERVICE_TIMEOUT_S = 5.0


class OrchestratorNode(Node):
    def __init__(self) -> None:
        super().__init__("orchestrator")
        scene = str(self.declare_parameter("scene", default_scene_name()).value)
        try:
            self.scene = load_scene(scene)
        except SceneError as err:
            raise ConfigError(f"parameter scene: {err}") from None
        self._group = ReentrantCallbackGroup()
        self.calls = AsyncCalls(self, self._group)
        self._lock = threading.Lock()
        self._busy = False
        self.joint_state: JointState | None = None
        self.joint_state_received_s = -math.inf  # time.monotonic() of its reception
        self.objects: dict[str, Any] = {}
        self.create_subscription(JointState, "/joint_states", self._on_joints, 10,
                                 callback_group=self._group)
        self.create_subscription(ObjectStates, "/objects", self._on_objects, 10,
                                 callback_group=self._group)
        self.stage_results_pub = self.create_publisher(StageResult, "/fetch_object/stage_results", 10)
        g = self._group
        self.actions = {
            "selection": (SafeActionClient(self, SelectTransition, "/select_transition",
                                       callback_group=g), "/select_transition"),
            "rotation": (SafeActionClient(self, PlanRotation, "/plan_rotation", callback_group=g),
                         "/plan_rotation"),
            "reach": (SafeActionClient(self, PlanReach, "/plan_reach", callback_group=g),
                      "/plan_reach"),
            "transport": (SafeActionClient(self, PlanTransport, "/plan_transport",
                                       callback_group=g), "/plan_transport"),
            "execute": (SafeActionClient(self, ExecuteTrajectory, "/wam/execute_trajectory",
                                     callback_group=g), "/wam/execute_trajectory"),
        }
        self._rec_start = self.create_client(StartRecording, "/recorder/start", callback_group=g)
        self._rec_stop = self.create_client(StopRecording, "/recorder/stop", callback_group=g)
        self._server = ActionServer(self, FetchObject, "/fetch_object",
                                    execute_callback=self._execute,
                                    goal_callback=self._on_goal,
                                    cancel_callback=lambda _gh: CancelResponse.ACCEPT,
                                    callback_group=g, **action_service_qos())
        self.get_logger().info(f"/fetch_object ready (scene {self.scene.name})")

    # ------------------------------------------------------------------ state
    def _on_joints(self, msg: JointState) -> None:
        # A malformed state (repeated or missing arm joints, unequal arrays, NaN) is dropped,
        # not stored: a fetch plans from the last well-formed one, never from a spoof.
        try:
            joint_state_to_q(msg, ARM_JOINTS, "goal")
        except PlanningError as err:
            self.get_logger().warning(f"ignored a malformed /joint_states: {err.reason}",
                                      throttle_duration_sec=5.0)
            return
        self.joint_state, self.joint_state_received_s = msg, time.monotonic()

    def _on_objects(self, msg: ObjectStates) -> None:
        self.objects = {o.name: o for o in msg.objects}

    def _on_goal(self, goal: FetchObject.Goal) -> GoalResponse:
        with self._lock:
            if self._busy:
                self.get_logger().warning(
                    f"rejected FetchObject({goal.object_name!r}): busy with another fetch "
                    "(one at a time; send it when the current one ends)")
                return GoalResponse.REJECT
            self._busy = True
        return GoalResponse.ACCEPT

    # -------------------------------------------------------------- validation
    def _validate(self, goal: FetchObject.Goal) -> tuple[str, str, float, float]:
        if goal.object_name not in self.scene.objects:
            raise PlanningError("goal", ErrorCode.UNKNOWN_OBJECT,
                                f"unknown object {goal.object_name!r}; scene "
                                f"{self.scene.name!r} has {sorted(self.scene.objects)}")
        destination = goal.destination or self.scene.default_task.destination
        if destination not in self.scene.destinations:
            raise PlanningError("goal", ErrorCode.UNKNOWN_DESTINATION,
                                f"unknown destination {destination!r}; scene "
                                f"{self.scene.name!r} has {sorted(self.scene.destinations)}")
        method = goal.method or "pregrasp"
        if method not in ("pregrasp", "direct"):
            raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                                f"method must be 'pregrasp' or 'direct', got {goal.method!r}")
        timeouts = []
        for name, value, default in (("planning_timeout_s", goal.planning_timeout_s,
                                      DEFAULT_PLANNING_TIMEOUT_S),
                                     ("execution_timeout_s", goal.execution_timeout_s,
                                      DEFAULT_EXECUTION_TIMEOUT_S)):
            if not math.isfinite(value) or value < 0.0:
                raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                                    f"{name} must be a finite number >= 0 (0 = default "
                                    f"{default:.0f} s), got {value}")
            timeouts.append(value or default)
        _check_planning_timeout(timeouts[0])
        return destination, method, timeouts[0], timeouts[1]

    # ----------------------------------------------------------------- execute
    async def _execute(self, gh: Any) -> FetchObject.Result:
        goal, result = gh.request, FetchObject.Result()
        run = FetchRun(self, gh, result)
        try:
            destination, method, plan_timeout, exec_timeout = self._validate(goal)
            run.plan_timeout, run.exec_timeout = plan_timeout, exec_timeout
            result.mcap_path = await self._start_recording(f"fetch_{goal.object_name}")
            await run.fetch(goal.object_name, destination, method, goal.plan_only, goal.seed)
            result.success = True
            result.error_code = int(ErrorCode.SUCCESS)
            gh.succeed()
        except ParentCanceled:
            result.error_code = int(ErrorCode.CANCELED)
            result.error_message = f"canceled during {run.stage}"
            result.failed_stage = run.stage
            gh.canceled()
        except PlanningError as err:
            result.error_code = int(err.code)
            result.failed_stage = err.stage
            result.error_message = str(err)
            self.get_logger().warning(f"fetch failed: {err}")
            gh.abort()
        except Exception as err:  # noqa: BLE001 - report, keep serving
            self.get_logger().error(f"fetch crashed: {type(err).__name__}: {err}")
            result.error_code = int(ErrorCode.INTERNAL_ERROR)
            result.error_message = f"{run.stage}: internal error: {type(err).__name__}: {err}"
            result.failed_stage = run.stage
            gh.abort()
        finally:
            run.publish("fetch", result.error_code, result.error_message)
            await self._stop_recording()
            with self._lock:
                self._busy = False
        return result

    async def _start_recording(self, label: str) -> str:
        for _ in range(20):  # a recorder started with the graph may still be discovering
            if self._rec_start.service_is_ready():
                break
            await self.calls.sleep(0.1)
        if not self._rec_start.service_is_ready():
            self.get_logger().info("no recorder running: this fetch is not recorded")
            return ""
        future = self._rec_start.call_async(StartRecording.Request(label=label))
        try:
            response = await self.calls.wait(future, SERVICE_TIMEOUT_S, "recording",
                                               "/recorder/start")
        except PlanningError as err:
            self.get_logger().warning(f"recording not started: {err}")
            return ""
        return response.path if response.success else ""

    async def _stop_recording(self) -> None:
        if self._rec_stop.service_is_ready():
            try:
                await self.calls.wait(self._rec_stop.call_async(StopRecording.Request()),
                                       SERVICE_TIMEOUT_S, "recording", "/recorder/stop")
            except PlanningError as err:
                self.get_logger().warning(f"recording not stopped cleanly: {err}")


def _check_planning_timeout(planning_timeout_s: float) -> None:
    """Refuse, before the first stage, a planning timeout [s] a stage would refuse: the limit
    goes to every reach and transport goal, so their own configs judge it (a stage refusing it
    halfway used to leave the arm at a grasp it could not carry away)."""
    for config in (ReachConfig, TransportConfig):
        try:
            config(time_limit_s=planning_timeout_s)
        except PlanningError as err:
            raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                                f"planning_timeout_s is passed to every planning stage as "
                                f"time_limit_s, and {err.stage}: {err.reason}") from None


def main(args: list[str] | None = None) -> int:
    return run_node(OrchestratorNode, args)


if __name__ == "__main__":
    sys.exit(main())
