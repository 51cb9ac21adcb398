"""The payload cost c(q) = 1/p(q) [1/N] of a path's arm configurations (paper Eqs. 1-3).

Computed with the planner's own `PayloadModel` (the metric the transport planner minimises),
for the WAM placed where the URDF of /robot_description puts `herb_base`, so the world's
vertical (the load direction) is the drawn one. The recording holds the transport's
configurations but not their costs, hence the recomputation.
"""
from __future__ import annotations

import numpy as np
from pregrasp_planner.kinematics.payload import PayloadConfig, PayloadModel
from wam_description.models import load_wam

__all__ = ["ARM_JOINTS", "BASE_LINK", "path_costs"]

#: The arm joints c(q) depends on, in the payload model's order.
ARM_JOINTS = tuple(f"wam_j{i}" for i in range(1, 8))
#: The link `load_wam` places at its base pose.
BASE_LINK = "herb_base"


def path_costs(T_world_base: np.ndarray, joint_names: tuple[str, ...],
               Q: np.ndarray) -> np.ndarray:
    """(K,) c(q_k) [1/N] for the K rows of `Q` (columns named by `joint_names`, which must
    include wam_j1..wam_j7), with the paper's default metric (PayloadConfig()).

    Args:
        T_world_base: 4x4 pose of herb_base in the world [m].
    """
    missing = [j for j in ARM_JOINTS if j not in joint_names]
    if missing:
        raise ValueError(f"the path has no column for {missing}")
    cols = [joint_names.index(j) for j in ARM_JOINTS]
    model = PayloadModel(load_wam(np.asarray(T_world_base, float)), PayloadConfig())
    Q = np.asarray(Q, dtype=float).reshape(-1, len(joint_names))
    return np.asarray(model.costs(Q[:, cols]), dtype=float)
