"""Node `orchestrator`: action /fetch_object (pregrasp_msgs/action/FetchObject).

Sequences the planner actions (selection -> rotation, falling back to a direct grasp when the
rotation fails -> reach -> transport) and, unless `plan_only`, executes every stage on the
simulator (/wam/execute_trajectory): approach, rotation with the object caged, reach, hand
close (object fixtured), transport, release. Every run is recorded to its own MCAP file when a
recorder is running, and every stage's output is published on /fetch_object/stage_results.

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
from typing import Any, Callable

import numpy as np
from pregrasp_msgs.action import (ExecuteTrajectory, FetchObject, PlanReach, PlanRotation,
                                  PlanTransport, SelectTransition)
from pregrasp_msgs.msg import ObjectStates, StageResult, StageTiming
from pregrasp_msgs.srv import StartRecording, StopRecording
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from wam_description.models import Q_HOME_RAD
from wam_description.scene import SceneError, default_scene_name, load_scene

from pregrasp_planner.errors import REACH_RETRY_CODES, TARGET_REACH_TIME_LIMIT_S, ErrorCode, PlanningError
from .async_calls import AsyncCalls, ParentCanceled, SafeActionClient
from .conversions import trajectory_positions
from .planner_server import ConfigError, run_node

ARM_JOINTS = tuple(f"wam_j{i}" for i in range(1, 8))
DEFAULT_PLANNING_TIMEOUT_S = 60.0
DEFAULT_EXECUTION_TIMEOUT_S = 120.0
SERVICE_TIMEOUT_S = 5.0
STATE_WAIT_S = 5.0  # how long a fetch waits for the first /joint_states and /objects
# Progress (0..1) at the start of each stage, for the feedback bar.
# The approach to the first caging grasp reports as part of the rotation stage.
PROGRESS = {"selection": 0.0, "rotation": 0.15, "reach": 0.45, "grasp": 0.6, "transport": 0.65,
            "release": 0.95}


class OrchestratorNode(Node):
    def __init__(self) -> None:
        super().__init__("orchestrator")
        scene = str(self.declare_parameter("scene", default_scene_name()).value)
        try:
            self.scene = load_scene(scene)
        except SceneError as err:
            raise ConfigError(f"parameter scene: {err}") from None
        self._group = ReentrantCallbackGroup()
        self._calls = AsyncCalls(self, self._group)
        self._lock = threading.Lock()
        self._busy = False
        self._joint_state: JointState | None = None
        self._objects: dict[str, Any] = {}
        self.create_subscription(JointState, "/joint_states", self._on_joints, 10,
                                 callback_group=self._group)
        self.create_subscription(ObjectStates, "/objects", self._on_objects, 10,
                                 callback_group=self._group)
        self._stage_pub = self.create_publisher(StageResult, "/fetch_object/stage_results", 10)
        g = self._group
        self._actions = {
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
                                    callback_group=g)
        self.get_logger().info(f"/fetch_object ready (scene {self.scene.name})")

    # ------------------------------------------------------------------ state
    def _on_joints(self, msg: JointState) -> None:
        self._joint_state = msg

    def _on_objects(self, msg: ObjectStates) -> None:
        self._objects = {o.name: o for o in msg.objects}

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
        return destination, method, timeouts[0], timeouts[1]

    # ----------------------------------------------------------------- execute
    async def _execute(self, gh: Any) -> FetchObject.Result:
        goal, result = gh.request, FetchObject.Result()
        run = _Run(self, gh, result)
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
            await self._calls.sleep(0.1)
        if not self._rec_start.service_is_ready():
            self.get_logger().info("no recorder running: this fetch is not recorded")
            return ""
        future = self._rec_start.call_async(StartRecording.Request(label=label))
        try:
            response = await self._calls.wait(future, SERVICE_TIMEOUT_S, "recording",
                                               "/recorder/start")
        except PlanningError as err:
            self.get_logger().warning(f"recording not started: {err}")
            return ""
        return response.path if response.success else ""

    async def _stop_recording(self) -> None:
        if self._rec_stop.service_is_ready():
            try:
                await self._calls.wait(self._rec_stop.call_async(StopRecording.Request()),
                                       SERVICE_TIMEOUT_S, "recording", "/recorder/stop")
            except PlanningError as err:
                self.get_logger().warning(f"recording not stopped cleanly: {err}")


class _Run:
    """One FetchObject run: the stage sequence and its bookkeeping."""

    def __init__(self, node: OrchestratorNode, gh: Any, result: FetchObject.Result) -> None:
        self.node, self.gh, self.result = node, gh, result
        self.stage = "goal"
        self.plan_timeout = DEFAULT_PLANNING_TIMEOUT_S
        self.exec_timeout = DEFAULT_EXECUTION_TIMEOUT_S
        self.plan_only = False
        self.q_now = np.zeros(7)
        self.run_id = f"{time.strftime('%Y%m%dT%H%M%S')}_{gh.request.object_name}"

    # -- helpers
    def canceled(self) -> bool:
        return self.gh.is_cancel_requested

    def feedback(self, stage: str, message: str, within: float = 0.0) -> None:
        self.stage = stage
        stages = list(PROGRESS)
        nxt = PROGRESS[stages[stages.index(stage) + 1]] if stage != stages[-1] else 1.0
        progress = PROGRESS[stage] + within * (nxt - PROGRESS[stage])
        self.gh.publish_feedback(FetchObject.Feedback(stage=stage, progress=float(progress),
                                                      message=message))

    def publish(self, stage: str, code: int, message: str = "", trajectory=None,
                thetas=(), theta: float = 0.0, planning_s: float = 0.0,
                execution_s: float = 0.0) -> None:
        msg = StageResult(run_id=self.run_id, stage=stage, error_code=int(code),
                          error_message=message, theta_rad=float(theta),
                          object_theta_rad=[float(t) for t in thetas],
                          planning_time_s=float(planning_s), execution_time_s=float(execution_s))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        if trajectory is not None:
            msg.trajectory = trajectory
        self.node._stage_pub.publish(msg)

    def timing(self, stage: str, planning_s: float, execution_s: float = 0.0) -> None:
        self.result.timings.append(StageTiming(stage=stage, planning_time_s=float(planning_s),
                                               execution_time_s=float(execution_s)))

    def start_state(self) -> JointState:
        return JointState(name=list(ARM_JOINTS), position=[float(v) for v in self.q_now],
                          velocity=[0.0] * 7, effort=[0.0] * 7)

    async def plan(self, stage: str, goal: Any, status: Callable[[Any], str]) -> Any:
        client, name = self.node._actions[stage]

        def on_feedback(msg: Any) -> None:
            fb = msg.feedback
            self.feedback(self.stage, f"{stage}: {status(fb)}",
                          float(getattr(fb, "progress", 0.5)))

        res = await self.node._calls.run_action(client, name, goal, stage,
                                                self.plan_timeout + 10.0, self.canceled,
                                                on_feedback)
        if res.error_code != ErrorCode.SUCCESS:
            raise PlanningError(stage, ErrorCode(res.error_code), res.error_message)
        return res

    async def execute(self, stage: str, trajectory: JointTrajectory | None, hand: str,
                      object_name: str, coupling: int) -> float:
        """Run one trajectory (or only a hand/coupling change) on the simulator; returns the
        executed duration [s]. Plan-only runs just advance q_now."""
        duration = 0.0
        if trajectory is not None and trajectory.points:
            last = trajectory.points[-1].time_from_start
            duration = last.sec + last.nanosec * 1e-9
        if self.plan_only:
            if trajectory is not None and trajectory.points:
                self.q_now = trajectory_positions(trajectory, ARM_JOINTS, stage)[-1]
            return 0.0
        self.feedback("rotation" if stage == "approach" else stage,
                      f"executing {stage} ({duration:.1f} s)")
        goal = ExecuteTrajectory.Goal(trajectory=trajectory or JointTrajectory(),
                                      hand_preshape=hand, object_name=object_name,
                                      coupling=coupling)
        client, name = self.node._actions["execute"]
        res = await self.node._calls.run_action(client, name, goal, stage,
                                                min(self.exec_timeout, duration + 30.0),
                                                self.canceled)
        if res.error_code != ErrorCode.SUCCESS:
            raise PlanningError(stage, ErrorCode(res.error_code),
                                f"execution failed: {res.error_message}")
        self.q_now = np.array([dict(zip(res.final_state.name, res.final_state.position))[n]
                               for n in ARM_JOINTS])
        return duration

    def current_state(self, object_name: str) -> float:
        """Read the arm configuration and the object's orientation from the simulator."""
        node = self.node
        js = node._joint_state
        if js is None:
            if not self.plan_only:
                raise PlanningError("goal", ErrorCode.NODE_UNAVAILABLE,
                                    "no /joint_states received: is wam_sim running?")
            self.q_now = np.array(Q_HOME_RAD)  # plan-only without a simulator
        else:
            by_name = dict(zip(js.name, js.position))
            self.q_now = np.array([by_name[n] for n in ARM_JOINTS])
        state = node._objects.get(object_name)
        if state is None:
            if not self.plan_only:
                raise PlanningError("goal", ErrorCode.NODE_UNAVAILABLE,
                                    f"no /objects state for {object_name!r}: is wam_sim running?")
            return float(node.scene.objects[object_name].theta_initial_rad)
        # The planners place the object on its scene pivot; refuse to plan for an object that
        # a previous fetch has carried elsewhere instead of planning against a ghost.
        pivot = node.scene.objects[object_name].pivot_xy_world
        offset = math.hypot(state.pose.position.x - pivot[0], state.pose.position.y - pivot[1])
        if offset > 0.01 or state.coupling != "free":
            raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                                f"{object_name!r} is not on its pivot in the scene ({offset:.3f} m "
                                f"away, {state.coupling}): it was moved by an earlier fetch; "
                                "reset the simulator (service /wam_sim/reset) first")
        return float(state.theta_rad)

    # -- the sequence
    async def fetch(self, object_name: str, destination: str, method: str, plan_only: bool,
                    seed: int) -> None:
        E = ExecuteTrajectory.Goal
        self.plan_only = plan_only
        if not plan_only:  # right after start-up the simulator may not be discovered yet
            for _ in range(int(STATE_WAIT_S / 0.1)):
                if self.node._joint_state is not None and object_name in self.node._objects:
                    break
                await self.node._calls.sleep(0.1)
        theta_i = self.current_state(object_name)
        r = self.result
        r.theta_initial_rad = r.theta_target_rad = theta_i
        theta_grasp, goals, sel = theta_i, [], None
        if method == "pregrasp":
            self.feedback("selection", "selecting the transition orientation")
            sel = await self.plan("selection", SelectTransition.Goal(
                object_name=object_name, theta_initial_rad=theta_i, method="pregrasp",
                seed=seed, destination=destination), lambda fb: fb.status)
            self.timing("selection", sel.planning_time_s)
            self.publish("selection", 0, theta=sel.theta_target_rad,
                         planning_s=sel.planning_time_s)
            goals = list(sel.target_configurations)
            if abs(_wrap(sel.theta_target_rad - theta_i)) > 1e-6:
                goals, theta_grasp = await self._rotate(object_name, theta_i, sel, seed)
        self.feedback("reach", "planning the reach")

        async def reach_to(goal_configurations: list) -> Any:
            return await self.plan("reach", PlanReach.Goal(
                start=self.start_state(), goal_configurations=goal_configurations,
                object_name=object_name, object_theta_rad=theta_grasp,
                time_limit_s=(min(self.plan_timeout, TARGET_REACH_TIME_LIMIT_S)
                              if goal_configurations else self.plan_timeout),
                seed=seed), lambda fb: fb.status)

        try:
            reach = await reach_to(goals)
        except PlanningError as err:
            # As pipeline.plan_fetch: retry with the whole grasp region at theta (no goal
            # configurations = the direct method's region goals).
            if err.code not in REACH_RETRY_CODES or not goals:
                raise
            self.feedback("reach", f"no path to q_t ({err.code.name}); trying the whole "
                                   "grasp region")
            reach = await reach_to([])
        t_exec = await self.execute("reach", reach.trajectory, "open", object_name,
                                    E.COUPLING_FREE)
        self.timing("reach", reach.planning_time_s, t_exec)
        self.publish("reach", 0, trajectory=reach.trajectory, theta=theta_grasp,
                     planning_s=reach.planning_time_s, execution_s=t_exec)
        self.feedback("grasp", "closing the hand")
        await self.execute("grasp", None, "closed", object_name, E.COUPLING_FIXTURED)
        self.timing("grasp", 0.0)
        self.feedback("transport", "planning the upright transport")
        transport = await self.plan("transport", PlanTransport.Goal(
            start=self.start_state(), object_name=object_name, object_theta_rad=theta_grasp,
            destination=destination, time_limit_s=self.plan_timeout, seed=seed),
            lambda fb: fb.status)
        t_exec = await self.execute("transport", transport.trajectory, "", object_name,
                                    E.COUPLING_KEEP)
        self.timing("transport", transport.planning_time_s, t_exec)
        r.transport_path_cost = float(transport.path_cost)
        self.publish("transport", 0, trajectory=transport.trajectory, theta=theta_grasp,
                     planning_s=transport.planning_time_s, execution_s=t_exec)
        self.feedback("release", "opening the hand")
        await self.execute("release", None, "open", object_name, E.COUPLING_FREE)
        self.timing("release", 0.0)
        self.feedback("release", "done", 1.0)

    async def _rotate(self, object_name: str, theta_i: float, sel: Any,
                      seed: int) -> tuple[list, float]:
        """Plan and execute the pre-grasp rotation; on a rotation failure fall back to the
        selection's configurations at theta_i (the paper's direct-grasp fallback)."""
        E = ExecuteTrajectory.Goal
        r = self.result
        self.feedback("rotation", "planning the pre-grasp rotation")
        try:
            rot = await self.plan("rotation", PlanRotation.Goal(
                object_name=object_name, theta_initial_rad=theta_i,
                theta_target_rad=sel.theta_target_rad, start=self.start_state(), seed=seed,
                time_limit_s=self.plan_timeout), lambda fb: fb.status)
        except PlanningError as err:
            if err.code in (ErrorCode.TIMEOUT, ErrorCode.NODE_UNAVAILABLE):
                raise
            self.node.get_logger().info(f"rotation failed ({err}); falling back to a direct "
                                        "grasp at theta_i")
            self.publish("rotation", int(err.code), str(err))
            r.rotation_fell_back = True
            fallback = _direct_configurations(sel, theta_i)
            if not fallback:
                raise PlanningError("rotation", err.code,
                                    f"{err.reason}; and no configuration grasps the object at "
                                    "theta_i for the direct fallback") from None
            return fallback, theta_i
        t_a = await self.execute("approach", rot.approach, "cage", object_name, E.COUPLING_FREE)
        self.publish("approach", 0, trajectory=rot.approach, theta=theta_i, execution_s=t_a)
        t_r = await self.execute("rotation", rot.rotation, "cage", object_name, E.COUPLING_CAGED)
        self.timing("rotation", rot.planning_time_s, t_a + t_r)
        self.publish("rotation", 0, trajectory=rot.rotation, thetas=rot.object_theta_rad,
                     theta=sel.theta_target_rad, planning_s=rot.planning_time_s,
                     execution_s=t_r)
        r.rotation_used = True
        r.theta_target_rad = sel.theta_target_rad
        return list(sel.target_configurations), sel.theta_target_rad


def _direct_configurations(sel: Any, theta_i: float) -> list:
    """q_t(theta_i): the presented orientation's configurations at or below its percentile
    cost, from the selection result (the paper reuses the pre-planning samples)."""
    for c in sel.candidates:
        if abs(_wrap(c.theta_rad - theta_i)) < 1e-9 and c.num_configurations > 0:
            costs = np.asarray(c.costs_per_newton)
            keep = costs <= c.percentile_cost_per_newton
            return [cfg for cfg, k in zip(c.configurations, keep) if k]
    return []


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def main(args: list[str] | None = None) -> int:
    return run_node(OrchestratorNode, args)


if __name__ == "__main__":
    sys.exit(main())
