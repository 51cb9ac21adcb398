"""The whole fetch plan in one library call: the paper's method and its baseline.

`pregrasp` (Section IV): selection -> rotation to theta_t (skipped when theta_t = theta_i; on a
rotation failure, fall back to a direct grasp with q_t(theta_i) from the same selection, as in
Section V-A, or to the whole grasp region when it has none) -> reach to q_t -> transport.
`direct` (the paper's baseline): no pre-planning; reach to the whole grasp region at theta_i
with no cost filtering -> transport.

The order of the stages and the fallback/retry rules are `task.sequence.run_fetch`, which the
orchestrator node runs too (over the planner actions); this module gives it stages that are
plain library calls. `plan_fetch` is what the benchmarks and experiments call.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from pregrasp_planner.config_checks import check_fields, in_range
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.reach.config import ReachConfig
from pregrasp_planner.planners.reach.planner import ReachResult, plan_reach
from pregrasp_planner.planners.rotation.config import RotationConfig
from pregrasp_planner.planners.rotation.planner import RotationResult, plan_caging_rotation
from pregrasp_planner.planners.transport.config import TransportConfig
from pregrasp_planner.planners.transport.planner import TransportResult, plan_transport
from pregrasp_planner.selection.transition import SelectionConfig, SelectionResult, select_transition
from pregrasp_planner.task.rules import TARGET_REACH_TIME_LIMIT_S
from pregrasp_planner.task.start_check import check_start
from pregrasp_planner.task.sequence import (FetchRequest, Method, PlannedStage, run_fetch,
                                            run_sync)
from pregrasp_planner.trajectory import PathEvaluation, evaluate_path


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of every stage (defaults: the paper's, Section V-A).

    ``target_reach_time_limit_s`` [s] caps the reach to the selected grasp configurations
    when a failure can still be retried to the whole grasp region (see
    ``task.rules.TARGET_REACH_TIME_LIMIT_S``); the retry has ``reach.time_limit_s``.
    """

    selection: SelectionConfig = field(default_factory=SelectionConfig)
    rotation: RotationConfig = field(default_factory=RotationConfig)
    reach: ReachConfig = field(default_factory=ReachConfig)
    transport: TransportConfig = field(default_factory=TransportConfig)
    target_reach_time_limit_s: float = TARGET_REACH_TIME_LIMIT_S

    def __post_init__(self) -> None:
        check_fields("pipeline", self, [
            ("target_reach_time_limit_s", in_range(self.target_reach_time_limit_s, 0.0, 3600.0,
                                                   lo_open=True), "in (0, 3600]")])


@dataclass(frozen=True, eq=False)
class StagePlan:
    """One planned stage.

    Attributes:
        name: selection | approach | rotation | reach | transport.
        path: (n, 7) joint path [rad] (empty for selection).
        planning_time_s: wall clock [s].
        object_thetas: (n,) object yaw along the path [rad] (rotation only).
        hand_preshape: the hand during the stage: the approach's (pre_cage, pre_spread_cage)
            for the approach, the caging preshape for the rotation (the hand closes to it
            where the approach ends);
            '' for the other stages, whose hand is 'open' for the reach and, for the
            transport, closed on the object as ``hand_shape`` says.
        hand_shape: the reach's grasp and the transport's hold: the eight hand joint angles
            [rad] with the fingers where they stopped on the object (empty for the others).
    """

    name: str
    path: np.ndarray
    planning_time_s: float
    object_thetas: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hand_preshape: str = ""
    hand_shape: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class FetchPlan:
    """Outcome of `plan_fetch`; `failure` is None exactly when `success`.

    Attributes:
        theta_initial_rad / theta_target_rad: presented and grasped orientation [rad].
        rotation_used: the object is pre-rotated; rotation_fell_back: rotation failed and the
            direct grasp at theta_i was used.
        stages: every stage that produced a plan, in execution order.
        selection: the transition selection (pregrasp only).
        transport_evaluation: path cost of the transport (Section V-A), when planned.
        rotation_failure: why the rotation failed when it fell back.
        T_grasp_object: pose of the held object in the grasp frame during transport.
        reach_widened: the reach to q_t failed and was retried to the whole grasp region.
        transport_refusal: why the transport refused the first reach's grasp, when the reach
            was re-planned without it (task.sequence).
    """

    object_name: str
    method: Method
    success: bool
    theta_initial_rad: float
    theta_target_rad: float
    rotation_used: bool
    rotation_fell_back: bool
    stages: tuple[StagePlan, ...]
    planning_time_s: float
    failure: PlanningError | None = None
    rotation_failure: PlanningError | None = None
    selection: SelectionResult | None = None
    transport_evaluation: PathEvaluation | None = None
    T_grasp_object: np.ndarray | None = None
    reach_widened: bool = False
    transport_refusal: PlanningError | None = None

    def stage(self, name: str) -> StagePlan | None:
        return next((s for s in self.stages if s.name == name), None)

    def time_of(self, *names: str) -> float:
        """Planning time [s] spent in the named stages."""
        return float(sum(s.planning_time_s for s in self.stages if s.name in names))


