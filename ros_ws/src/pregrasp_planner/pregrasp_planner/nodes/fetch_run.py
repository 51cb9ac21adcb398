"""One FetchObject run of the orchestrator: the fetch's stages (`task.sequence.FetchStages`) as
calls of the planner actions, each stage executed on the simulator (/wam/execute_trajectory)
unless the goal is plan-only, with the run's feedback, stage results and timings.

The order of the stages and which failures fall back or are retried are not here: the run
hands itself to `task.sequence.run_fetch`, the same sequence the library's `plan_fetch` runs.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Protocol, Sequence

import numpy as np
from pregrasp_msgs.action import (ExecuteTrajectory, FetchObject, PlanReach, PlanRotation,
                                  PlanTransport, SelectTransition)
from pregrasp_msgs.msg import StageResult, StageTiming, TransitionCandidate
from pregrasp_runtime.goal_feedback import GoalFeedbackPublisher
from rclpy.clock import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from wam_description.models import Q_HOME_RAD
from wam_description.scene.geometry import wrap_angle

from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.task.sequence import FetchRequest, PlannedStage, run_fetch
from pregrasp_planner.task.start_check import check_start
from .async_calls import AsyncCalls, SafeActionClient
from .conversions import configurations_to_msgs, msgs_to_configurations, trajectory_positions
from .node_params import OrchestratorConfig

if TYPE_CHECKING:
    from rclpy.impl.rcutils_logger import RcutilsLogger
    from wam_description.scene import Scene

ARM_JOINTS = tuple(f"wam_j{i}" for i in range(1, 8))
# How long a fetch waits for a /joint_states newer than itself (the simulator publishes at
# 50 Hz): longer means the simulator is gone, reported within 2 s (issue 14).
STATE_WAIT_S = 2.0
#: Where each phase of a fetch starts on the feedback bar (0..1), in the order the fetch runs
#: them (task.sequence: the transport is planned from the reach's goal before the reach is
#: executed). The approach to the first caging grasp reports as part of the rotation; grasp and
#: release only execute.
PROGRESS = {("selection", "planning"): 0.0, ("rotation", "planning"): 0.1,
            ("rotation", "executing"): 0.2, ("reach", "planning"): 0.3,
            ("transport", "planning"): 0.4, ("reach", "executing"): 0.55,
            ("grasp", "executing"): 0.65, ("transport", "executing"): 0.7,
            ("release", "executing"): 0.95}


def stage_progress(stage: str, phase: str, fraction: float) -> float:
    """The bar (0..1) at ``fraction`` (clipped to 0..1) of ``stage``'s ``phase`` ('planning' or
    'executing'), from where PROGRESS starts it to where the next phase starts; a stage with
    no planning phase (grasp, release) reports at its execution's start."""
    key = (stage, phase)
    if key not in PROGRESS:
        key, fraction = (stage, "executing"), 0.0
    phases = list(PROGRESS)
    i = phases.index(key)
    end = PROGRESS[phases[i + 1]] if i + 1 < len(phases) else 1.0
    return PROGRESS[key] + min(max(fraction, 0.0), 1.0) * (end - PROGRESS[key])


STAGE_RESULTS_TOPIC = "/fetch_object/stage_results"
#: The grasp stage result's hand_preshape: not a preshape but the reach's grasp_hand (each
#: finger where it stopped on the object).
GRASP_HAND = "closed_on_object"


class FetchNode(Protocol):
    """What a run needs of the node it runs in (the orchestrator; a Protocol, so that this
    module does not import the node that imports it)."""

    scene: Scene
    calls: AsyncCalls
    actions: dict[str, tuple[SafeActionClient, str]]  # stage -> (client, action name)
    joint_state: JointState | None  # the last well-formed /joint_states
    joint_state_received_s: float   # time.monotonic() at its reception
    objects: dict[str, Any]         # object name -> its last pregrasp_msgs/ObjectState
    objects_received_s: float       # time.monotonic() at the last /objects
    feedback_pub: GoalFeedbackPublisher  # /fetch_object's feedback, also on a plain topic

    start_checker: CollisionChecker  # the scene's, hand open: the fetch's start check

    def get_logger(self) -> RcutilsLogger: ...
    def publish_recorded(self, topic: str, msg: Any) -> None: ...
    def count_publishers(self, topic_name: str) -> int: ...
    def get_clock(self) -> Clock: ...


