"""Node `reach_planner`: action /plan_reach (pregrasp_msgs/action/PlanReach), an adapter over
`pregrasp_planner.planners.reach.planner.plan_reach`; the path is time-parameterized for execution.

    python -m pregrasp_planner.nodes.reach_planner --ros-args -p scene:=kettle_counter

Parameters ``reach.*``: every ReachConfig field (`node_params`); a goal's non-zero
``time_limit_s`` wins over ``reach.time_limit_s``.
"""
from __future__ import annotations

import sys
import time
from dataclasses import replace
from typing import Any, Callable, Mapping

from pregrasp_msgs.action import PlanReach
from pregrasp_msgs.msg import JointConfiguration

from pregrasp_planner.planners.reach.planner import plan_reach
from .conversions import joint_state_to_q, msgs_to_configurations, timed_trajectory
from .planner_server import PlannerServer, run_node


class ReachPlannerNode(PlannerServer):
    action_type = PlanReach
    action_name = "/plan_reach"
    stage = "reach"

    def __init__(self) -> None:
        super().__init__("reach_planner")

    def make_feedback(self, fraction: float, status: str) -> Any:
        return PlanReach.Feedback(elapsed_s=time.monotonic() - self._t0, status=status)

    def plan(self, goal: Any, result: Any, feedback: Callable[[float, str], None],
             should_stop: Callable[[], bool], configs: Mapping[str, Any]) -> None:
        self._t0 = time.monotonic()
        names = self.ctx.wam.arm_joint_names
        q_start = joint_state_to_q(goal.start, names, self.stage)
        goals = msgs_to_configurations(goal.goal_configurations, len(names), self.stage)
        # A goal's non-zero time limit wins over the parameter (the orchestrator sends its own).
        config = replace(configs["reach"], time_limit_s=goal.time_limit_s
                         or configs["reach"].time_limit_s)
        avoid = msgs_to_configurations(goal.avoid_grasps_of, len(names), self.stage,
                                       "avoid_grasps_of")
        reach = plan_reach(self.ctx, q_start, goals=goals if len(goals) else None,
                           object_name=goal.object_name, object_theta_rad=goal.object_theta_rad,
                           to_grasp_region=not len(goals), config=config, seed=goal.seed,
                           avoid_grasps_of=avoid, should_stop=should_stop, progress=feedback)
        result.trajectory, _ = timed_trajectory(reach.path, self.ctx.wam, names)
        result.goal_index = int(reach.goal_index)
        result.reached = JointConfiguration(positions=[float(v) for v in reach.q_goal])
        result.planning_time_s = float(reach.planning_time_s)
        if reach.grasp_closure is not None:
            shape = reach.grasp_closure.hand_shape
            result.grasp_hand.name = list(shape)
            result.grasp_hand.position = [float(v) for v in shape.values()]
            result.grasp_hand.velocity = [0.0] * len(shape)
            result.grasp_hand.effort = [0.0] * len(shape)


def main(args: list[str] | None = None) -> int:
    return run_node(ReachPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
