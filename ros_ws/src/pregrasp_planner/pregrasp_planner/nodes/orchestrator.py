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

Parameters ``fetch.*`` (`node_params.OrchestratorConfig`): the planning and execution timeouts
used when the goal's are 0 (a goal's non-zero timeout wins) and the first reach's time limit;
a fetch keeps the values current when it started.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from pregrasp_msgs.action import (ExecuteTrajectory, FetchObject, PlanReach, PlanRotation,
                                  PlanTransport, SelectTransition)
from pregrasp_msgs.msg import FetchRecord, ObjectStates, StageResult
from pregrasp_msgs.srv import StartRecording, StopRecording
from pregrasp_runtime.action_qos import action_server_qos, action_service_qos
from pregrasp_runtime.goal_feedback import GoalFeedbackPublisher
from pregrasp_runtime.intake import Intake
from pregrasp_runtime.node_runtime import (SCENE_DESCRIPTION, ConfigError,
                                           declare_start_up_parameter)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from wam_description.models import load_wam
from wam_description.scene import SceneError, default_scene_name, load_scene

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.errors import ErrorCode, PlanningError
from .async_calls import AsyncCalls, ParentCanceled, SafeActionClient
from .config_params import NodeConfigs
from .fetch_run import ARM_JOINTS, STAGE_RESULTS_TOPIC, FetchRun
from .joint_state_watch import JointStateWatch
from .node_params import NODE_PARAMS, OrchestratorConfig, check_planning_timeout
from .planner_server import run_node

RUNS_TOPIC = "/fetch_object/runs"  # FetchRecord: the goal and the result of every fetch
#: What a FetchRecord copies from the goal and from the result: every field it shares with
#: them (FetchRecord.msg mirrors FetchObject.action, so a field added to both is recorded).
_RECORD_FIELDS = tuple(FetchRecord.get_fields_and_field_types())
RECORDED_GOAL_FIELDS = tuple(f for f in _RECORD_FIELDS
                             if f in FetchObject.Goal.get_fields_and_field_types())
RECORDED_RESULT_FIELDS = tuple(f for f in _RECORD_FIELDS
                               if f in FetchObject.Result.get_fields_and_field_types())
SERVICE_TIMEOUT_S = 5.0
#: How long the recorder may take, at a stop, to receive what this fetch published [s]: the
#: receive lag on a loaded 2-core machine reached 1.27 s (issue 13).
RECORDING_CATCH_UP_S = 5.0
RECORDING_START_TRIES = 3    # a start whose reply is lost is retried with the same id
RECORDING_START_TRY_S = 2.0  # s per try: opening a file takes milliseconds
#: How long a started recording may take to be matched by this node's recorded publishers
#: [s]. The recorder's reply means its new subscriptions see our publishers; DDS matches the
#: other direction on its own time, and a message published before our writer knows the
#: recorder's reader never reaches it (CI lost the goal record this way under load).
RECORDER_MATCH_WAIT_S = 3.0


@dataclass(frozen=True)
class Recording:
    """This run's own file: its path and recorder id ("" when it has none), and the status
    the result reports ("complete", or why the file is missing or incomplete)."""

    path: str
    recording_id: str
    status: str