class FetchRun:
    """One FetchObject run: the fetch's stages (task.sequence.FetchStages) as planner actions
    executed on the simulator, and their feedback, stage results and timings."""

    def __init__(self, node: FetchNode, gh: Any, result: FetchObject.Result) -> None:
        self.node, self.gh, self.result = node, gh, result
        self.stage = "goal"
        self.progress = 0.0  # the furthest feedback progress published (0..1)
        # The orchestrator sets these from the goal and its fetch.* parameters [s].
        self.plan_timeout = OrchestratorConfig.planning_timeout_s
        self.exec_timeout = OrchestratorConfig.execution_timeout_s
        self.target_reach_timeout = OrchestratorConfig.target_reach_time_limit_s
        self.plan_only = False
        self.object_name, self.destination, self.seed = gh.request.object_name, "", 0
        self.theta_i = 0.0  # presented orientation [rad], read from the simulator
        self.q_now = np.array(Q_HOME_RAD)  # until the simulator reports
        self.run_id = f"{time.strftime('%Y%m%dT%H%M%S')}_{gh.request.object_name}"
        self.goal_id_hex = bytes(gh.goal_id.uuid).hex()  # unique per goal, unlike run_id
        self.grasp_hand: JointState | None = None  # the executed reach's grasp_hand

    # -- helpers
    def canceled(self) -> bool:
        return self.gh.is_cancel_requested

    def feedback(self, stage: str, message: str, fraction: float = 0.0,
                 phase: str = "planning") -> None:
        """Publish feedback at ``fraction`` (0..1) of ``stage``'s ``phase`` on the bar
        (`stage_progress`): each stage's planning and execution have their own part of it, in
        the order the fetch runs them, so executing never reads as going back. The bar
        shows the furthest point reached: a re-planned stage (the reach retried to the
        whole grasp region) restarts its planner's progress, not the user's bar."""
        self.stage = stage
        self.progress = max(self.progress, stage_progress(stage, phase, fraction))
        self.node.feedback_pub.publish(
            self.gh, FetchObject.Feedback(stage=stage, progress=float(self.progress),
                                          message=message))

    def publish(self, stage: str, code: int, message: str = "", trajectory=None,
                thetas=(), theta: float = 0.0, planning_s: float = 0.0,
                execution_s: float = 0.0, hand_preshape: str = "", candidates=()) -> None:
        msg = StageResult(run_id=self.run_id, stage=stage, error_code=int(code),
                          error_message=message, theta_rad=float(theta),
                          object_theta_rad=[float(t) for t in thetas],
                          hand_preshape=hand_preshape, candidates=list(candidates),
                          planning_time_s=float(planning_s), execution_time_s=float(execution_s))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        if trajectory is not None:
            msg.trajectory = trajectory
        self.node.publish_recorded(STAGE_RESULTS_TOPIC, msg)

    def timing(self, stage: str, planning_s: float, execution_s: float = 0.0) -> None:
        self.result.timings.append(StageTiming(stage=stage, planning_time_s=float(planning_s),
                                               execution_time_s=float(execution_s)))

    def start_state(self, q: np.ndarray | None = None) -> JointState:
        """A planner's start: ``q`` (7,) [rad], by default where the arm is now."""
        q = self.q_now if q is None else q
        return JointState(name=list(ARM_JOINTS), position=[float(v) for v in q],
                          velocity=[0.0] * 7, effort=[0.0] * 7)

    async def plan(self, stage: str, goal: Any, status: Callable[[Any], str]) -> Any:
        client, name = self.node.actions[stage]

        def on_feedback(msg: Any) -> None:
            fb = msg.feedback
            self.feedback(self.stage, f"{stage}: {status(fb)}",
                          float(getattr(fb, "progress", 0.5)))

        res = await self.node.calls.run_action(client, name, goal, stage,
                                                self.plan_timeout + 10.0, self.canceled,
                                                on_feedback)
        if res.error_code != ErrorCode.SUCCESS:
            # The planner's message names its stage already ("reach: ..."): once is enough in
            # the fetch's error message (str(PlanningError) adds it).
            raise PlanningError(stage, ErrorCode(res.error_code),
                                res.error_message.removeprefix(f"{stage}: "))
        return res

    async def run_trajectory(self, stage: str, trajectory: JointTrajectory | None, hand: str,
                             object_name: str, coupling: int,
                             object_thetas: Sequence[float] = (),
                             hand_target: JointState | None = None) -> float:
        """Run one trajectory (or only a hand/coupling change) on the simulator; returns the
        execution's duration [s], measured from sending the goal to its result: the hand's
        motion as well as the arm's (the trajectory's own duration leaves a grasp's closing
        out). ``hand_target`` (every hand joint by name) instead of the preshape ``hand``.
        Plan-only runs just advance q_now and take 0 s."""
        duration = 0.0
        if trajectory is not None and trajectory.points:
            last = trajectory.points[-1].time_from_start
            duration = last.sec + last.nanosec * 1e-9
        if self.plan_only:
            if trajectory is not None and trajectory.points:
                self.q_now = trajectory_positions(trajectory, ARM_JOINTS, stage)[-1]
            return 0.0
        self.feedback("rotation" if stage == "approach" else stage,
                      f"executing {stage} ({duration:.1f} s)", 0.0, "executing")
        goal = ExecuteTrajectory.Goal(trajectory=trajectory or JointTrajectory(),
                                      hand_preshape=hand, object_name=object_name,
                                      coupling=coupling,
                                      object_theta_rad=[float(t) for t in object_thetas])
        if hand_target is not None:
            goal.hand_target = hand_target
        client, name = self.node.actions["execute"]
        sent_s = time.monotonic()
        res = await self.node.calls.run_action(client, name, goal, stage,
                                                min(self.exec_timeout, duration + 30.0),
                                                self.canceled)
        executed_s = time.monotonic() - sent_s
        if res.error_code != ErrorCode.SUCCESS:
            raise PlanningError(stage, ErrorCode(res.error_code),
                                f"execution failed: {res.error_message}")
        self.q_now = np.array([dict(zip(res.final_state.name, res.final_state.position))[n]
                               for n in ARM_JOINTS])
        return executed_s

    def current_state(self, object_name: str) -> float:
        """Read the arm configuration and the object's orientation from the simulator."""
        node = self.node
        js = node.joint_state
        if js is None:
            if not self.plan_only:
                raise PlanningError("goal", ErrorCode.NODE_UNAVAILABLE,
                                    "no /joint_states received: is wam_sim running?")
            self.q_now = np.array(Q_HOME_RAD)  # plan-only without a simulator
        else:
            by_name = dict(zip(js.name, js.position))
            self.q_now = np.array([by_name[n] for n in ARM_JOINTS])
        state = node.objects.get(object_name)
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

    # -- the sequence (task.sequence.run_fetch) over the planner actions
    async def fetch(self, object_name: str, destination: str, method: str, plan_only: bool,
                    seed: int) -> None:
        self.object_name, self.destination, self.seed = object_name, destination, seed
        self.plan_only = plan_only
        # Plan from a state received after this call began (so after the recording started):
        # the run's file then holds the configuration its plan starts from; the orchestrator
        # subscribes to /joint_states only for a fetch, and right after start-up the simulator
        # may not be discovered yet either. A plan-only fetch without a simulator plans from
        # home at once.
        if not plan_only or self.node.count_publishers("/joint_states") > 0:
            called_s = time.monotonic()
            while time.monotonic() < called_s + STATE_WAIT_S and not (
                    self.node.joint_state_received_s > called_s
                    and object_name in self.node.objects):
                await self.node.calls.sleep(0.02)
            if (not plan_only and self.node.joint_state is not None
                    and self.node.joint_state_received_s < called_s):
                raise PlanningError("goal", ErrorCode.NODE_UNAVAILABLE,
                                    f"no /joint_states for {STATE_WAIT_S:.0f} s (the last one is "
                                    f"{time.monotonic() - self.node.joint_state_received_s:.1f} s "
                                    "old): is wam_sim running?")
        self.theta_i = self.current_state(object_name)
        self.result.theta_initial_rad = self.result.theta_target_rad = self.theta_i
        outcome = await run_fetch(self, FetchRequest(method, self.theta_i, self.plan_timeout,
                                                     self.target_reach_timeout))
        self.result.reach_widened = outcome.reach_widened
        if (refusal := outcome.transport_refusal) is not None:
            self.result.transport_refusal = f"{refusal.code.name}: {refusal.reason}"
        if outcome.failure is not None:
            raise outcome.failure

    async def check_start(self) -> None:
        """Refuse an arm start no fetch can begin from (task.start_check) before any planner
        is asked, with the object where the simulator has it."""
        checker, obj = self.node.start_checker, self.node.scene.objects[self.object_name]
        checker.set_object_pose(self.object_name, obj.T_world_object(self.theta_i))
        try:
            check_start(checker, self.q_now)
        finally:
            checker.set_object_pose(self.object_name, obj.T_world_object_initial)

    async def select(self) -> _ActionSelection:
        self.feedback("selection", "selecting the transition orientation")
        sel = await self.plan("selection", SelectTransition.Goal(
            object_name=self.object_name, theta_initial_rad=self.theta_i, method="pregrasp",
            seed=self.seed, destination=self.destination), lambda fb: fb.status)
        self.timing("selection", sel.planning_time_s)
        self.publish("selection", 0, theta=sel.theta_target_rad, planning_s=sel.planning_time_s,
                     candidates=[_without_configurations(c) for c in sel.candidates])
        return _ActionSelection.from_result(sel)

    async def plan_rotation(self, theta_initial_rad: float, theta_target_rad: float,
                            approach_time_limit_s: float) -> tuple[Any, float]:
        self.feedback("rotation", "planning the pre-grasp rotation")
        rot = await self.plan("rotation", PlanRotation.Goal(
            object_name=self.object_name, theta_initial_rad=theta_initial_rad,
            theta_target_rad=theta_target_rad, start=self.start_state(), seed=self.seed,
            time_limit_s=approach_time_limit_s), lambda fb: fb.status)
        return rot, theta_target_rad

    async def rotation_fell_back(self, failure: PlanningError) -> None:
        self.node.get_logger().info(f"rotation failed ({failure}); falling back to a direct "
                                    "grasp at theta_i")
        self.publish("rotation", int(failure.code), str(failure))
        self.result.rotation_fell_back = True

    async def plan_reach(self, goals: np.ndarray | None, object_theta_rad: float,
                         time_limit_s: float, retry_of: PlanningError | None = None,
                         avoid: tuple[Any, float] | None = None) -> tuple[Any, float]:
        if retry_of is None:
            self.feedback("reach", "planning the reach")
        elif avoid is not None:
            self.node.get_logger().info(f"the transport refused the reach's grasp ({retry_of});"
                                        " re-planning the reach without it")
            self.feedback("reach", f"the transport refused that grasp ({retry_of.code.name}); "
                                   "planning the reach to another")
        else:
            self.feedback("reach", f"no path to q_t ({retry_of.code.name}); trying the whole "
                                   "grasp region")
        # No goal configurations = the grasp region (the direct method's goals).
        reach = await self.plan("reach", PlanReach.Goal(
            start=self.start_state(),
            goal_configurations=[] if goals is None else configurations_to_msgs(goals),
            object_name=self.object_name, object_theta_rad=object_theta_rad,
            time_limit_s=time_limit_s, seed=self.seed,
            avoid_grasps_of=[] if avoid is None else [avoid[0].reached]),
            lambda fb: fb.status)
        return reach, object_theta_rad

    async def plan_transport(self, object_theta_rad: float,
                             reach: tuple[Any, float]) -> tuple[Any, float]:
        self.feedback("transport", "planning the upright transport from the reach's goal")
        q_grasp = trajectory_positions(reach[0].trajectory, ARM_JOINTS, "reach")[-1]
        transport = await self.plan("transport", PlanTransport.Goal(
            start=self.start_state(q_grasp), object_name=self.object_name,
            object_theta_rad=object_theta_rad, destination=self.destination,
            time_limit_s=self.plan_timeout, seed=self.seed), lambda fb: fb.status)
        return transport, object_theta_rad

    async def execute(self, stage: PlannedStage, plan: tuple[Any, float]) -> None:
        """Execute a planned stage on the simulator and publish what was done."""
        E, name = ExecuteTrajectory.Goal, self.object_name
        res, theta = plan
        if stage == "rotation":
            if not (res.hand_preshape and res.approach_hand_preshape):
                # an empty preshape would keep the hand as it is
                raise PlanningError("rotation", ErrorCode.INTERNAL_ERROR,
                                    "the rotation planner's result names no hand_preshape or "
                                    "approach_hand_preshape")
            # In with the hand half closed; the rotation's goal closes it to the cage first.
            t_a = await self.run_trajectory("approach", res.approach,
                                            res.approach_hand_preshape, name, E.COUPLING_FREE)
            self.publish("approach", 0, trajectory=res.approach, theta=self.theta_i,
                         execution_s=t_a, hand_preshape=res.approach_hand_preshape)
            # The object follows the planned yaw (the plan moves hand and object together).
            t_r = await self.run_trajectory("rotation", res.rotation, res.hand_preshape, name,
                                            E.COUPLING_CAGED, res.object_theta_rad)
            self.timing("rotation", res.planning_time_s, t_a + t_r)
            self.publish("rotation", 0, trajectory=res.rotation, thetas=res.object_theta_rad,
                         theta=theta, planning_s=res.planning_time_s, execution_s=t_r,
                         hand_preshape=res.hand_preshape)
            self.result.rotation_used = True
            self.result.theta_target_rad = theta
            return
        hand, coupling = ("open", E.COUPLING_FREE) if stage == "reach" else ("", E.COUPLING_KEEP)
        if stage == "reach":
            if len(res.grasp_hand.name) == 0:
                raise PlanningError("reach", ErrorCode.INTERNAL_ERROR,
                                    "the reach planner's result has no grasp_hand: the grasp "
                                    "would not know where the fingers stop")
            self.grasp_hand = res.grasp_hand
        t_exec = await self.run_trajectory(stage, res.trajectory, hand, name, coupling)
        self.timing(stage, res.planning_time_s, t_exec)
        if stage == "transport":
            self.result.transport_path_cost = float(res.path_cost)
        self.publish(stage, 0, trajectory=res.trajectory, theta=theta,
                     planning_s=res.planning_time_s, execution_s=t_exec)

    async def object_theta_now(self, planned_theta_rad: float) -> float:
        """The object's yaw [rad] from the first /objects after this call (continuous with
        the plan's); the plan's own in a plan-only run."""
        if self.plan_only:
            return planned_theta_rad
        asked_s = time.monotonic()
        while time.monotonic() < asked_s + STATE_WAIT_S:
            state = self.node.objects.get(self.object_name)
            if self.node.objects_received_s > asked_s and state is not None:
                return planned_theta_rad + float(wrap_angle(state.theta_rad - planned_theta_rad))
            await self.node.calls.sleep(0.02)
        raise PlanningError("rotation", ErrorCode.NODE_UNAVAILABLE,
                            f"no /objects for {STATE_WAIT_S:.0f} s after the rotation: is wam_sim "
                            "running?")

    async def grasp(self) -> None:
        """Close the hand to where the reach planner found the fingers stop on the object
        (its grasp_hand), then hold the object."""
        self.feedback("grasp", "closing the hand")
        if self.grasp_hand is None:
            raise PlanningError("grasp", ErrorCode.INTERNAL_ERROR,
                                "no reach has been executed: nothing to close the hand on")
        t = await self.run_trajectory("grasp", None, "", self.object_name,
                                      ExecuteTrajectory.Goal.COUPLING_FIXTURED,
                                      hand_target=self.grasp_hand)
        self.timing("grasp", 0.0, t)
        self.publish("grasp", 0, theta=self.result.theta_target_rad, execution_s=t,
                     hand_preshape=GRASP_HAND)

    async def release(self) -> None:
        self.feedback("release", "opening the hand")
        t = await self.run_trajectory("release", None, "open", self.object_name,
                                      ExecuteTrajectory.Goal.COUPLING_FREE)
        self.timing("release", 0.0, t)
        self.publish("release", 0, execution_s=t, hand_preshape="open")
        self.feedback("release", "done", 1.0, "executing")


