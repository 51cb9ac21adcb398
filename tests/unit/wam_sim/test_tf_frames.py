"""Unit tests of wam_sim.tf_frames (the simulator's tf tree from its URDF): a small chain against
its pose worked out by hand, the WAM's URDF against pinocchio, the messages, the refusals.
No ROS graph; only the generated message modules."""
from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from wam_sim.tf_frames import RobotTf, SerializedTfMessage, parse_urdf_joints, quat_from_rpy

# base -(j1: revolute about z, at z = 1 m, yawed +90 deg)-> arm -(j2: prismatic along its z,
# at x = 1 m, rolled +90 deg)-> slider -(tool: fixed, 0.5 m along z)-> tool
CHAIN = """<robot name="chain">
  <link name="base"/><link name="arm"/><link name="slider"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 2"/></joint>
  <joint name="j2" type="prismatic"><parent link="arm"/><child link="slider"/>
    <origin xyz="1 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="tool" type="fixed"><parent link="slider"/><child link="tool"/>
    <origin xyz="0 0 0.5"/></joint>
</robot>"""


def matrix(xyz, quat) -> np.ndarray:
    x, y, z, w = quat
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = xyz
    return T


def world_poses(tf: RobotTf, positions) -> dict[str, np.ndarray]:
    """T_root_link of every link, chained from the module's per-joint transforms alone."""
    edges = {j.child: (j.parent, matrix(j.xyz, j.quat_xyzw)) for j in tf.fixed_joints}
    xyz, quat = tf.moving_transforms(np.asarray(positions, dtype=float))
    edges.update({j.child: (j.parent, matrix(p, q))
                  for j, p, q in zip(tf.moving_joints, xyz, quat)})
    out = {tf.root_frame: np.eye(4)}

    def resolve(link: str) -> np.ndarray:
        if link not in out:
            parent, T = edges[link]
            out[link] = resolve(parent) @ T
        return out[link]

    for link in tf.link_names:
        resolve(link)
    return out


def rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    R = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
         "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    return np.array(R, dtype=float)


@pytest.mark.parametrize("q1, q2", [(0.0, 0.0), (0.3, 0.25), (-2.0, -0.1)])
def test_a_chain_is_where_the_hand_worked_pose_puts_it(q1: float, q2: float) -> None:
    tf = RobotTf(CHAIN, ["j2", "j1"])   # the joint states' order, not the URDF's
    poses = world_poses(tf, [q2, q1])
    th = math.pi / 2 + q1
    # slider origin: (0, 0, 1) + Rz(th) ((1, 0, 0) + Rx(90 deg) (0, 0, q2)) = ... (1, -q2, 0)
    p_slider = np.array([math.cos(th) + q2 * math.sin(th), math.sin(th) - q2 * math.cos(th), 1])
    R_slider = rot("z", th) @ rot("x", math.pi / 2)
    np.testing.assert_allclose(poses["arm"][:3, :3], rot("z", th), atol=1e-12)
    np.testing.assert_allclose(poses["arm"][:3, 3], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(poses["slider"][:3, 3], p_slider, atol=1e-12)
    np.testing.assert_allclose(poses["slider"][:3, :3], R_slider, atol=1e-12)
    np.testing.assert_allclose(poses["tool"][:3, 3], p_slider + R_slider @ [0, 0, 0.5],
                               atol=1e-12)


def test_rpy_is_urdfs_fixed_axis_convention() -> None:
    rng = np.random.default_rng(4)
    for r, p, y in rng.uniform(-math.pi, math.pi, size=(20, 3)):
        R = matrix([0, 0, 0], quat_from_rpy(r, p, y))[:3, :3]
        np.testing.assert_allclose(R, rot("z", y) @ rot("y", p) @ rot("x", r), atol=1e-12)


def test_the_wams_urdf_matches_pinocchio_forward_kinematics() -> None:
    pin = pytest.importorskip("pinocchio")
    from wam_description.models import load_wam
    from wam_description.scene import load_scene

    wam = load_wam(load_scene("kettle_counter").robot_base_pose)   # a non-identity base pose
    names = list(wam.arm_joint_names) + list(wam.hand_joint_names)
    tf = RobotTf(wam.urdf, names)
    model = pin.buildModelFromXML(wam.urdf)
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(5):
        positions = rng.uniform(-3.0, 3.0, size=len(names))
        q = np.zeros(model.nq)
        for name, v in zip(names, positions):
            q[model.idx_qs[model.getJointId(name)]] = v
        pin.framesForwardKinematics(model, data, q)
        poses = world_poses(tf, positions)
        assert len(poses) == len(tf.link_names) == 1 + len(tf.fixed_joints) + 15
        for link, T in poses.items():
            np.testing.assert_allclose(T, data.oMf[model.getFrameId(link)].homogeneous,
                                       atol=1e-12, err_msg=link)


def test_messages_static_once_moving_and_objects_per_tick() -> None:
    tf = RobotTf(CHAIN, ["j1", "j2"], ["mug"])
    stamp = Time(sec=12, nanosec=345)
    static = tf.static_message(stamp)
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ("slider", "tool")]
    assert static.transforms[0].transform.translation.z == 0.5
    T_world_mug = np.eye(4)
    T_world_mug[:3, :3], T_world_mug[:3, 3] = rot("z", 0.5), [1.0, 2.0, 3.0]
    # The bytes rclpy would publish: decoded by rclpy itself, they are the message.
    msg = deserialize_message(tf.dynamic_cdr(stamp, np.array([0.0, 0.2]), {"mug": T_world_mug}),
                              TFMessage)
    assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [
        ("base", "arm"), ("arm", "slider"), ("base", "mug")]
    assert all(t.header.stamp == stamp for t in msg.transforms)
    r = msg.transforms[0].transform.rotation   # yaw +90 deg about z
    np.testing.assert_allclose([r.x, r.y, r.z, r.w], [0, 0, math.sqrt(0.5), math.sqrt(0.5)])
    slider = msg.transforms[1].transform.translation   # 0.2 m along z of the rolled frame
    np.testing.assert_allclose([slider.x, slider.y, slider.z], [1.0, -0.2, 0.0], atol=1e-15)
    mug = msg.transforms[2].transform
    assert (mug.translation.x, mug.translation.y, mug.translation.z) == (1.0, 2.0, 3.0)
    np.testing.assert_allclose(matrix([0, 0, 0], [mug.rotation.x, mug.rotation.y, mug.rotation.z,
                                                  mug.rotation.w])[:3, :3], rot("z", 0.5))
    later = Time(sec=13)
    again = deserialize_message(
        tf.dynamic_cdr(later, np.array([1.0, -0.5]), {"mug": T_world_mug}), TFMessage)
    assert all(t.header.stamp == later for t in again.transforms)
    assert math.isclose(again.transforms[1].transform.translation.y, 0.5)


