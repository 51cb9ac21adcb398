"""The planner nodes' message conversions refuse joint lists with no one value per joint
(issue 14: a repeated ``wam_j1`` was accepted, the last value winning)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sensor_msgs.msg")

from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from pregrasp_planner.errors import ErrorCode, PlanningError  # noqa: E402
from pregrasp_planner.nodes.conversions import (check_joint_state, joint_state_to_q,  # noqa: E402
                                                trajectory_positions)

ARM = [f"wam_j{i}" for i in range(1, 8)]


def test_joint_state_to_q_reorders_and_ignores_extra_joints() -> None:
    msg = JointState(name=list(reversed(ARM)) + ["bh_j11"], position=[7., 6., 5., 4., 3., 2., 1., 9.])
    np.testing.assert_array_equal(joint_state_to_q(msg, ARM, "reach"), np.arange(1.0, 8.0))


@pytest.mark.parametrize("names,positions,text", [
    (ARM + ["wam_j1"], [0.0] * 8, "names joints ['wam_j1'] more than once"),
    (ARM, [0.0] * 3, "7 names but 3 positions"),
])
def test_malformed_joint_state_is_invalid_joints(names: list[str], positions: list[float],
                                                 text: str) -> None:
    msg = JointState(name=names, position=positions)
    for check in (lambda: check_joint_state(msg, "reach"),
                  lambda: joint_state_to_q(msg, ARM, "reach")):
        with pytest.raises(PlanningError) as err:
            check()
        assert err.value.code == ErrorCode.INVALID_JOINTS and text in str(err.value)


def test_trajectory_with_a_repeated_joint_is_invalid_joints() -> None:
    names = ARM[:6] + ["wam_j1"]
    msg = JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(positions=[0.0] * 7)])
    with pytest.raises(PlanningError) as err:
        trajectory_positions(msg, ARM, "transport")
    assert err.value.code == ErrorCode.INVALID_JOINTS
