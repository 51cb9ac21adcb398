"""Which configs each node exposes as ROS parameters (`config_params.ConfigGroup`), and the
orchestrator's own settings (`OrchestratorConfig`).

Parameter names are ``<stage>.<field>``:

    transition_selector  selection.*                          SelectionConfig
    rotation_planner     rotation.*, rotation.caging.*        RotationConfig, CagingConfig
                         approach.*                           ReachConfig of the approach
    reach_planner        reach.*                              ReachConfig
    transport_planner    transport.*                          TransportConfig
    orchestrator         fetch.*                              OrchestratorConfig

A setting a goal also carries keeps the goal's rule: a non-zero goal value wins, 0 means "the
node's parameter" (until now: the dataclass default). The orchestrator sends its planning
timeout as ``time_limit_s`` in every rotation, reach and transport goal, so in a fetch those
stages' ``*.time_limit_s`` parameters are not used: ``fetch.planning_timeout_s`` (or the goal's
``planning_timeout_s``) is; it sends ``method: pregrasp`` to the selection. The ranges here are
the configs' own bounds, checked against the configs by tests/unit/pregrasp_planner/
test_config_params.py; limits that depend on another field are the config's to enforce.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from pregrasp_planner.config_checks import check_fields, in_range
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.reach.config import MAX_GOAL_CONFIGURATIONS, ReachConfig
from pregrasp_planner.planners.rotation.config import (LIMITS, MIN_SWEEP_STEP_DEG, CagingConfig,
                                                       RotationConfig)
from pregrasp_planner.planners.transport.config import TransportConfig
from pregrasp_planner.selection.transition import (MIN_IK_FREE_STEP_RAD, MIN_THETA_STEP_DEG,
                                                   SelectionConfig)
from pregrasp_planner.task.rules import TARGET_REACH_TIME_LIMIT_S
from .config_params import ConfigGroup

__all__ = ["NODE_PARAMS", "OrchestratorConfig", "check_planning_timeout"]


def check_planning_timeout(planning_timeout_s: float, stage: str) -> None:
    """Refuse a planning timeout [s] a stage would refuse: it goes to every rotation, reach
    and transport goal as time_limit_s, so the reach and transport configs judge it (a stage
    refusing it halfway through a fetch used to leave the arm at a grasp it could not carry
    away).

    Raises:
        PlanningError(stage, INVALID_GOAL): names that config and its message.
    """
    for config in (ReachConfig, TransportConfig):
        try:
            config(time_limit_s=planning_timeout_s)
        except PlanningError as err:
            raise PlanningError(stage, ErrorCode.INVALID_GOAL,
                                f"planning_timeout_s is passed to every planning stage as "
                                f"time_limit_s, and {err.stage}: {err.reason}") from None


@dataclass(frozen=True)
class OrchestratorConfig:
    """Settings of the orchestrator's fetches (parameters ``fetch.*``).

    Attributes:
        planning_timeout_s: time limit of each planning stage [s] when the goal's
            planning_timeout_s is 0 (sent as time_limit_s to every rotation, reach and
            transport goal, so the reach and transport configs judge it: in (0, 1e6]).
        execution_timeout_s: time limit of each executed trajectory [s] when the goal's
            execution_timeout_s is 0; in (0, 1e6].
        target_reach_time_limit_s: time limit of the first reach to the selected
            configurations q_t when it can still be retried to the whole grasp region [s]
            (capped by the planning timeout; the retry gets the whole planning timeout); in
            (0, 3600].
    """

    planning_timeout_s: float = 60.0
    execution_timeout_s: float = 120.0
    target_reach_time_limit_s: float = TARGET_REACH_TIME_LIMIT_S

    def __post_init__(self) -> None:
        check_planning_timeout(self.planning_timeout_s, "fetch")
        check_fields("fetch", self, [
            ("execution_timeout_s", in_range(self.execution_timeout_s, 0.0, 1e6, lo_open=True),
             "in (0, 1e6]"),
            ("target_reach_time_limit_s", in_range(self.target_reach_time_limit_s, 0.0, 3600.0,
                                                   lo_open=True), "in (0, 3600]")])


_REACH_RANGES = {
    "time_limit_s": (0.0, 1e6), "max_goals": (1, MAX_GOAL_CONFIGURATIONS),
    "region_goal_samples": (1, 100_000), "range_rad": (0.0, 100.0),
    "validity_resolution": (1e-5, 0.1), "verify_step_rad": (1e-4, 1.0),
    "limit_tolerance_rad": (0.0, 0.1), "ik_free_step_rad": (0.01, 1.0),
    "output_step_rad": (0.0, 10.0), "shoulder_crossing_samples": (0, 10_000)}

SELECTION = ConfigGroup("selection", SelectionConfig, ranges={
    "theta_step_deg": (MIN_THETA_STEP_DEG, 360.0), "grasps_per_region": (1, 1000),
    "percentile": (0.0, 100.0), "ik_free_step_rad": (MIN_IK_FREE_STEP_RAD, 1.0),
    "carry_travel_slack_rad": (0.0, math.inf)})
REACH = ConfigGroup("reach", ReachConfig, ranges=_REACH_RANGES)
# The approach's hand shape is the one the rotation chose (its result), not a setting.
APPROACH = ConfigGroup("approach", ReachConfig, ranges=_REACH_RANGES,
                       exclude=frozenset({"hand_preshape"}))
CAGING = ConfigGroup("caging", CagingConfig, ranges={
    "bar_step_m": (0.001, 0.1), "roll_step_deg": (1.0, 180.0), "hand_offset_m": (0.0, 0.02),
    "hand_tilt_deg": (0.0, 15.0), "sweep_step_deg": (MIN_SWEEP_STEP_DEG, 5.0),
    "sweep_limit_deg": (0.0, 90.0)})
ROTATION = ConfigGroup("rotation", RotationConfig, ranges=LIMITS, nested={"caging": CAGING})
TRANSPORT = ConfigGroup("transport", TransportConfig, none_as={"tolerance_rad": 0.0}, ranges={
    "time_limit_s": (0.0, 1e6), "tolerance_rad": (0.0, 0.5 * math.pi),
    "goal_samples": (1, 100_000), "max_goals": (1, 100_000), "ik_free_step_rad": (0.01, 1.0),
    "lift_height_m": (0.0, 0.5), "place_height_m": (0.0, 0.5), "lift_step_m": (1e-4, 0.05),
    "max_step_rad": (0.0, 0.5), "edge_check_rad": (1e-4, 0.5), "check_step_rad": (1e-4, 0.5),
    "margin": (0.0, 1.0), "shortcut_iterations": (0, 100_000), "task_space_bias": (0.0, 1.0),
    "carry_clearance_m": (0.0, 1.0), "carry_height_m": (0.0, 1.0),
    "carry_margin_m": (0.0, 1.0), "max_attempts": (1, 100_000)})
FETCH = ConfigGroup("fetch", OrchestratorConfig, ranges={
    "planning_timeout_s": (0.0, 1e6), "execution_timeout_s": (0.0, 1e6),
    "target_reach_time_limit_s": (0.0, 3600.0)})

#: node name -> its parameter groups.
NODE_PARAMS: Mapping[str, tuple[ConfigGroup, ...]] = MappingProxyType({
    "transition_selector": (SELECTION,), "rotation_planner": (ROTATION, APPROACH),
    "reach_planner": (REACH,), "transport_planner": (TRANSPORT,), "orchestrator": (FETCH,)})
