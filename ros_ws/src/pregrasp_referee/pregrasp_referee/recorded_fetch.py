"""A recorded fetch checked from its MCAP file alone (issue 13): what a referee outside the
project can verify with the URDF from /robot_description, /joint_states, /objects,
/scene_markers, /fetch_object/stage_results and /fetch_object/runs, and nothing else (no
scene file, no planner, no simulator code).

Checked here (issue 13's items):
- 2, the hand's half: every finger joint moves within its URDF velocity limit, from the
  recorded positions and their integer-nanosecond stamps;
- 3: the object's yaw when the rotation lets go equals the result's theta_t;
- 5: every planned trajectory's velocities, and its finite differences, within the URDF
  limits; the executed joint states' finite differences too;
- 6: the recording holds the run through its end: the goal and result records, the
  release and fetch stage results, and the arm's last state at the transport's last point;
- 7: goal and result on /fetch_object/runs, equal to each other where they overlap; every
  marker named (a namespace, not only an index).

Not checked here (they need the collision geometry of the URDF and the markers): item 1
(the hand clear of the free object), the world half of item 2 (the fingers' sweeps) and item
4 (the carried object's clearance). The project's plan-level referee (fetch_plan.py) checks
those on the plans, not the recording.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.reader import read_ros2_messages

__all__ = ["RecordedFetch", "read_recorded_fetch", "check_recorded_fetch", "peak_speeds",
           "rotation_end_yaw"]

#: Relative slack on a velocity limit [-]: float rounding of positions and stamps only.
VELOCITY_RTOL = 1e-6
#: How far the released object's yaw may be from theta_t [rad] (the simulator turns it along
#: the planned yaws exactly; this is the float noise of the quaternion round trip).
ROTATION_END_TOL_RAD = 1e-6
#: How far the arm's last recorded state may be from the transport's last point [rad].
END_STATE_TOL_RAD = 1e-6
DELETEALL = 3  # visualization_msgs/Marker.DELETEALL


@dataclass(frozen=True)
class RecordedFetch:
    """What the checks read from one file."""

    velocity_limits_rad_s: dict[str, float]     # joint -> URDF <limit velocity>
    joint_stamps_ns: np.ndarray                 # (N,) header stamps of /joint_states
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray                 # (N, J) rad
    stage_results: list                         # StageResult messages, in order
    runs: list                                  # FetchRecord messages, in order
    object_states: list                         # (log_time_ns, ObjectStates)
    marker_namespaces: list[str]


def _velocity_limits(urdf_xml: str) -> dict[str, float]:
    root = ET.fromstring(urdf_xml)
    limits = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic", "continuous") and limit is not None:
            limits[joint.get("name")] = float(limit.get("velocity"))
    return limits


def read_recorded_fetch(path: Path) -> RecordedFetch:
    topics = ["/robot_description", "/joint_states", "/fetch_object/stage_results",
              "/fetch_object/runs", "/objects", "/scene_markers"]
    urdf = None
    stamps, positions, names = [], [], None
    stages, runs, objects, namespaces = [], [], [], set()
    for m in read_ros2_messages(str(path), topics=topics):
        msg, topic = m.ros_msg, m.channel.topic
        if topic == "/robot_description":
            urdf = msg.data
        elif topic == "/joint_states":
            if names is None:
                names = tuple(msg.name)
            if tuple(msg.name) != names:
                raise ValueError(f"{path}: /joint_states changed its joints: {msg.name}")
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            positions.append(list(msg.position))
        elif topic == "/fetch_object/stage_results":
            stages.append(msg)
        elif topic == "/fetch_object/runs":
            runs.append(msg)
        elif topic == "/objects":
            objects.append((m.log_time_ns, msg))
        else:   # a DELETEALL clears the whole topic: it has no namespace of its own
            namespaces.update(marker.ns for marker in msg.markers
                              if marker.action != DELETEALL)
    if urdf is None:
        raise ValueError(f"{path}: no /robot_description: the recording cannot be checked")
    return RecordedFetch(_velocity_limits(urdf), np.array(stamps, dtype=np.int64),
                         names or (), np.array(positions, dtype=float), stages, runs, objects,
                         sorted(namespaces))


def peak_speeds(names: tuple[str, ...], positions: np.ndarray, times_s: np.ndarray,
                limits: dict[str, float]) -> dict[str, float]:
    """Largest finite-difference speed [rad/s] over consecutive samples of each joint that has
    a limit (samples with non-increasing times skipped)."""
    if len(times_s) < 2:
        return {}
    dt = np.diff(times_s)
    keep = dt > 0
    speeds = np.abs(np.diff(positions, axis=0))[keep] / dt[keep, None]
    if not speeds.size:
        return {}
    return {name: float(speeds[:, j].max()) for j, name in enumerate(names) if name in limits}


def _speed_violations(what: str, names: tuple[str, ...], positions: np.ndarray,
                      times_s: np.ndarray, limits: dict[str, float]) -> list[str]:
    """Finite-difference speeds over consecutive samples against the limits."""
    return [f"{what}: {name} moves at {worst:.6f} rad/s, limit {limits[name]:.6f}"
            for name, worst in peak_speeds(names, positions, times_s, limits).items()
            if worst > limits[name] * (1 + VELOCITY_RTOL)]


def check_recorded_fetch(path: Path) -> list[str]:
    """Every violation found in the recorded fetch at `path` ([] = it passes)."""
    rec = read_recorded_fetch(path)
    problems: list[str] = []
    limits = rec.velocity_limits_rad_s
    # Items 2 (fingers) and 5 (arm), as executed.
    # Seconds from the first stamp, differenced in integer nanoseconds: float seconds since
    # 1970 keep 0.2 us, which alone reads as 2.000024 for 2 rad/s over a 20 ms step.
    problems += _speed_violations("/joint_states", rec.joint_names, rec.joint_positions,
                                  (rec.joint_stamps_ns - rec.joint_stamps_ns[:1]) / 1e9, limits)
    # Item 5, as planned: the trajectories' own velocities and their finite differences.
    for stage in rec.stage_results:
        traj = stage.trajectory
        if not traj.points:
            continue
        names = tuple(traj.joint_names)
        q = np.array([p.positions for p in traj.points])
        t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                      for p in traj.points])
        problems += _speed_violations(f"{stage.stage} trajectory", names, q, t, limits)
        for p in traj.points:
            for name, v in zip(names, p.velocities):
                if abs(v) > limits[name] * (1 + VELOCITY_RTOL):
                    problems.append(f"{stage.stage} trajectory: {name} velocity {v:.6f} rad/s, "
                                    f"limit {limits[name]:.6f}")
    # Items 6 and 7: the run from goal to result.
    events = [r.event for r in rec.runs]
    if events != ["goal", "result"]:
        problems.append(f"/fetch_object/runs holds {events}, not one goal and one result")
        return problems
    goal, result = rec.runs
    for name in ("run_id", "goal_id", "object_name", "destination", "method", "seed"):
        if getattr(goal, name) != getattr(result, name):
            problems.append(f"goal and result records differ in {name}")
    unnamed = [ns for ns in rec.marker_namespaces if not ns]
    if unnamed or not rec.marker_namespaces:
        problems.append("/scene_markers has markers without a name (empty namespace)")
    if not result.success:
        return problems
    stages = [s.stage for s in rec.stage_results]
    if stages[-2:] != ["release", "fetch"]:
        problems.append(f"the stage results end with {stages[-2:]}, not release, fetch")
    transports = [s for s in rec.stage_results if s.stage == "transport"]
    if not result.plan_only and transports and len(rec.joint_positions):
        traj = transports[-1].trajectory
        last = dict(zip(rec.joint_names, rec.joint_positions[-1]))
        error = max(abs(last[n] - q) for n, q in zip(traj.joint_names,
                                                     traj.points[-1].positions))
        if error > END_STATE_TOL_RAD:
            problems.append(f"the arm's last recorded state is {error:.6f} rad from the "
                            "transport's end: the recording stops early")
    # Item 3: the yaw the rotation left the object at.
    if result.rotation_used and not result.plan_only:
        problems += _rotation_end(rec, result.object_name, result.theta_target_rad)
    return problems


def rotation_end_yaw(rec: RecordedFetch, object_name: str) -> float | None:
    """The object's yaw [rad] in the first /objects after its caged spell ends (None: it was
    never caged and let go)."""
    was_caged = False
    for _, states in rec.object_states:
        for state in states.objects:
            if state.name != object_name:
                continue
            if state.coupling == "caged":
                was_caged = True
            elif was_caged:
                return float(state.theta_rad)
    return None


def _rotation_end(rec: RecordedFetch, object_name: str, theta_t_rad: float) -> list[str]:
    yaw = rotation_end_yaw(rec, object_name)
    if yaw is None:
        return [f"{object_name} was never caged and let go in /objects, though the rotation "
                "was used"]
    error = abs(math.remainder(yaw - theta_t_rad, 2.0 * math.pi))
    if error > ROTATION_END_TOL_RAD:
        return [f"the rotation left {object_name} {math.degrees(error):.4f} deg from theta_t"]
    return []