class _LibraryStages:
    """The fetch's stages as library calls: plan only, each stage starting where the previous
    one's plan ends. No method suspends, so `run_sync` drives the sequence to its end."""

    def __init__(self, ctx: PlanningContext, object_name: str, destination: str,
                 theta_initial_rad: float, q_start: np.ndarray, config: PipelineConfig, seed: int,
                 progress: Callable[[str, float, str], None] | None,
                 should_stop: Callable[[], bool] | None) -> None:
        self.ctx, self.object_name, self.destination = ctx, object_name, destination
        self.theta_initial_rad = theta_initial_rad
        self.q = q_start  # (7,) where the next stage starts [rad]
        self.config, self.seed = config, seed
        self._progress, self._should_stop = progress, should_stop
        self.plans: list[StagePlan] = []
        self.selection: SelectionResult | None = None
        self.evaluation: PathEvaluation | None = None
        self.T_grasp_object: np.ndarray | None = None

    def _report(self, stage: str) -> Callable[[float, str], None] | None:
        progress = self._progress
        return None if progress is None else (lambda f, text: progress(stage, f, text))

    async def check_start(self) -> None:
        """The arm's start with the hand open and the object standing at theta_i."""
        checker, obj = self.ctx.checker, self.ctx.object(self.object_name)
        checker.set_object_pose(self.object_name, obj.T_world_object(self.theta_initial_rad))
        try:
            check_start(checker, self.q)
        finally:  # the checker's world as the scene presents it (as the planners leave it)
            checker.set_object_pose(self.object_name, obj.T_world_object_initial)

    async def select(self) -> SelectionResult:
        selection = select_transition(self.ctx, self.object_name, self.theta_initial_rad,
                                      self.config.selection, destination=self.destination,
                                      progress=self._report("selection"),
                                      should_stop=self._should_stop)
        self.selection = selection
        self.plans.append(StagePlan("selection", np.zeros((0, 7)), selection.planning_time_s))
        return selection

    async def plan_rotation(self, theta_initial_rad: float, theta_target_rad: float,
                            approach_time_limit_s: float
                            ) -> tuple[ReachResult, RotationResult]:
        rotation = plan_caging_rotation(self.ctx, self.object_name, theta_initial_rad,
                                        theta_target_rad, config=self.config.rotation,
                                        seed=self.seed, q_reference=self.q,
                                        should_stop=self._should_stop,
                                        progress=self._report("rotation"))
        # The approach comes in with the hand half closed (rotation.approach_preshape: curled
        # fingers would have to pass through the handle, flat ones reach into the object's
        # body) and closes it to the cage at the first caging configuration, where the rotation
        # checked that shape and the fingers' sweep clear of everything.
        approach = plan_reach(self.ctx, self.q, goals=rotation.path[:1],
                              object_name=self.object_name, object_theta_rad=theta_initial_rad,
                              config=dataclasses.replace(
                                  self.config.reach, hand_preshape=rotation.approach_preshape,
                                  time_limit_s=approach_time_limit_s),
                              seed=self.seed, should_stop=self._should_stop,
                              progress=self._report("approach"))
        return approach, rotation

    async def rotation_fell_back(self, failure: PlanningError) -> None:
        """Nothing to undo: the failed rotation left no plan behind."""

    async def plan_reach(self, goals: np.ndarray | None, object_theta_rad: float,
                         time_limit_s: float, retry_of: PlanningError | None = None,
                         avoid: ReachResult | None = None) -> ReachResult:
        config = dataclasses.replace(self.config.reach, time_limit_s=time_limit_s)
        return plan_reach(self.ctx, self.q, goals=goals, object_name=self.object_name,
                          object_theta_rad=object_theta_rad, to_grasp_region=goals is None,
                          config=config, seed=self.seed,
                          avoid_grasps_of=None if avoid is None else avoid.q_goal[None],
                          should_stop=self._should_stop, progress=self._report("reach"))

    async def plan_transport(self, object_theta_rad: float,
                             reach: ReachResult) -> TransportResult:
        return plan_transport(self.ctx, reach.q_goal, self.object_name, object_theta_rad,
                              self.destination, config=self.config.transport, seed=self.seed,
                              should_stop=self._should_stop, progress=self._report("transport"))

    async def execute(self, stage: PlannedStage, plan: Any) -> None:
        """Record the plan and move the start of the next stage to its end."""
        if stage == "rotation":
            approach, rotation = plan
            hand = rotation.hand_preshape
            self.plans.append(StagePlan("approach", approach.path, approach.planning_time_s,
                                        hand_preshape=rotation.approach_preshape))
            self.plans.append(StagePlan("rotation", rotation.path, rotation.planning_time_s,
                                        rotation.object_thetas, hand))
            self.q = rotation.path[-1].copy()
        elif stage == "reach":
            closure = plan.grasp_closure
            self.plans.append(StagePlan("reach", plan.path, plan.planning_time_s,
                                        hand_shape=dict(closure.hand_shape) if closure else {}))
            self.q = plan.q_goal
        else:
            self.plans.append(StagePlan("transport", plan.path, plan.planning_time_s,
                                        hand_shape=plan.hand_shape))
            self.evaluation = evaluate_path(plan.path, self.ctx.payload)
            self.T_grasp_object = plan.T_grasp_object

    async def object_theta_now(self, planned_theta_rad: float) -> float:
        """Planning only: the object is where the rotation plan ends."""
        return planned_theta_rad

    async def grasp(self) -> None:
        """Planning only: closing the hand needs no plan."""

    async def release(self) -> None:
        """Planning only: opening the hand needs no plan."""


