"""ROS 2 node ``wam_sim``: a thin adapter over ``wam_sim.sim_state`` (the kinematic simulator).

    python -m wam_sim.sim_node --ros-args -p scene:=kettle_counter -p rate_hz:=50.0 \
        -p initial_configuration:="[0.0, 0.0, 0.0, 1.57, 0.0, 0.0, 0.0]"

Publishes ``/joint_states`` (all 7 arm + 8 hand joints, header.frame_id the URDF's root
"world") at ``rate_hz``, and with each the same-stamped ``/tf`` of every moving joint and every
object's frame; ``/tf_static`` (transient local: every fixed joint, once; see
``wam_sim.tf_frames``), so RViz/Foxglove place the URDF's links; ``/objects``
(pregrasp_msgs/ObjectStates) at ``rate_hz`` while an object moves or changes coupling, else at
5 Hz; ``/robot_description`` (latched: transient local); ``/scene_markers`` (1 Hz, at up to
20 Hz while an object moves, and at once on coupling changes). The idle rates keep an idle
graph cheap (issue 14) and late joiners served. Serves
``/wam/execute_trajectory`` (pregrasp_msgs/action/ExecuteTrajectory).

One timer (the tick) moves the world: it samples the active trajectory at the node-clock time it
stamps ``/joint_states`` with, so every joint state lies exactly on the trajectory at its stamp.
The execute callback only applies the goal, watches for cancel and reports feedback.

A trajectory starts when its goal is executed, or at ``trajectory.header.stamp`` if that lies in
the future (joint_trajectory_controller's convention); until then the arm holds its first point.

A second goal while one runs is REJECTED in the goal callback (and logged). Every other invalid
goal is ACCEPTED and then ABORTED with its specific error code and message, because a rejection
carries no reason in ROS 2.
"""
from __future__ import annotations

import array
import math
import sys
import threading
import time
from typing import Any, Sequence

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from pregrasp_msgs.action import ExecuteTrajectory
from pregrasp_msgs.msg import ObjectState as ObjectStateMsg
from pregrasp_msgs.msg import ObjectStates
from pregrasp_runtime.action_qos import action_server_qos
from pregrasp_runtime.goal_feedback import GoalFeedbackPublisher
from pregrasp_runtime.node_runtime import (RESULT_TIMEOUT_S, SCENE_DESCRIPTION, ConfigError,
                                           declare_start_up_parameter, print_error, run_nodes)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from wam_description.error_codes import ErrorCode
from wam_sim.markers import WORLD_FRAME, pose_msg, scene_markers
from wam_sim.sim_state import GoalPlan, SimState, build_sim_state
from wam_sim.tf_frames import RobotTf
from wam_sim.trajectory_validation import (RawPoint, SimError, arm_limits, check_configuration,
                                          check_point_count)

MARKER_PERIOD_S = 1.0          # steady marker rate, for late joiners (RViz/Foxglove)
OBJECTS_IDLE_PERIOD_S = 0.2    # /objects while nothing moves (every tick while objects move)
MARKER_MIN_GAP_S = 0.05        # while objects move: at most 20 Hz of markers
RESULT_FLUSH_S = 0.3           # at shutdown: time for an aborted goal's result to go out


def _duration(t_s: float) -> Duration:
    sec = int(math.floor(t_s))
    return Duration(sec=sec, nanosec=int(round((t_s - sec) * 1e9)) % 1_000_000_000)


