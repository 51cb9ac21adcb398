"""Node `transition_selector`: action /select_transition (pregrasp_msgs/action/SelectTransition),
an adapter over `pregrasp_planner.selection.transition.select_transition`.

    python -m pregrasp_planner.nodes.transition_selector --ros-args -p scene:=kettle_counter

Parameters ``selection.*``: every SelectionConfig field (`node_params`). A goal's non-zero
``theta_step_deg``, ``grasps_per_region``, ``percentile``, ``carry_travel_slack_rad`` and
non-empty ``method`` win over the parameters.
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace
from typing import Any, Callable, Mapping

from pregrasp_msgs.action import SelectTransition
from pregrasp_msgs.msg import TransitionCandidate

from pregrasp_planner.selection.transition import select_transition, warm_selection_cache
from .conversions import configurations_to_msgs
from .planner_server import PlannerServer, run_node


class TransitionSelectorNode(PlannerServer):
    action_type = SelectTransition
    action_name = "/select_transition"
    stage = "selection"

    def __init__(self) -> None:
        super().__init__("transition_selector")

    def prepare(self) -> str:
        """The selection cache filled for the scene's default task, so that the first fetch's
        selection costs its own orientation only, like every later one."""
        task = self.ctx.scene.default_task
        warm_selection_cache(self.ctx, task.object, self.params.get("selection"),
                             task.destination)
        return f"{len(self.ctx.selection_cache)} entries cached"

    def make_feedback(self, fraction: float, status: str) -> Any:
        return SelectTransition.Feedback(progress=float(fraction), status=status)

    def plan(self, goal: Any, result: Any, feedback: Callable[[float, str], None],
             should_stop: Callable[[], bool], configs: Mapping[str, Any]) -> None:
        base = configs["selection"]
        config = replace(
            base, theta_step_deg=goal.theta_step_deg or base.theta_step_deg,
            grasps_per_region=goal.grasps_per_region or base.grasps_per_region,
            percentile=goal.percentile or base.percentile, method=goal.method or base.method,
            carry_travel_slack_rad=_slack(goal.carry_travel_slack_rad,
                                          base.carry_travel_slack_rad))
        selection = select_transition(self.ctx, goal.object_name, goal.theta_initial_rad,
                                      config, destination=goal.destination,
                                      progress=feedback, should_stop=should_stop)
        result.theta_target_rad = float(selection.theta_target_rad)
        result.target_configurations = configurations_to_msgs(selection.target_configurations)
        result.target_costs_per_newton = [float(c) for c in selection.target_costs]
        result.candidates = [_candidate_msg(c) for c in selection.candidates]
        result.planning_time_s = float(selection.planning_time_s)


def _slack(value: float, parameter: float) -> float:
    """Goal field -> SelectionConfig.carry_travel_slack_rad [rad]: 0 = the parameter's,
    negative = off (NaN passes through for the config to reject with its message)."""
    if value == 0.0:
        return parameter
    return math.inf if value < 0.0 else float(value)


def _candidate_msg(c: Any) -> TransitionCandidate:
    return TransitionCandidate(
        theta_rad=float(c.theta_rad), num_configurations=int(c.num_configurations),
        percentile_cost_per_newton=float(c.percentile_cost), score=float(c.score),
        configurations=configurations_to_msgs(c.configurations),
        costs_per_newton=[float(v) for v in c.costs], infeasible_reason=c.infeasible_reason,
        dropped_for_carry=int(c.dropped_for_carry))


def main(args: list[str] | None = None) -> int:
    return run_node(TransitionSelectorNode, args)


if __name__ == "__main__":
    sys.exit(main())
