"""World pose of the grasp frame by forward kinematics: the one place the planners compute it.

The grasp frame (``bh_grasp``, :data:`wam_description.models.GRASP_FRAME`) is where the hand
holds or cages an object, so every planner asks for ``T_world_grasp(q)``: the caging-rotation
states, the transport goals and carry waypoints, the held object's pose in the hand. pinocchio
needs a ``Data`` to write into; each user keeps its own :class:`GraspFrameFK` (not thread-safe).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from wam_description.models import GRASP_FRAME

__all__ = ["GraspFrameFK"]


class GraspFrameFK:
    """Forward kinematics of the grasp frame of a 7-joint arm model, with a Data of its own.

    Args:
        model: the arm's pinocchio model (``WamModel.model``; not modified).
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.frame_id = model.getFrameId(GRASP_FRAME)

    def T_world_grasp(self, q: ArrayLike) -> NDArray[np.float64]:
        """4x4 world pose of the grasp frame at joints q (7,) [rad] (a new array; ``data`` is
        overwritten)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.frame_id].homogeneous