class OrchestratorNode(Node):
    def __init__(self) -> None:
        super().__init__("orchestrator")
        scene = str(declare_start_up_parameter(self, "scene", default_scene_name(),
                                               SCENE_DESCRIPTION))
        try:
            self.scene = load_scene(scene)
        except SceneError as err:
            raise ConfigError(f"parameter scene: {err}") from None
        self.params = NodeConfigs(self, NODE_PARAMS["orchestrator"])
        # The fetch's start check (task.start_check) before any planner is asked: a start in
        # collision used to be refused by the reach after selection and rotation (7 s).
        self.start_checker = CollisionChecker(load_wam(self.scene.robot_base_pose), self.scene)
        self._group = ReentrantCallbackGroup()
        self.calls = AsyncCalls(self, self._group)
        self._lock = threading.Lock()
        self._busy = False
        self.objects: dict[str, Any] = {}
        self.objects_received_s = 0.0  # time.monotonic() of the last /objects
        # Served by a thread of their own, not the executor: there a 50 Hz /joint_states cost
        # about 20 % of one core in wait-set rebuilds with nothing running (issue 14).
        # /joint_states only while a fetch runs (`JointStateWatch`); /objects (1 Hz at rest)
        # always, so a fetch knows the objects at once.
        self._intake = Intake(self, "states")
        self._joints = JointStateWatch(self._intake, ARM_JOINTS, self.get_logger())
        self._intake.subscribe(ObjectStates, "/objects", self._on_objects, QoSProfile(depth=10))
        # What a fetch publishes for its recording, and how many since the recording started
        # (the stop waits for the recorder to hold them all).
        self._recorded_pubs = {STAGE_RESULTS_TOPIC: self.create_publisher(
                                   StageResult, STAGE_RESULTS_TOPIC, 10),
                               RUNS_TOPIC: self.create_publisher(FetchRecord, RUNS_TOPIC, 10)}
        self.published_since_start: dict[str, int] = {}
        g = self._group
        stage_actions = {"selection": (SelectTransition, "/select_transition"),
                         "rotation": (PlanRotation, "/plan_rotation"),
                         "reach": (PlanReach, "/plan_reach"),
                         "transport": (PlanTransport, "/plan_transport"),
                         "execute": (ExecuteTrajectory, "/wam/execute_trajectory")}
        self.actions = {stage: (SafeActionClient(self, action_type, name, callback_group=g,
                                                 **action_service_qos()), name)
                        for stage, (action_type, name) in stage_actions.items()}
        for _client, name in self.actions.values():
            self.calls.watch(name)  # matched by the first fetch: a dead child is told at once
        self._rec_start = self.create_client(StartRecording, "/recorder/start", callback_group=g)
        self._rec_stop = self.create_client(StopRecording, "/recorder/stop", callback_group=g)
        self._server = ActionServer(self, FetchObject, "/fetch_object",
                                    execute_callback=self._execute,
                                    goal_callback=self._on_goal,
                                    cancel_callback=lambda _gh: CancelResponse.ACCEPT,
                                    callback_group=g, **action_server_qos())
        self.feedback_pub = GoalFeedbackPublisher(self, FetchObject, "/fetch_object")
        self.get_logger().info(f"/fetch_object ready (scene {self.scene.name})")

    # ------------------------------------------------------------------ state
    @property
    def joint_state(self) -> JointState | None:
        """The newest well-formed /joint_states received during this fetch, None before the
        first (`JointStateWatch.latest`: a malformed state is never returned)."""
        return self._joints.latest()[0]

    @property
    def joint_state_received_s(self) -> float:
        """time.monotonic() [s] at the reception of `joint_state` (-inf before the first)."""
        return self._joints.latest()[1]

    def watch_joint_states(self, on: bool) -> None:
        """Subscribe to /joint_states (a fetch begins) or unsubscribe and forget (it ended)."""
        if on:
            self._joints.start()
        else:
            self._joints.stop()

    def _on_objects(self, msg: ObjectStates) -> None:
        self.objects = {o.name: o for o in msg.objects}
        self.objects_received_s = time.monotonic()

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
    def _validate(self, goal: FetchObject.Goal,
                  config: OrchestratorConfig) -> tuple[str, str, float, float]:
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
                                      config.planning_timeout_s),
                                     ("execution_timeout_s", goal.execution_timeout_s,
                                      config.execution_timeout_s)):
            if not math.isfinite(value) or value < 0.0:
                raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                                    f"{name} must be a finite number >= 0 (0 = the "
                                    f"parameter fetch.{name}, {default:g} s), got {value}")
            timeouts.append(value or default)
        check_planning_timeout(timeouts[0], "goal")
        return destination, method, timeouts[0], timeouts[1]

    # ----------------------------------------------------------------- execute
    async def _execute(self, gh: Any) -> FetchObject.Result:
        goal, result = gh.request, FetchObject.Result()
        run = FetchRun(self, gh, result)
        # The rule (FetchObject.action): a goal refused for its own fields gets no file.
        recording = Recording("", "", "not recorded: the goal's fields were refused")
        goal_recorded = False
        try:
            config = self.params.get("fetch")  # this fetch's, whatever is set meanwhile
            destination, method, plan_timeout, exec_timeout = self._validate(goal, config)
            run.plan_timeout, run.exec_timeout = plan_timeout, exec_timeout
            run.target_reach_timeout = config.target_reach_time_limit_s
            self.watch_joint_states(True)   # matched long before the recording has started
            recording = await self._start_recording(f"fetch_{goal.object_name}",
                                                    f"{run.run_id}_{run.goal_id_hex[:8]}")
            self.published_since_start = {}  # one fetch at a time (_busy)
            result.mcap_path, result.recording_status = recording.path, recording.status
            self._publish_record(run, "goal", result)
            goal_recorded = True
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
            self.watch_joint_states(False)
            run.publish("fetch", result.error_code, result.error_message)
            if not goal_recorded:  # refused for its own fields: no file, still on the topic
                self._publish_record(run, "goal", result)
            self._publish_record(run, "result", result)
            result.recording_status = await self._stop_recording(recording)
            with self._lock:
                self._busy = False
        return result

    def _publish_record(self, run: FetchRun, event: str, result: FetchObject.Result) -> None:
        """The run's goal, or its result so far, on /fetch_object/runs (FetchRecord.msg)."""
        msg = FetchRecord(run_id=run.run_id, goal_id=run.goal_id_hex, event=event)
        for name in RECORDED_GOAL_FIELDS:
            setattr(msg, name, getattr(run.gh.request, name))
        if event == "result":
            for name in RECORDED_RESULT_FIELDS:
                setattr(msg, name, getattr(result, name))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.publish_recorded(RUNS_TOPIC, msg)

    def publish_recorded(self, topic: str, msg: Any) -> None:
        """Publish on one of the fetch's recorded topics, counted for the recording's stop."""
        self._recorded_pubs[topic].publish(msg)
        self.published_since_start[topic] = self.published_since_start.get(topic, 0) + 1

    async def _start_recording(self, label: str, recording_id: str) -> Recording:
        """Open this run's own file. A lost reply is retried with the same id, which the
        recorder answers with the same file (a start-up race can lose the first reply)."""
        for _ in range(20):  # a recorder started with the graph may still be discovering
            if self._rec_start.service_is_ready():
                break
            await self.calls.sleep(0.1)
        if not self._rec_start.service_is_ready():
            self.get_logger().info("no recorder running: this fetch is not recorded")
            return Recording("", "", "not recorded: no recorder is running (/recorder/start)")
        request = StartRecording.Request(label=label, recording_id=recording_id,
                                         owner=self.get_fully_qualified_name())
        # The recorder subscribes to volatile topics only while recording, so its readers
        # are new ones: each publisher's matched count rises above this.
        readers_before = {t: p.get_subscription_count() for t, p in self._recorded_pubs.items()}
        error: PlanningError | None = None
        for _ in range(RECORDING_START_TRIES):
            try:
                response = await self.calls.wait(self._rec_start.call_async(request),
                                                  RECORDING_START_TRY_S, "recording",
                                                  "/recorder/start")
            except PlanningError as err:
                error = err
                continue
            if response.success:
                await self._await_recorder_readers(readers_before)
                return Recording(response.path, response.recording_id, "complete")
            self.get_logger().warning(f"recording not started: {response.message}")
            return Recording("", "", f"not recorded to its own file: {response.message}")
        self.get_logger().warning(f"recording not started: {error}")
        return Recording("", "", f"not recorded: {error}")

    async def _await_recorder_readers(self, readers_before: dict[str, int]) -> None:
        """Wait, at most RECORDER_MATCH_WAIT_S, until every recorded publisher has matched
        one reader more than before the start (the recorder's). A timeout is only logged:
        the stop then reports exactly which messages the file lacks."""
        deadline_s = time.monotonic() + RECORDER_MATCH_WAIT_S
        while True:
            unmatched = [t for t, p in self._recorded_pubs.items()
                         if p.get_subscription_count() <= readers_before[t]]
            if not unmatched or time.monotonic() >= deadline_s:
                break
            await self.calls.sleep(0.01)
        if unmatched:
            self.get_logger().warning(
                f"the recorder's readers of {', '.join(unmatched)} are not matched after "
                f"{RECORDER_MATCH_WAIT_S:g} s: their first messages may be missing")

    async def _stop_recording(self, recording: Recording) -> str:
        """Finalize this run's file; the run's recording status."""
        if not recording.recording_id:
            return recording.status
        incomplete = (f"incomplete: the recorder did not finalize {recording.path} ({{}}); "
                      f"repair it with 'ros2 bag recover {recording.path}'")
        if not self._rec_stop.service_is_ready():
            return incomplete.format("/recorder/stop is gone: the recorder died")
        topics = sorted(self.published_since_start)
        request = StopRecording.Request(
            recording_id=recording.recording_id, expect_topics=topics,
            expect_counts=[self.published_since_start[t] for t in topics],
            expect_timeout_s=RECORDING_CATCH_UP_S)
        try:
            response = await self.calls.wait(
                self._rec_stop.call_async(request),
                SERVICE_TIMEOUT_S + RECORDING_CATCH_UP_S, "recording", "/recorder/stop",
                server_ready=self._rec_stop.service_is_ready)
        except PlanningError as err:
            self.get_logger().warning(f"recording not stopped cleanly: {err}")
            return incomplete.format(err.reason)
        if not response.success:
            self.get_logger().warning(f"recording not stopped: {response.message}")
            return incomplete.format(response.message)
        if response.missing:
            return (f"incomplete: {recording.path} is finalized but lacks messages this fetch "
                    f"published ({response.missing})")
        return "complete"


def main(args: list[str] | None = None) -> int:
    return run_node(OrchestratorNode, args)


if __name__ == "__main__":
    sys.exit(main())
