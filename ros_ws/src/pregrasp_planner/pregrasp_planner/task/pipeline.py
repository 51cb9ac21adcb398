"""The whole fetch plan in one library call: the paper's method and its baseline.

`pregrasp` (Section IV): selection -> rotation to theta_t (skipped when theta_t = theta_i; on a
rotation failure, fall back to a direct grasp with q_t(theta_i) from the same selection, as in
Section V-A) -> reach to q_t -> transport.
`direct` (the paper's baseline): no pre-planning; reach to the whole grasp region at theta_i
with no cost filtering -> transport.

The orchestrator node runs the same stages one action at a time; this function is what the
benchmarks and experiments call.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np

from pregrasp_planner.config_checks import check_fields, in_range
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import REACH_RETRY_CODES, TARGET_REACH_TIME_LIMIT_S, ErrorCode, PlanningError
from pregrasp_planner.trajectory import PathEvaluation, evaluate_path
from pregrasp_planner.planners.reach.planner import ReachConfig, plan_reach
from pregrasp_planner.planners.rotation.planner import RotationConfig, plan_caging_rotation
from pregrasp_planner.selection.transition import SelectionConfig, SelectionResult, select_transition
from pregrasp_planner.planners.transport.planner import TransportConfig, plan_transport

Method = Literal["pregrasp", "direct"]


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of every stage (defaults: the paper's, Section V-A).

    ``target_reach_time_limit_s`` [s] caps the reach to the selected grasp configurations
    when a failure can still be retried to the whole grasp region (see
    ``errors.TARGET_REACH_TIME_LIMIT_S``); the retry has ``reach.time_limit_s``.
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
    """

    name: str
    path: np.ndarray
    planning_time_s: float
    object_thetas: np.ndarray = field(default_factory=lambda: np.zeros(0))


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

    def stage(self, name: str) -> StagePlan | None:
        return next((s for s in self.stages if s.name == name), None)

    def time_of(self, *names: str) -> float:
        """Planning time [s] spent in the named stages."""
        return float(sum(s.planning_time_s for s in self.stages if s.name in names))


def direct_configurations(selection: SelectionResult, theta_rad: float) -> np.ndarray:
    """q_t(theta): the selection's configurations at `theta_rad` with cost at or below that
    orientation's percentile (the paper's fallback reuses the pre-planning samples)."""
    for c in selection.candidates:
        if abs(_wrap(c.theta_rad - theta_rad)) < 1e-9:
            return c.configurations[c.costs <= c.percentile_cost]
    return np.zeros((0, 7))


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
    stages: list[StagePlan] = []
    state = dict(theta_t=theta_i, rotation_used=False, fell_back=False, rotation_failure=None,
                 selection=None, reach_widened=False)

    def report(stage: str):
        return None if progress is None else (lambda f, text: progress(stage, f, text))

    def finish(success: bool, failure: PlanningError | None = None, evaluation=None,
               T_grasp_object=None) -> FetchPlan:
        return FetchPlan(object_name, method, success, theta_i, state["theta_t"],
                         state["rotation_used"], state["fell_back"], tuple(stages),
                         time.perf_counter() - start, failure, state["rotation_failure"],
                         state["selection"], evaluation, T_grasp_object,
                         state["reach_widened"])

    try:
        goals = None
        if method == "pregrasp":
            selection = select_transition(ctx, object_name, theta_i, config.selection,
                                          destination=destination,
                                          progress=report("selection"), should_stop=should_stop)
            state["selection"] = selection
            stages.append(StagePlan("selection", np.zeros((0, 7)), selection.planning_time_s))
            goals = selection.target_configurations
            if abs(_wrap(selection.theta_target_rad - theta_i)) > 1e-9:
                try:
                    q, thetas = _rotate(ctx, object_name, theta_i, selection.theta_target_rad,
                                        q, config, seed, stages, report, should_stop)
                    state.update(theta_t=selection.theta_target_rad, rotation_used=True)
                except PlanningError as err:
                    if err.code == ErrorCode.CANCELED:
                        raise
                    state.update(fell_back=True, rotation_failure=err)
                    goals = direct_configurations(selection, theta_i)
                    if len(goals) == 0:
                        raise PlanningError("rotation", err.code,
                                            f"{err.reason}; no configuration grasps the object "
                                            "at theta_i for the direct fallback") from err
        first_reach = config.reach if goals is None else dataclasses.replace(
            config.reach, time_limit_s=min(config.reach.time_limit_s, config.target_reach_time_limit_s))
        try:
            reach = plan_reach(ctx, q, goals=goals, object_name=object_name,
                               object_theta_rad=state["theta_t"], to_grasp_region=goals is None,
                               config=first_reach, seed=seed, should_stop=should_stop,
                               progress=report("reach"))
        except PlanningError as err:
            # The few low-cost goals q_t (a grid of 3 grasps per region) can all sit in
            # hard-to-reach corners; rather than give up where a direct grasp would succeed,
            # retry with the direct method's goals at that orientation: IK over the whole
            # grasp region (our addition to the paper's procedure, so that pre-grasp planning
            # never does worse than the baseline for want of goals). The first try is short
            # (target_reach_time_limit_s); the retry has the reach's whole time limit.
            if err.code not in REACH_RETRY_CODES or goals is None:
                raise
            state["reach_widened"] = True
            reach = plan_reach(ctx, q, object_name=object_name, to_grasp_region=True,
                               object_theta_rad=state["theta_t"], config=config.reach,
                               seed=seed, should_stop=should_stop, progress=report("reach"))
        stages.append(StagePlan("reach", reach.path, reach.planning_time_s))
        transport = plan_transport(ctx, reach.q_goal, object_name, state["theta_t"],
                                   destination, config=config.transport, seed=seed,
                                   should_stop=should_stop, progress=report("transport"))
        stages.append(StagePlan("transport", transport.path, transport.planning_time_s))
        evaluation = evaluate_path(transport.path, ctx.payload)
        return finish(True, None, evaluation, transport.T_grasp_object)
    except PlanningError as err:
        return finish(False, err)


def _rotate(ctx: PlanningContext, object_name: str, theta_i: float, theta_t: float,
            q: np.ndarray, config: PipelineConfig, seed: int, stages: list,
            report: Callable, should_stop) -> tuple[np.ndarray, np.ndarray]:
    """Caging rotation plus the approach to its first grasp; appends both stages."""
    rotation = plan_caging_rotation(ctx, object_name, theta_i, theta_t, config=config.rotation,
                                    seed=seed, q_reference=q, should_stop=should_stop,
                                    progress=report("rotation"))
    # The hand takes its cage shape before it moves, so the approach ends in a caging grasp.
    approach = plan_reach(ctx, q, goals=rotation.path[:1], object_name=object_name,
                          object_theta_rad=theta_i,
                          config=dataclasses.replace(config.reach, hand_preshape="cage"),
                          seed=seed,
                          should_stop=should_stop, progress=report("approach"))
    stages.append(StagePlan("approach", approach.path, approach.planning_time_s))
    stages.append(StagePlan("rotation", rotation.path, rotation.planning_time_s,
                            rotation.object_thetas))
    return rotation.path[-1].copy(), rotation.object_thetas


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
