"""What a viewer of a recording gets from its tf tree (issue 16, item 1), checked from the MCAP
file alone: every URDF link's world pose resolved from ``/tf_static`` + ``/tf`` equals the
forward kinematics of the recorded ``/robot_description`` (pinocchio, a model independent of
the simulator's tf code) at the recorded ``/joint_states`` of the same stamp; each object's
frame is where ``/objects`` puts it; the joint velocities describe the motion.

Frames: "world" is the URDF's root; T_a_b is frame b in frame a (4x4, m).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

POSITION_TOL_M = 1e-6
ROTATION_TOL_RAD = 1e-6
# tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy (the ros-jazzy-tf2-msgs build, as a
# robot_state_publisher's `ros2 topic info -v` shows it; rosbags' Jazzy type store computes
# the same): our tf2_msgs package must produce it, or Jazzy tools would not match our topics.
JAZZY_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
TOPICS = ["/robot_description", "/tf_static", "/tf", "/joint_states", "/objects"]


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def T_from(t: Any, r: Any) -> np.ndarray:
    """4x4 of a translation (x, y, z) [m] and a unit quaternion (x, y, z, w), as any reader's
    message objects with those fields."""
    x, y, z, w = r.x, r.y, r.z, r.w
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = t.x, t.y, t.z
    return T


def T_of(transform: Any) -> np.ndarray:
    """4x4 of a geometry_msgs/Transform."""
    return T_from(transform.translation, transform.rotation)


def resolve(frame: str, edges: dict[str, tuple[str, np.ndarray]], root: str) -> np.ndarray:
    """T_root_frame by chaining child -> (parent, T_parent_child) edges; KeyError if the chain
    breaks before the root."""
    T = np.eye(4)
    while frame != root:
        parent, T_parent_frame = edges[frame]
        T = T_parent_frame @ T
        frame = parent
    return T


@dataclass
class TfCheck:
    """What was compared and the largest differences found."""

    links: int
    stamps: int
    static_transforms: int
    object_samples: int
    max_position_error_m: float
    max_rotation_error_rad: float
    max_object_error_m: float


def check_recorded_tf(path: Path, n_stamps: int = 10) -> TfCheck:
    """Assert the module docstring's claims on the recording at ``path``; return the numbers."""
    import pinocchio as pin
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages

    recorded: dict[str, list[Any]] = {t: [] for t in TOPICS}
    for m in read_ros2_messages(path, topics=TOPICS):
        recorded[m.channel.topic].append(m.ros_msg)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    # (DDS discovery carries no history depth: the offer's depth is recorded as 0.)
    static_qos = yaml.safe_load(channels["/tf_static"].metadata["offered_qos_profiles"])
    assert [(q["reliability"], q["durability"]) for q in static_qos] == [
        ("reliable", "transient_local")]
    for topic in ("/tf", "/tf_static"):
        assert summary.schemas[channels[topic].schema_id].name == "tf2_msgs/msg/TFMessage"
        assert channels[topic].metadata["topic_type_hash"] == JAZZY_TFMESSAGE_HASH

    model = pin.buildModelFromXML(recorded["/robot_description"][-1].data)
    data = model.createData()
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    fixed = [f.name for f in model.frames   # pinocchio's own root frame is one too
             if f.type == pin.FrameType.FIXED_JOINT and f.name != "universe"]
    root = "world"   # the URDF's root link (pinocchio names a BODY frame after it too)
    # robot_state_publisher's form: every fixed joint in one latched message.
    static = recorded["/tf_static"][-1].transforms
    assert len(static) == len(fixed), (len(static), len(fixed))
    static_edges = {t.child_frame_id: (t.header.frame_id, T_of(t.transform)) for t in static}

    by_stamp: dict[int, dict[str, tuple[str, np.ndarray]]] = {}
    for msg in recorded["/tf"]:
        for t in msg.transforms:
            by_stamp.setdefault(stamp_ns(t.header.stamp), {})[t.child_frame_id] = (
                t.header.frame_id, T_of(t.transform))

    joints = recorded["/joint_states"]
    assert all(m.header.frame_id == root for m in joints)
    t_ns = np.array([stamp_ns(m.header.stamp) for m in joints])
    q_all = np.array([m.position for m in joints])
    v_all = np.array([m.velocity for m in joints])
    names = list(joints[0].name)
    _check_velocities(t_ns, q_all, v_all)
    moving = np.flatnonzero(np.abs(v_all).max(axis=1) > 0.0)
    assert len(moving) >= n_stamps, "the recording shows no motion"
    picks = moving[np.linspace(0, len(moving) - 1, n_stamps).round().astype(int)]
    assert np.ptp(q_all[picks], axis=0).max() > 0.3, "the stamps picked show one posture"
    q_pin = np.zeros(model.nq)
    index = [model.idx_qs[model.getJointId(n)] for n in names]
    max_p = max_r = 0.0
    for k in picks:
        assert t_ns[k] in by_stamp, f"no /tf at the joint state stamp {t_ns[k]}"
        edges = {**static_edges, **by_stamp[t_ns[k]]}
        q_pin[index] = q_all[k]
        pin.framesForwardKinematics(model, data, q_pin)
        for link in links:
            if link == root:
                continue
            T_tf = resolve(link, edges, root)
            T_fk = data.oMf[model.getFrameId(link)].homogeneous
            max_p = max(max_p, float(np.abs(T_tf[:3, 3] - T_fk[:3, 3]).max()))
            max_r = max(max_r, float(np.linalg.norm(pin.log3(T_tf[:3, :3].T @ T_fk[:3, :3]))))
    assert max_p <= POSITION_TOL_M and max_r <= ROTATION_TOL_RAD, (max_p, max_r)

    max_obj, samples = 0.0, 0
    for msg in recorded["/objects"]:
        for o in msg.objects:
            frames = by_stamp.get(stamp_ns(o.header.stamp), {})
            if o.name in frames:
                parent, T = frames[o.name]
                assert parent == o.header.frame_id == root
                T_pose = T_from(o.pose.position, o.pose.orientation)
                max_obj = max(max_obj, float(np.abs(T - T_pose).max()))
                samples += 1
    # Each tick publishes both: only a tick cut by the file's start or end may lack its /tf.
    total = sum(len(m.objects) for m in recorded["/objects"])
    assert samples >= total - 2 and max_obj <= POSITION_TOL_M, (samples, total, max_obj)
    _check_other_readers(path, {t: recorded[t] for t in ("/tf", "/tf_static")})
    return TfCheck(len(links), len(picks), len(static), samples, max_p, max_r, max_obj)


