"""A small fetch recording written here, with known content, for the viewer's tests.

Written with the project's own MCAP writer (wam_sim.mcap_recording) from rclpy messages, so
it has the layout the recorder writes; its content is made up and known exactly:

  t [s]   topic                          content
  0.00    /robot_description             the URDF of kettle_counter (herb_base at the origin)
  0.00    /scene_markers, /objects       the scene, the kettle free at THETA_I
  0.10    /fetch_object/runs (goal)      kettle to the counter
  0.10    /fetch_object/feedback         selection
  0.20    /fetch_object/stage_results    selection, theta_rad = THETA_T
  0.50    /fetch_object/feedback         rotation
  0.50    /fetch_object/stage_results    rotation: Q_A -> Q_B, object yaw THETA_I -> THETA_T
  0.80    /fetch_object/stage_results    transport: Q_B -> Q_A
  1.00    /fetch_object/feedback         transport
  1.50    /scene_markers, /objects       the kettle caged, at THETA_T
  2.00    /fetch_object/runs (result)    success
  0..2    /joint_states, 50 Hz           Q_A until 1 s, then linear to Q_B at 2 s (hand open)
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

T0_NS = 1_800_000_000_000_000_000
RATE_HZ = 50
THETA_I = math.radians(60.0)
THETA_T = math.radians(110.0)
ARM = tuple(f"wam_j{i}" for i in range(1, 8))
Q_A = np.array([0.0, -1.2, 0.0, 2.4, 0.0, 0.6, 0.0])      # arm folded, facing the table
Q_B = np.array([1.3, 0.4, 0.0, 1.0, 0.0, -0.5, 0.0])      # arm out to the left, reaching
SCENE = "kettle_counter"
OBJECT = "kettle"


def ns(t_s: float) -> int:
    return T0_NS + int(round(t_s * 1e9))


def joint_q(t_s: float) -> np.ndarray:
    """The arm's recorded configuration at time t_s [rad]."""
    u = float(np.clip(t_s - 1.0, 0.0, 1.0))
    return (1.0 - u) * Q_A + u * Q_B


def moving_joints(urdf: str) -> list[str]:
    """The URDF's non-fixed joints, in file order (read here with ElementTree)."""
    import xml.etree.ElementTree as ET
    return [j.get("name") for j in ET.fromstring(urdf).iter("joint")
            if j.get("type") in ("revolute", "continuous", "prismatic")]


def write(path: Path) -> Path:
    """Write the recording to `path` (which must not exist) and return it."""
    from builtin_interfaces.msg import Duration, Time
    from geometry_msgs.msg import Pose
    from pregrasp_msgs.msg import (FetchObjectGoalFeedback, FetchRecord, ObjectState,
                                   ObjectStates, StageResult)
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from wam_description.models import load_wam
    from wam_description.scene import load_scene
    from wam_sim.markers import pose_msg, scene_markers
    from wam_sim.mcap_recording import McapRecordingWriter, OfferedQos
    from wam_sim.message_definitions import MessageDefinitionSource

    scene = load_scene(SCENE)
    urdf = load_wam(scene.robot_base_pose).urdf
    kettle = scene.objects[OBJECT]
    defs = MessageDefinitionSource()
    writer = McapRecordingWriter(path, compression="")
    types = {"/robot_description": "std_msgs/msg/String",
             "/joint_states": "sensor_msgs/msg/JointState",
             "/scene_markers": "visualization_msgs/msg/MarkerArray",
             "/objects": "pregrasp_msgs/msg/ObjectStates",
             "/fetch_object/runs": "pregrasp_msgs/msg/FetchRecord",
             "/fetch_object/feedback": "pregrasp_msgs/msg/FetchObjectGoalFeedback",
             "/fetch_object/stage_results": "pregrasp_msgs/msg/StageResult"}
    for topic, type_name in types.items():   # offered as the simulator and orchestrator do
        durability = "transient_local" if topic == "/robot_description" else "volatile"
        writer.add_topic(topic, type_name, defs.full_text(type_name),
                         [OfferedQos(durability=durability)])

    def put(topic: str, msg: object, t_s: float) -> None:
        writer.write(topic, serialize_message(msg), ns(t_s))

    def stamp(t_s: float) -> Time:
        return Time(sec=ns(t_s) // 10**9, nanosec=ns(t_s) % 10**9)

    def world(theta: float, coupling: str, t_s: float) -> None:
        T = kettle.T_world_object(theta)
        put("/scene_markers", scene_markers(scene, {OBJECT: (T, coupling)}, stamp(t_s)), t_s)
        state = ObjectState(name=OBJECT, pose=pose_msg(T), theta_rad=theta, coupling=coupling)
        state.header.frame_id = "world"
        put("/objects", ObjectStates(objects=[state]), t_s)

    def trajectory(Q: np.ndarray) -> JointTrajectory:
        points = [JointTrajectoryPoint(positions=q.tolist(), time_from_start=Duration(
            sec=int(0.1 * k), nanosec=int(round((0.1 * k % 1) * 1e9)))) for k, q in enumerate(Q)]
        return JointTrajectory(joint_names=list(ARM), points=points)

    def record(event: str, t_s: float) -> None:
        put("/fetch_object/runs", FetchRecord(
            run_id="synthetic", goal_id="0" * 32, event=event, object_name=OBJECT,
            destination="counter", method="pregrasp", success=(event == "result"),
            theta_initial_rad=THETA_I if event == "result" else 0.0,
            theta_target_rad=THETA_T if event == "result" else 0.0,
            rotation_used=event == "result"), t_s)

    def feedback(stage: str, t_s: float) -> None:
        put("/fetch_object/feedback", FetchObjectGoalFeedback(stage=stage, progress=0.0,
                                                               message=stage), t_s)

    put("/robot_description", String(data=urdf), 0.0)
    world(THETA_I, "free", 0.0)
    record("goal", 0.1)
    feedback("selection", 0.1)
    put("/fetch_object/stage_results", StageResult(run_id="synthetic", stage="selection",
                                                   theta_rad=THETA_T), 0.2)
    u = np.linspace(0.0, 1.0, 21)[:, None]
    rotation = StageResult(run_id="synthetic", stage="rotation",
                           trajectory=trajectory((1 - u) * Q_A + u * Q_B),
                           object_theta_rad=((1 - u[:, 0]) * THETA_I + u[:, 0] * THETA_T).tolist(),
                           hand_preshape="cage", theta_rad=THETA_T)
    feedback("rotation", 0.5)
    put("/fetch_object/stage_results", rotation, 0.5)
    put("/fetch_object/stage_results", StageResult(
        run_id="synthetic", stage="transport", trajectory=trajectory((1 - u) * Q_B + u * Q_A),
        theta_rad=THETA_T), 0.8)
    feedback("transport", 1.0)
    world(THETA_T, "caged", 1.5)
    record("result", 2.0)
    hand = [n for n in moving_joints(urdf) if n not in ARM]
    for k in range(2 * RATE_HZ + 1):
        t = k / RATE_HZ
        msg = JointState(name=list(ARM) + hand,
                         position=joint_q(t).tolist() + [0.0] * len(hand))
        msg.header.stamp, msg.header.frame_id = stamp(t), "world"
        put("/joint_states", msg, t)
    writer.close()
    return path