@dataclass(frozen=True)
class _Samples:
    """One TransitionCandidate as the fallback reads it (task.rules.OrientationSamples)."""

    theta_rad: float
    configurations: np.ndarray  # (n, 7) [rad]
    costs: np.ndarray  # (n,) [1/N]
    percentile_cost: float  # [1/N]


@dataclass(frozen=True)
class _ActionSelection:
    """A SelectTransition result as the sequence reads it (task.sequence.Selection)."""

    theta_target_rad: float
    target_configurations: np.ndarray  # (m, 7) [rad]
    candidates: tuple[_Samples, ...]

    @classmethod
    def from_result(cls, res: SelectTransition.Result) -> _ActionSelection:
        return cls(res.theta_target_rad,
                   msgs_to_configurations(res.target_configurations, 7, "selection"),
                   tuple(_Samples(c.theta_rad,
                                  msgs_to_configurations(c.configurations, 7, "selection"),
                                  np.asarray(c.costs_per_newton, dtype=float),
                                  c.percentile_cost_per_newton) for c in res.candidates))


def _without_configurations(candidate: TransitionCandidate) -> TransitionCandidate:
    """A selection candidate for the recording: theta, N, percentile cost, s(theta) and why it
    is infeasible; not its configurations (up to hundreds per theta, in the action result)."""
    return TransitionCandidate(
        theta_rad=candidate.theta_rad, num_configurations=candidate.num_configurations,
        percentile_cost_per_newton=candidate.percentile_cost_per_newton, score=candidate.score,
        infeasible_reason=candidate.infeasible_reason,
        dropped_for_carry=candidate.dropped_for_carry)