def _frames(msg: Any) -> list[tuple[int, str, str, tuple[float, ...]]]:
    return [(stamp_ns(t.header.stamp), t.header.frame_id, t.child_frame_id,
             (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
              t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
              t.transform.rotation.w)) for t in msg.transforms]


def _check_other_readers(path: Path, by_mcap_ros2: dict[str, list[Any]]) -> None:
    """rosbags (types from the file's embedded definitions only) and the project's reader
    (raw CDR through rclpy) decode the same /tf and /tf_static messages as mcap_ros2."""
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from tf2_msgs.msg import TFMessage

    from wam_sim.mcap_reader import open_recording

    expected = {t: [_frames(m) for m in msgs] for t, msgs in by_mcap_ros2.items()}
    by_rosbags: dict[str, list[Any]] = {t: [] for t in expected}
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic in expected]
        for connection, _, raw in reader.messages(connections=connections):
            by_rosbags[connection.topic].append(
                _frames(reader.deserialize(raw, connection.msgtype)))
    by_ours: dict[str, list[Any]] = {t: [] for t in expected}
    for m in open_recording(path).messages(topics=list(expected)):
        by_ours[m.topic].append(_frames(deserialize_message(m.data, TFMessage)))
    assert by_rosbags == expected and by_ours == expected


def _check_velocities(t_ns: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
    """Wherever a joint moved between two joint states, one of them reports a velocity for it,
    and the velocities agree with the positions' finite differences."""
    dt_s = 1e-9 * np.diff(t_ns)
    dq = np.diff(q, axis=0)
    moved = np.abs(dq) > 1e-9
    assert moved.any(), "no joint moved"
    reported = (v[:-1] != 0.0) | (v[1:] != 0.0)
    assert reported[moved].all(), "a joint moved with zero velocity at both ends"
    # The mean of the two ends' velocities is the finite difference within a linear segment
    # and close to it within a cubic one; a sign error or a zero would make this ~1 or more.
    fd = dq / dt_s[:, None]
    mean_v = 0.5 * (v[:-1] + v[1:])
    ratio = np.abs(fd - mean_v)[moved].sum() / np.abs(fd)[moved].sum()
    assert ratio < 0.05, ratio
