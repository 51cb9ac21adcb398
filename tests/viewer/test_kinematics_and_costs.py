"""The view's robot poses and path colours against independent computations: pinocchio's
forward kinematics of the same URDF, and the payload metric (paper Eqs. 1-3) written out
here from pinocchio's Jacobian."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from matplotlib import colormaps
from scipy.spatial.transform import Rotation

from pregrasp_viewer.colormap import COLORMAP, COLORMAP_SPAN, cost_colors
from pregrasp_viewer.payload_path import path_costs
from pregrasp_viewer.robot_model import HAND_LINK, RobotModel
from wam_description.models import build_urdf, load_wam


def _base_pose() -> np.ndarray:
    """A herb_base away from the origin and turned, so no identity hides a frame error."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 35.0, degrees=True).as_matrix()
    T[:3, 3] = (0.4, -0.3, 0.05)
    return T


@pytest.fixture(scope="module")
def urdf() -> str:
    return build_urdf(_base_pose())


def _pin_q(model: pin.Model, robot: RobotModel, q_urdf: np.ndarray) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in zip(robot.joint_names, q_urdf):
        j = model.getJointId(name)
        q[model.joints[j].idx_q] = value
    return q


def _random_q(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([robot.urdf.joint_map[n].limit.lower for n in robot.joint_names])
    hi = np.array([robot.urdf.joint_map[n].limit.upper for n in robot.joint_names])
    return rng.uniform(lo, hi)


def test_every_link_pose_is_pinocchios_forward_kinematics(urdf: str) -> None:
    robot = RobotModel(urdf)
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = _random_q(robot, rng)
        poses = robot.link_poses(q)
        pin.framesForwardKinematics(model, data, _pin_q(model, robot, q))
        links = [f for f in model.frames if f.type == pin.FrameType.BODY]
        assert {f.name for f in links} <= set(poses)
        for frame in links:
            expected = data.oMf[model.getFrameId(frame.name)].homogeneous
            np.testing.assert_allclose(poses[frame.name], expected, atol=1e-9,
                                       err_msg=frame.name)


def test_a_path_of_the_grasp_point_is_its_forward_kinematics(urdf: str) -> None:
    robot = RobotModel(urdf)
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    arm = tuple(f"wam_j{i}" for i in range(1, 8))
    rng = np.random.default_rng(3)
    Q = np.stack([_random_q(robot, rng)[:7] for _ in range(4)])
    path = robot.link_path(HAND_LINK, arm, Q)
    for q, point in zip(Q, path):
        full = robot.configuration(dict(zip(arm, q)))
        pin.framesForwardKinematics(model, data, _pin_q(model, robot, full))
        np.testing.assert_allclose(point, data.oMf[model.getFrameId(HAND_LINK)].translation,
                                   atol=1e-9)


def test_path_costs_are_the_papers_payload_cost(urdf: str) -> None:
    """c(q) = 1 / min_j |tau_max_j / (J^T [0, 0, -1])_j| at the grasp point (Eqs. 1-3)."""
    robot = RobotModel(urdf)
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    tau_max = np.asarray(load_wam().tau_peak_nm, float)[:7]
    arm = tuple(f"wam_j{i}" for i in range(1, 8))
    rng = np.random.default_rng(11)
    Q = np.stack([_random_q(robot, rng)[:7] for _ in range(6)])
    expected = []
    for q in Q:
        pq = _pin_q(model, robot, robot.configuration(dict(zip(arm, q))))
        J = pin.computeFrameJacobian(model, data, pq, model.getFrameId(HAND_LINK),
                                     pin.LOCAL_WORLD_ALIGNED)[:3]
        cols = [model.joints[model.getJointId(n)].idx_v for n in arm]
        tau_hat = J[:, cols].T @ np.array([0.0, 0.0, -1.0])
        with np.errstate(divide="ignore"):
            expected.append(1.0 / np.min(np.abs(tau_max / tau_hat)))
    T_base = robot.link_poses(robot.configuration({}))["herb_base"]
    np.testing.assert_allclose(T_base, _base_pose(), atol=1e-12)
    np.testing.assert_allclose(path_costs(T_base, arm, Q), expected, rtol=1e-9)


def test_path_costs_need_every_arm_joint() -> None:
    with pytest.raises(ValueError, match="wam_j7"):
        path_costs(np.eye(4), tuple(f"wam_j{i}" for i in range(1, 7)), np.zeros((2, 6)))


def test_cost_colours_run_from_the_colormaps_low_end_to_its_high_end() -> None:
    costs = np.array([0.02, 0.01, 0.015, math.inf])
    rgb = cost_colors(costs)
    cmap = colormaps[COLORMAP]
    low = np.round(np.array(cmap(COLORMAP_SPAN[0])[:3]) * 255)
    high = np.round(np.array(cmap(COLORMAP_SPAN[1])[:3]) * 255)
    np.testing.assert_array_equal(rgb[1], low)
    np.testing.assert_array_equal(rgb[0], high)
    assert tuple(rgb[3]) == (220, 30, 30)       # no payload at all
    assert rgb.dtype == np.uint8 and rgb.shape == (4, 3)