def plan_fetch(ctx: PlanningContext, object_name: str, destination: str = "", *,
               method: Method = "pregrasp", theta_initial_rad: float | None = None,
               q_start: np.ndarray | None = None, config: PipelineConfig | None = None,
               seed: int = 0, progress: Callable[[str, float, str], None] | None = None,
               should_stop: Callable[[], bool] | None = None) -> FetchPlan:
    """Plan a whole fetch of `object_name` to `destination` ('' = the scene's default).

    Args:
        theta_initial_rad: presented orientation [rad] (default: the scene's).
        q_start: (7,) arm configuration [rad] to start from (default: home).
        progress: called with (stage, fraction 0..1, text).
        should_stop: polled by every stage; True ends the plan with a CANCELED failure.
    Returns:
        A FetchPlan; failures are reported in it (stage and reason), not raised, except for
        invalid arguments (unknown object or destination, bad method), which raise.
    """
    if method not in ("pregrasp", "direct"):
        raise PlanningError("goal", ErrorCode.INVALID_GOAL,
                            f"method must be 'pregrasp' or 'direct', got {method!r}")
    obj = ctx.object(object_name, "goal")
    ctx.destination(destination, "goal")
    config = config or PipelineConfig()
    theta_i = obj.theta_initial_rad if theta_initial_rad is None else float(theta_initial_rad)
    q = np.array(ctx.wam.q_home if q_start is None else q_start, dtype=float)
    start = time.perf_counter()
    stages = _LibraryStages(ctx, object_name, destination, theta_i, q, config, seed, progress,
                            should_stop)
    outcome = run_sync(run_fetch(stages, FetchRequest(
        method, theta_i, config.reach.time_limit_s, config.target_reach_time_limit_s)))
    return FetchPlan(object_name, method, outcome.failure is None, theta_i,
                     outcome.theta_target_rad, outcome.rotation_used, outcome.rotation_fell_back,
                     tuple(stages.plans), time.perf_counter() - start, outcome.failure,
                     outcome.rotation_failure, stages.selection, stages.evaluation,
                     stages.T_grasp_object, outcome.reach_widened, outcome.transport_refusal)
