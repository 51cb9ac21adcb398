"""Node `rotation_planner`: action /plan_rotation (pregrasp_msgs/action/PlanRotation): the
caging rotation (`pregrasp_planner.planners.rotation.planner.plan_caging_rotation`) plus the approach to its first
caging grasp (`pregrasp_planner.planners.reach.planner.plan_reach`), both time-parameterized.

    python -m pregrasp_planner.nodes.rotation_planner --ros-args -p scene:=kettle_counter

Parameters ``rotation.*`` (RotationConfig, its caging set ``rotation.caging.*``) and
``approach.*`` (the approach's ReachConfig, all but its hand shape, which the rotation
chooses); see `node_params`. A goal's non-zero ``max_expansions`` wins over
``rotation.max_expansions``, its non-zero ``time_limit_s`` over ``approach.time_limit_s``.
"""
from __future__ import annotations

import sys
from dataclasses import replace
from typing import Any, Callable, Mapping

from pregrasp_msgs.action import PlanRotation

from pregrasp_planner.planners.reach.planner import plan_reach
from pregrasp_planner.planners.rotation.planner import plan_caging_rotation, warm_rotation
from .conversions import joint_state_to_q, timed_trajectory, values_along
from .planner_server import PlannerServer, run_node


class RotationPlannerNode(PlannerServer):
    action_type = PlanRotation
    action_name = "/plan_rotation"
    stage = "rotation"

    def __init__(self) -> None:
        super().__init__("rotation_planner")
        self._expansions = 0

    def prepare(self) -> str:
        """The default task's caging sets and hand sweeps made before the first goal
        (`warm_rotation`: ~1-2 s the first rotation would otherwise spend)."""
        shapes = warm_rotation(self.ctx, self.ctx.scene.default_task.object,
                               self.params.get("rotation"))
        return f"caging sets loaded, {shapes} hand sweep shapes built"

    def make_feedback(self, fraction: float, status: str) -> Any:
        return PlanRotation.Feedback(expansions=self._expansions, status=status)

    def plan(self, goal: Any, result: Any, feedback: Callable[[float, str], None],
             should_stop: Callable[[], bool], configs: Mapping[str, Any]) -> None:
        names = self.ctx.wam.arm_joint_names
        q_start = joint_state_to_q(goal.start, names, self.stage)
        config = replace(configs["rotation"], max_expansions=goal.max_expansions
                         or configs["rotation"].max_expansions)
        rotation = plan_caging_rotation(self.ctx, goal.object_name, goal.theta_initial_rad,
                                        goal.theta_target_rad, config=config, seed=goal.seed,
                                        q_reference=q_start, should_stop=should_stop,
                                        progress=feedback)
        # The rotation starts near the current arm configuration (q_reference); the approach
        # reaches exactly its first caging configuration with the hand half closed (the
        # rotation checked that shape and its closing clear there), and the hand closes to the
        # caging preshape when the rotation is executed.
        path, thetas = rotation.path, rotation.object_thetas
        approach = plan_reach(self.ctx, q_start, goals=path[:1], object_name=goal.object_name,
                              object_theta_rad=goal.theta_initial_rad,
                              config=replace(configs["approach"],
                                             time_limit_s=goal.time_limit_s
                                             or configs["approach"].time_limit_s,
                                             hand_preshape=rotation.approach_preshape),
                              seed=goal.seed, should_stop=should_stop)
        result.hand_preshape = rotation.hand_preshape
        result.approach_hand_preshape = rotation.approach_preshape
        result.approach, _ = timed_trajectory(approach.path, self.ctx.wam, names)
        result.rotation, samples = timed_trajectory(path, self.ctx.wam, names)
        result.object_theta_rad = [float(t) for t in values_along(path, thetas, samples)]
        result.expansions = self._expansions = int(rotation.expansions)
        result.planning_time_s = float(rotation.planning_time_s + approach.planning_time_s)


def main(args: list[str] | None = None) -> int:
    return run_node(RotationPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