def test_the_serialized_message_is_rclpys_serialization() -> None:
    frames = [("world", "a"), ("a", "long_child_name_for_alignment"), ("world", "b")]
    template = SerializedTfMessage(frames)
    rng = np.random.default_rng(2)
    values = rng.normal(size=(3, 7))
    expected = TFMessage(transforms=[TransformStamped(child_frame_id=c) for _, c in frames])
    for ts, (parent, _), v in zip(expected.transforms, frames, values.tolist()):
        ts.header.frame_id, ts.header.stamp = parent, Time(sec=1_700_000_000, nanosec=999)
        t, r = ts.transform.translation, ts.transform.rotation
        t.x, t.y, t.z, r.x, r.y, r.z, r.w = v
    data = template.serialize(1_700_000_000, 999, values)
    # Equal as messages and in length; byte for byte they may differ in the alignment padding,
    # which rclpy's serializer leaves uninitialised.
    assert len(data) == len(serialize_message(expected))
    assert deserialize_message(data, TFMessage) == expected


@pytest.mark.parametrize("change, error", [
    (lambda u: u, "moving URDF joints missing from the joint states: \\['j2'\\]"),
    (lambda u: u.replace('type="prismatic"', 'type="floating"'), "type 'floating'"),
    (lambda u: u.replace("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 1\"/><mimic joint=\"j1\"/>"),
     "mimic"),
    (lambda u: u.replace('<link name="tool"/>', '<link name="tool"/><link name="stray"/>'),
     "one root link"),
    (lambda u: u.replace('<origin xyz="1 0 0"', '<origin xyz="1 0"'), "3 finite numbers"),
])
def test_what_cannot_be_placed_is_refused(change, error) -> None:
    with pytest.raises(ValueError, match=error):
        RobotTf(change(CHAIN), ["j1"])


def test_an_object_named_as_a_link_is_refused() -> None:
    with pytest.raises(ValueError, match="objects named as robot links"):
        RobotTf(CHAIN, ["j1", "j2"], ["tool"])
    joints, root = parse_urdf_joints(CHAIN)
    assert root == "base" and [j.name for j in joints] == ["j1", "j2", "tool"]
    np.testing.assert_allclose(joints[0].axis, [0, 0, 1])   # normalized from (0, 0, 2)