class WamSimNode(Node):
    """The simulator node; raises ``ConfigError`` from the constructor on bad parameters."""

    def __init__(self) -> None:
        super().__init__("wam_sim")
        self._lock = threading.Lock()     # guards self._state, self._busy, self._t_start_ns
        self._busy = False
        self._stopping = threading.Event()   # shutting down: end the running goal, take no new
        self._running = threading.Event()    # an execute callback is running
        self._t_start_ns = 0
        self._last_markers_ns = 0
        self._markers_version = -1
        self._objects_version: tuple[int, int] = (0, -1)
        self._last_objects_ns = 0
        self._state, self._scene, urdf, rate_hz = self._configure()
        self._period_s = 1.0 / rate_hz
        self._tick_done = threading.Condition()
        # The tick's /joint_states message, reused (tick thread only): its 15 names are set and
        # checked once per SimState, not 50 times a second (issue 14, idle cost).
        self._tick_joints: tuple[SimState | None, JointState] = (None, JointState())
        # The last MarkerArray and the (state, objects_version) it shows: while nothing moves
        # the steady 1 Hz markers are restamped, not rebuilt (building costs ~2.6 ms).
        self._markers_lock = threading.Lock()   # the tick thread and the execute callback
        self._markers_cache: tuple[SimState | None, int, MarkerArray | None] = (None, -1, None)

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pub_desc = self.create_publisher(String, "/robot_description", latched)
        self._pub_joints = self.create_publisher(JointState, "/joint_states", 10)
        self._pub_objects = self.create_publisher(ObjectStates, "/objects", 10)
        self._pub_markers = self.create_publisher(MarkerArray, "/scene_markers", 10)
        # tf2_ros's broadcaster QoS: /tf reliable volatile depth 100; /tf_static latched.
        self._pub_tf = self.create_publisher(TFMessage, "/tf", 100)
        self._pub_tf_static = self.create_publisher(TFMessage, "/tf_static", latched)
        self._pub_desc.publish(String(data=urdf))
        self._pub_tf_static.publish(self._robot_tf.static_message(self.get_clock().now().to_msg()))

        # The action server is reentrant so cancel and goal requests are served while a goal
        # executes; the tick runs on a thread of its own (see _tick_loop).
        self._server = ActionServer(
            self, ExecuteTrajectory, "/wam/execute_trajectory", self._execute,
            callback_group=ReentrantCallbackGroup(), goal_callback=self._on_goal,
            cancel_callback=self._on_cancel, result_timeout=RESULT_TIMEOUT_S,
            **action_server_qos())
        self._feedback_pub = GoalFeedbackPublisher(self, ExecuteTrajectory,
                                                   "/wam/execute_trajectory")
        self.create_service(Trigger, "/wam_sim/reset", self._on_reset,
                            callback_group=ReentrantCallbackGroup())
        self._stop_ticking = threading.Event()
        self._ticker = threading.Thread(target=self._tick_loop, name="wam_sim_tick", daemon=True)
        self._ticker.start()
        self.get_logger().info(
            f"wam_sim ready: scene {self._scene.name!r}, {rate_hz:g} Hz, objects "
            f"{sorted(self._state.objects)}, q = {np.round(self._state.q, 4).tolist()}")

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        """Put the arm, hand and every object back where the simulator started (refused while
        a trajectory executes)."""
        with self._lock:
            if self._busy:
                response.success = False
                response.message = "a trajectory is executing; cancel it before resetting"
                return response
            self._state = build_sim_state(*self._reset_args)
        response.success = True
        response.message = "arm, hand and objects reset to the initial state"
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ start-up

    def _param(self, name: str, default: Any, description: str) -> Any:
        # dynamic typing: "rate_hz:=50" (an int) or "[0, 0, ...]" (ints) are fine; types are
        # checked below with messages a user can act on.
        return declare_start_up_parameter(self, name, default, description,
                                          dynamic_typing=True)

    def _configure(self) -> tuple[SimState, Any, str, float]:
        from wam_description.models import load_wam
        from wam_description.scene import SceneError, default_scene_name, load_scene
        try:
            default_scene = default_scene_name()
        except SceneError:
            default_scene = ""
        scene_name = self._param("scene", default_scene, SCENE_DESCRIPTION)
        rate = self._param("rate_hz", 50.0, "joint-state and tick rate [Hz], in (0, 1000]")
        q0 = self._param("initial_configuration", None,
                         "the arm's 7 joint angles at start [rad]; home if unset")
        if not isinstance(scene_name, str) or not scene_name:
            raise ConfigError(f"parameter scene must be a scene name or a .yaml path, got "
                              f"{scene_name!r}")
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) \
                or not math.isfinite(rate) or not 0.0 < rate <= 1000.0:
            raise ConfigError(f"parameter rate_hz must be a number in (0, 1000] Hz, got {rate!r}")
        try:
            scene = load_scene(scene_name)
        except SceneError as e:
            raise ConfigError(f"parameter scene: {e}") from None
        wam = load_wam(scene.robot_base_pose)   # URDF and FK in the world frame of the scene
        q0 = wam.q_home if q0 is None else q0
        if isinstance(q0, (str, bool)) or not hasattr(q0, "__len__") or \
                any(isinstance(v, (str, bool)) for v in q0):
            raise ConfigError(f"parameter initial_configuration must be a list of "
                              f"{len(wam.arm_joint_names)} numbers (rad), got {q0!r}")
        try:
            q_init = check_configuration([float(v) for v in q0], arm_limits(wam))
        except ValueError as e:
            raise ConfigError(f"parameter initial_configuration: {e}") from None
        self._reset_args = (wam, scene, q_init)  # /wam_sim/reset rebuilds the initial state
        state = build_sim_state(wam, scene, q_init)
        try:
            self._robot_tf = RobotTf(wam.urdf, state.joint_names, list(state.objects))
        except ValueError as e:
            raise ConfigError(f"no tf tree for this robot and scene: {e}") from None
        if self._robot_tf.root_frame != WORLD_FRAME:   # /objects and markers are in WORLD_FRAME
            raise ConfigError(f"the URDF's root link is {self._robot_tf.root_frame!r}, not "
                              f"{WORLD_FRAME!r}")
        return state, scene, wam.urdf, float(rate)

    # ------------------------------------------------------------------ publishing

    def _joint_state_msg(self, stamp: Any, msg: JointState | None = None) -> JointState:
        """The joint states at `stamp`: all 15 joints, positions [rad], velocities [rad/s],
        efforts 0 [N m]; filled into `msg` if given (its names must be the state's). Call
        under the lock."""
        if msg is None:
            msg = JointState()
            msg.name = list(self._state.joint_names)
        # As ros2_control's joint_state_broadcaster: the frame the robot is described in.
        msg.header.stamp, msg.header.frame_id = stamp, WORLD_FRAME
        # array('d') is the generated setters' fast path (no per-element check) and converts
        # to the C message with one copy.
        msg.position = array.array("d", self._state.positions().tobytes())
        msg.velocity = array.array("d", self._state.velocities().tobytes())
        msg.effort = array.array("d", bytes(8 * len(msg.name)))
        return msg

    def _tick_loop(self) -> None:
        """The tick every period and the steady markers, on a thread rather than executor
        timers: the executor stalls while rclpy converts a large goal under the action server's
        lock (1.3 s for 100 000 points), and /joint_states must keep flowing (issue 14). One
        thread, so a slow tick never overlaps the next."""
        next_tick_s = next_markers_s = time.monotonic() + self._period_s
        while not self._stop_ticking.wait(max(0.0, next_tick_s - time.monotonic())):
            now_s = time.monotonic()
            if now_s >= next_markers_s:
                self._publish_markers()
                next_markers_s = now_s + MARKER_PERIOD_S
            self._tick()
            next_tick_s = max(next_tick_s + self._period_s, now_s)   # behind: no burst

    def destroy_node(self) -> None:
        """Stop the tick thread before its publishers go."""
        self._stop_ticking.set()
        if self._ticker.is_alive() and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=2.0)
        super().destroy_node()

    def _objects_msg(self, stamp: Any) -> ObjectStates:
        """Every object's pose, angle and coupling (call under the lock)."""
        objects = ObjectStates()
        for o in self._state.objects.values():
            m = ObjectStateMsg(name=o.name, pose=pose_msg(o.T_world_object),
                               theta_rad=float(o.theta_rad), coupling=o.coupling)
            m.header.stamp, m.header.frame_id = stamp, WORLD_FRAME
            objects.objects.append(m)
        return objects

    def _tick(self) -> None:
        """Advance the active trajectory to now, publish joint states, /tf and objects."""
        if not self.context.ok():
            return
        now = self.get_clock().now()
        objects = None
        with self._lock:
            if self._state.moving:
                self._state.advance((now.nanoseconds - self._t_start_ns) * 1e-9)
            state, joints = self._tick_joints
            if state is not self._state:   # first tick, or a reset swapped the state
                joints = JointState(name=list(self._state.joint_names))
                self._tick_joints = (self._state, joints)
            stamp = now.to_msg()
            joints = self._joint_state_msg(stamp, joints)
            positions = self._state.positions()
            T_world_objects = {n: o.T_world_object for n, o in self._state.objects.items()}
            version = (id(self._state), self._state.objects_version)   # a reset is a change
            if (version != self._objects_version
                    or now.nanoseconds - self._last_objects_ns >= OBJECTS_IDLE_PERIOD_S * 1e9):
                objects = self._objects_msg(stamp)
                self._objects_version, self._last_objects_ns = version, now.nanoseconds
            moved = self._state.objects_version != self._markers_version
        self._pub_joints.publish(joints)
        # Outside the lock (about 0.05 ms, pre-serialized by tf_frames): the poses are the tick's
        # own (objects get new arrays when they move, never changed in place).
        self._pub_tf.publish(self._robot_tf.dynamic_cdr(stamp, positions, T_world_objects))
        if objects is not None:
            self._pub_objects.publish(objects)
        if moved and now.nanoseconds - self._last_markers_ns >= MARKER_MIN_GAP_S * 1e9:
            self._publish_markers()
        with self._tick_done:
            self._tick_done.notify_all()

    def _publish_markers(self) -> None:
        """DELETEALL, then the furniture and every object primitive at its live pose."""
        if not self.context.ok():
            return
        with self._markers_lock:
            now = self.get_clock().now()
            stamp = now.to_msg()
            cached_state, cached_version, markers = self._markers_cache
            with self._lock:
                state, version = self._state, self._state.objects_version
                self._markers_version = version
                if markers is None or cached_state is not state or cached_version != version:
                    poses = {n: (o.T_world_object.copy(), o.coupling)
                             for n, o in state.objects.items()}
                    markers = None
            if markers is None:
                markers = scene_markers(self._scene, poses, stamp)
                self._markers_cache = (state, version, markers)
            else:   # nothing moved since they were built: the same markers, stamped now
                for marker in markers.markers:
                    marker.header.stamp = stamp
            self._last_markers_ns = now.nanoseconds
            self._pub_markers.publish(markers)

    # ------------------------------------------------------------------ action

    def prepare_shutdown(self, timeout_s: float = 1.0) -> None:
        """Abort a running goal (it holds the arm) and refuse new ones, waiting up to
        timeout_s, while the graph still works (called by the node runtime on SIGINT/SIGTERM)."""
        self._stopping.set()
        with self._lock:
            self._busy = True   # goal_callback now rejects everything
        deadline = time.monotonic() + timeout_s
        was_running = self._running.is_set()
        while self._running.is_set() and time.monotonic() < deadline:
            time.sleep(0.01)
        if was_running:
            # rclpy sends the result from a done-callback task after the execute callback
            # returns; give that task a moment so the client hears why its goal ended
            time.sleep(RESULT_FLUSH_S)

    def _on_goal(self, goal: ExecuteTrajectory.Goal) -> GoalResponse:
        if self._stopping.is_set():
            self.get_logger().warning("rejecting an ExecuteTrajectory goal: shutting down")
            return GoalResponse.REJECT
        with self._lock:
            if self._busy:
                self.get_logger().warning(
                    "rejecting an ExecuteTrajectory goal: busy executing another goal "
                    f"(error {int(ErrorCode.BUSY)} BUSY); cancel it or wait for its result")
                return GoalResponse.REJECT
            self._busy = True   # reserve now: a second goal may arrive before execute starts
        return GoalResponse.ACCEPT

    def _on_cancel(self, _goal_handle: ServerGoalHandle) -> CancelResponse:
        return CancelResponse.ACCEPT

    def _result(self, code: int, message: str) -> ExecuteTrajectory.Result:
        with self._lock:
            final = self._joint_state_msg(self.get_clock().now().to_msg())
        return ExecuteTrajectory.Result(error_code=int(code), error_message=message,
                                        final_state=final)

    def _feedback(self, order: list[int]) -> ExecuteTrajectory.Feedback:
        """Desired == actual (perfect tracking), in the goal's joint order. Call under the lock."""
        q, qd, duration_s = self._state.q, self._state.qd, self._state.motion_duration_s
        t = (self.get_clock().now().nanoseconds - self._t_start_ns) * 1e-9
        frac = 1.0 if not self._state.moving else min(max(t / max(duration_s, 1e-9), 0.0), 1.0)
        point = JointTrajectoryPoint(positions=q[order].tolist(), velocities=qd[order].tolist(),
                                     time_from_start=_duration(max(t, 0.0)))
        return ExecuteTrajectory.Feedback(desired=point, actual=point, fraction_done=frac)

    def _execute(self, gh: ServerGoalHandle) -> ExecuteTrajectory.Result:
        self._running.set()
        try:
            return self._run(gh)
        except Exception as e:  # a bug must still end the goal, with the reason
            if not self.context.ok():   # shutting down: nobody can hear the result any more
                return self._result(ErrorCode.EXECUTION_FAILED, "the simulator shut down")
            self.get_logger().error(f"ExecuteTrajectory failed internally: {e!r}")
            try:
                gh.abort()
            except Exception:
                pass
            return self._result(ErrorCode.INTERNAL_ERROR, f"internal error: {e!r}")
        finally:
            with self._lock:
                self._busy = self._stopping.is_set()
            self._running.clear()

    def _prepare(self, goal: ExecuteTrajectory.Goal) -> GoalPlan:
        """Validate a goal against the current state, outside the lock so /joint_states keeps
        publishing. Safe: this goal holds ``_busy``, so no trajectory runs and no reset swaps
        the state until it ends; the tick only reads the state then. Raises ``SimError``."""
        check_point_count(len(goal.trajectory.points))
        points = [RawPoint(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9,
                           p.positions, p.velocities) for p in goal.trajectory.points]
        with self._lock:
            state = self._state
        return state.prepare(list(goal.trajectory.joint_names), points, goal.hand_preshape,
                             goal.object_name, int(goal.coupling), goal.start_tolerance_rad,
                             goal.object_theta_rad,
                             (list(goal.hand_target.name), list(goal.hand_target.position)))

    def _run(self, gh: ServerGoalHandle) -> ExecuteTrajectory.Result:
        goal: ExecuteTrajectory.Goal = gh.request
        names = list(goal.trajectory.joint_names)
        arm = list(self._state.limits.joint_names)
        try:
            plan = self._prepare(goal)
        except SimError as error:
            self.get_logger().warning(f"aborting goal: error {int(error.code)} "
                                      f"{error.code.name}: {error.message}")
            gh.abort()
            return self._result(error.code, error.message)
        with self._lock:
            self._state.apply(plan)
            # as joint_trajectory_controller: a future header.stamp is the start time
            stamp = goal.trajectory.header.stamp
            self._t_start_ns = max(self.get_clock().now().nanoseconds,
                                   stamp.sec * 1_000_000_000 + stamp.nanosec)
        self._publish_markers()
        order = [arm.index(n) for n in names] if sorted(names) == sorted(arm) else list(range(7))
        while True:
            if self._stopping.is_set():
                with self._lock:
                    self._state.hold()
                gh.abort()
                return self._result(ErrorCode.EXECUTION_FAILED, "the simulator is shutting down")
            if gh.is_cancel_requested:
                with self._lock:
                    self._state.hold()
                gh.canceled()
                self.get_logger().info("goal canceled: the arm holds its current position")
                return self._result(ErrorCode.CANCELED, "canceled by the client")
            with self._lock:
                done = not self._state.moving
                feedback = self._feedback(order)
            self._feedback_pub.publish(gh, feedback)
            if done:
                break
            with self._tick_done:
                self._tick_done.wait(timeout=self._period_s)
        gh.succeed()
        return self._result(ErrorCode.SUCCESS, "")


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM (exit code 0); exit code 2 on bad parameters."""
    return run_nodes(
        [WamSimNode], args, report_bad_args=print_error("wam_sim: cannot start: "),
        report_bad_config=lambda err: rclpy.logging.get_logger("wam_sim").error(
            f"bad configuration: {err}"))


if __name__ == "__main__":
    sys.exit(main())
