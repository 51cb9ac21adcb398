"""Node `transport_planner`: action /plan_transport (pregrasp_msgs/action/PlanTransport), an
adapter over `pregrasp_planner.planners.transport.planner.plan_transport`, with the path cost of Section V-A.

    python -m pregrasp_planner.nodes.transport_planner --ros-args -p scene:=kettle_counter

Parameters ``transport.*``: every TransportConfig field (`node_params`;
``transport.tolerance_rad`` 0 = the object's own tolerance). A goal's non-zero
``time_limit_s`` / ``upright_tolerance_rad`` wins over the parameter.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from typing import Any, Callable, Mapping

from pregrasp_msgs.action import PlanTransport

from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.trajectory import evaluate_path
from pregrasp_planner.planners.transport.planner import plan_transport
from .conversions import joint_state_to_q, timed_trajectory
from .planner_server import PlannerServer, run_node


class TransportPlannerNode(PlannerServer):
    action_type = PlanTransport
    action_name = "/plan_transport"
    stage = "transport"

    def __init__(self) -> None:
        super().__init__("transport_planner")

    def make_feedback(self, fraction: float, status: str) -> Any:
        return PlanTransport.Feedback(elapsed_s=time.monotonic() - self._t0, status=status)

    def plan(self, goal: Any, result: Any, feedback: Callable[[float, str], None],
             should_stop: Callable[[], bool], configs: Mapping[str, Any]) -> None:
        self._t0 = time.monotonic()
        names = self.ctx.wam.arm_joint_names
        q_start = joint_state_to_q(goal.start, names, self.stage)
        tol = goal.upright_tolerance_rad
        if not math.isfinite(tol) or tol < 0.0:
            raise PlanningError(self.stage, ErrorCode.INVALID_GOAL,
                                f"upright_tolerance_rad must be finite and >= 0 (0 = the "
                                f"scene's), got {tol}")
        base = configs["transport"]
        config = replace(base, time_limit_s=goal.time_limit_s or base.time_limit_s,
                         tolerance_rad=tol or base.tolerance_rad)
        transport = plan_transport(self.ctx, q_start, goal.object_name, goal.object_theta_rad,
                                   goal.destination, config=config, seed=goal.seed,
                                   should_stop=should_stop, progress=feedback)
        result.trajectory, _ = timed_trajectory(transport.path, self.ctx.wam, names)
        evaluation = evaluate_path(transport.path, self.ctx.payload)
        result.path_cost = float(evaluation.cost)
        result.path_length_rad = float(evaluation.length_rad)
        result.min_payload_n = float(evaluation.min_payload_n)
        result.cost_along_path = [float(c) for c in evaluation.costs_along]
        result.planning_time_s = float(transport.planning_time_s)


def main(args: list[str] | None = None) -> int:
    return run_node(TransportPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
