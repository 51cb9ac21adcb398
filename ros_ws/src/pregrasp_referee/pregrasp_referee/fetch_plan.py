"""The whole-plan check of a fetch: every validator of `path_validators` on the stages of a
planned fetch (the planner's FetchPlan, read by attribute only: this module imports nothing of
the planner, so the referee stays independent of what it judges)."""
from __future__ import annotations

from typing import Any

import numpy as np

from pregrasp_referee import path_validators as pv
from wam_description.models import WamModel
from wam_description.scene import Scene


def validate_fetch_plan(wam: WamModel, scene: Scene, plan: Any, *,
                        max_step_rad: float = 0.05 + 1e-9, junction_tol_rad: float = 1e-3,
                        start_tol_rad: float = 1e-6, collision_resolution_rad: float = 0.01
                        ) -> list[str]:
    """Violations (empty = valid) of a successful FetchPlan, each prefixed by its stage.

    The validators' whole-plan check for rotation, reach and transport, the same checks for the
    approach to the caging grasp (in the caging preshape the plan records, object standing at
    theta_i), and that the stages chain from home. Tolerances [rad]: max_step_rad between consecutive points (max-norm;
    the 1e-9 absorbs the resampler's rounding), junction_tol_rad where stages meet,
    start_tol_rad from home, collision_resolution_rad between collision samples of the approach.
    """
    obj = plan.object_name
    stage = {s.name: s for s in plan.stages}
    rotation = stage.get("rotation")
    transport = stage["transport"]
    out = pv.validate_plan(
        wam, scene, obj, destination=scene.default_task.destination,
        theta_i=plan.theta_initial_rad, theta_t=plan.theta_target_rad,
        rotation_path=None if rotation is None else rotation.path,
        rotation_thetas=None if rotation is None else rotation.object_thetas,
        rotation_preshape="cage" if rotation is None else rotation.hand_preshape,
        reach_path=stage["reach"].path, transport_path=transport.path,
        T_grasp_object=plan.T_grasp_object, max_step_rad=max_step_rad,
        junction_tol_rad=junction_tol_rad,
        # A stage plan that records its lift says how long it is; else the referee infers it.
        transport_lift_points=getattr(transport, "lift_points", None),
        # the fingers where the planner says they stopped on the object, if it says
        transport_hand=dict(getattr(transport, "hand_shape", {})) or "closed")
    first = plan.stages[1] if plan.stages[0].name == "selection" else plan.stages[0]
    approach = stage.get("approach")
    if approach is not None:
        msgs = (pv.check_collision_free(approach.path, wam, scene,
                                        preshape=approach.hand_preshape,
                                        object_name=obj, object_thetas=plan.theta_initial_rad,
                                        resolution_rad=collision_resolution_rad)
                + pv.check_limits(approach.path, wam)
                + pv.check_continuity(approach.path, max_step_rad, wam.arm_joint_names))
        out += [f"approach: {m}" for m in msgs]
        gap = float(np.max(np.abs(approach.path[-1] - rotation.path[0])))
        if gap > junction_tol_rad:
            out.append(f"approach -> rotation: rotation starts {gap:.4f} rad away")
    gap = float(np.max(np.abs(first.path[0] - np.asarray(wam.q_home))))
    if gap > start_tol_rad:
        out.append(f"start: the plan starts {gap:.4f} rad (max-norm) away from home")
    return out
