"""ROS-free core of the kinematic simulator: joint state, goals, object coupling.

Units: rad, rad/s, s, m. Poses are 4x4 arrays ``T_a_b`` (frame b in frame a), world z up.
Trajectories are checked by `wam_sim.trajectory_validation` before they become active.

The arm follows a validated trajectory perfectly (a kinematic simulator: desired == actual).
The hand moves to a new preshape (or a goal's hand target: a grasp's fingers where they stop
on the object) along a straight line in joint space at the fingers' speed
limit (``hand_v_max_rad_s``, the slowest-moving joint sets the time: the BarrettHand's fingers
take about 0.9 s from open to closed), before the arm trajectory starts; a change to ``free``
happens before it (a release lets go, then opens), ``caged`` and ``fixtured`` after it (a grasp
closes, then holds). Each scene object is in one of three couplings:

- ``free``: the object stays where it is.
- ``caged`` (pre-grasp rotation): the object turns about the vertical axis through its pivot,
  following the hand. With ``phi`` the atan2 angle of the grasp-frame position about that axis
  (world xy, measured from the pivot), ``theta = theta_at_cage_start + (phi - phi_at_cage_start)``,
  and the pose is the cage-start pose rotated about the pivot axis by the same change. ``phi`` is
  unwrapped step by step, so a sweep through +-pi (or several turns) keeps counting; while the
  grasp point is within 1e-4 m of the axis its angle is undefined and the object holds still.
  A goal may instead give the object's planned yaw at every trajectory point (the rotation
  planner's path of object and hand together): the object then follows that yaw in time (linear
  between points), so it ends where the plan says; the goal is refused unless the yaw starts at
  the object's own and the hand is at the handle at every point.
- ``fixtured`` (after closing): ``T_world_object = T_world_hand @ T_hand_object`` with
  ``T_hand_object`` captured when fixturing began (hand = the grasp frame). ``theta`` is the
  world yaw of the object's x axis (as in ``ObjectModel.T_world_object(theta)``), unwrapped.

Caging and fixturing need the hand at the handle: the grasp frame's origin within
``MAX_COUPLING_DISTANCE_M`` of the handle's axis segment, else the goal is refused (a hand that
is not holding the object cannot carry it; every grasp and caging pose of the packaged scenes
is within 0.01 m of that segment).

Releasing (``free``) leaves the object at its current pose; its pivot axis moves with it (the
pivot is fixed in the object frame), so an object put down elsewhere can be caged again there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from wam_description.error_codes import ErrorCode
from wam_description.scene.geometry import wrap_angle
from wam_sim.sim_objects import CAGED, FIXTURED, FREE, ObjectSpec, ObjectState, handle_ends
from wam_sim.trajectory_validation import (DEFAULT_START_TOLERANCE_RAD, MAX_START_TOLERANCE_RAD,
                                          ArmLimits, RawPoint, SimError, Trajectory, arm_limits,
                                          validate_trajectory)

FloatArray = NDArray[np.float64]

MAX_COUPLING_DISTANCE_M = 0.05  # caging/fixturing: grasp frame to the handle's axis segment
# A planned caging turn must start at the object's yaw: the orchestrator plans from the yaw the
# simulator reports, so anything more is a plan for another state.
PLANNED_THETA_START_TOL_RAD = 1e-3


class CouplingRequest(IntEnum):
    """Mirror of the ``COUPLING_*`` constants of ``ExecuteTrajectory.action``."""

    KEEP = 0
    FREE = 1
    CAGED = 2
    FIXTURED = 3


_COUPLING_NAMES = {CouplingRequest.FREE: FREE, CouplingRequest.CAGED: CAGED,
                   CouplingRequest.FIXTURED: FIXTURED}


__all__ = ["CAGED", "FIXTURED", "FREE", "CouplingRequest", "GoalPlan", "ObjectSpec",
           "ObjectState", "SimState", "build_sim_state", "MAX_COUPLING_DISTANCE_M",
           "PLANNED_THETA_START_TOL_RAD"]


@dataclass(frozen=True)
class GoalPlan:
    """A validated goal: the hand preshape and coupling to apply, the arm trajectory (None:
    no arm motion) and, for a planned caging turn, the object's yaw at each of the
    trajectory's points (rad, continuous from the object's yaw now)."""

    hand_preshape: str
    object_name: str
    coupling: CouplingRequest
    trajectory: Trajectory | None
    object_thetas: FloatArray | None = None
    hand_target: FloatArray | None = None  # hand joints (rad, hand order) instead of a preshape


@dataclass
class _Motion:
    """The active goal's motion: the hand from ``hand_from`` to ``hand_to`` over
    ``hand_s`` [s], then ``coupling`` (caged/fixtured) takes hold, then the arm trajectory."""

    hand_from: FloatArray
    hand_to: FloatArray
    hand_s: float
    coupling: CouplingRequest
    plan: GoalPlan
    hand_done: bool = False

    @property
    def duration_s(self) -> float:
        traj = self.plan.trajectory
        return self.hand_s + (traj.duration_s if traj is not None else 0.0)


class SimState:
    """Arm + hand joint state, the active trajectory and the objects. Not thread-safe.

    Args:
        limits: arm joint names and limits.
        hand_joint_names: the 8 hand joint names, in the order of the preshape vectors.
        hand_preshapes: preshape name -> hand joint positions (rad).
        hand_v_max_rad_s: the fingers' joint speed limit (rad/s); preshape changes move at it.
        fk_hand: q_arm (rad, 7) -> T_world_hand (the grasp frame).
        objects: the scene objects at start-up.
        q_initial: arm start (rad); must be within limits.
        preshape_initial: the hand's start preshape.
        hand_limits_rad: (lower, upper) of the hand joints (rad, hand order): the range a goal's
            hand target must be in (None: any finite angles).
    """

    def __init__(self, limits: ArmLimits, hand_joint_names: Sequence[str],
                 hand_preshapes: Mapping[str, FloatArray],
                 fk_hand: Callable[[FloatArray], FloatArray], objects: Sequence[ObjectSpec],
                 q_initial: FloatArray, preshape_initial: str = "open",
                 hand_v_max_rad_s: float = 2.0,
                 hand_limits_rad: tuple[FloatArray, FloatArray] | None = None) -> None:
        if not (math.isfinite(hand_v_max_rad_s) and hand_v_max_rad_s > 0.0):
            raise ValueError(f"hand_v_max_rad_s must be > 0, got {hand_v_max_rad_s}")
        self.limits = limits
        self.hand_v_max_rad_s = float(hand_v_max_rad_s)
        self.hand_joint_names = tuple(hand_joint_names)
        self.hand_preshapes = {k: np.asarray(v, dtype=float) for k, v in hand_preshapes.items()}
        self.hand_limits_rad = None if hand_limits_rad is None else \
            (np.asarray(hand_limits_rad[0], dtype=float), np.asarray(hand_limits_rad[1], dtype=float))
        self._fk = fk_hand
        self.q = np.array(q_initial, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.hand_preshape = preshape_initial
        self.hand_q = self.hand_preshapes[preshape_initial].copy()
        self.hand_qd = np.zeros_like(self.hand_q)
        self.objects: dict[str, ObjectState] = {}
        for o in objects:
            T = np.asarray(o.T_world_object, dtype=float)
            axis_pt = np.array([o.pivot_xy_world[0], o.pivot_xy_world[1], T[2, 3], 1.0])
            self.objects[o.name] = ObjectState(
                o.name, T.copy(), float(o.theta_rad), (np.linalg.inv(T) @ axis_pt)[:3],
                np.asarray(o.handle_ends_in_object, dtype=float).reshape(2, 3))
        self.trajectory: Trajectory | None = None   # the arm's, while it runs
        self._motion: _Motion | None = None
        self.objects_version = 0   # bumped whenever an object moves or changes coupling

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All 15 joint names: arm, then hand."""
        return self.limits.joint_names + self.hand_joint_names

    def positions(self) -> FloatArray:
        """All 15 joint positions (rad), in ``joint_names`` order."""
        return np.concatenate([self.q, self.hand_q])

    def velocities(self) -> FloatArray:
        """All 15 joint velocities (rad/s), the hand's while it moves between preshapes."""
        return np.concatenate([self.qd, self.hand_qd])

    @property
    def moving(self) -> bool:
        """A goal's hand or arm motion is under way."""
        return self._motion is not None

    @property
    def motion_duration_s(self) -> float:
        """Duration [s] of the active goal's motion (hand, then arm); 0 when none."""
        return 0.0 if self._motion is None else self._motion.duration_s

    def hand_pose(self) -> FloatArray:
        """T_world_hand (grasp frame) at the current arm configuration."""
        return self._fk(self.q)

    def prepare(self, joint_names: Sequence[str], points: Sequence[RawPoint], hand_preshape: str,
                object_name: str, coupling: int, start_tolerance_rad: float,
                object_thetas: Sequence[float] = (),
                hand_target: tuple[Sequence[str], Sequence[float]] = ((), ())) -> GoalPlan:
        """Validate a whole ExecuteTrajectory goal against the current state; no side effects.

        ``start_tolerance_rad == 0`` means the default; at most ``MAX_START_TOLERANCE_RAD``.
        ``object_thetas``: caged only, the object's planned yaw at each point (module doc).
        ``hand_target``: (joint names, angles [rad]) of every hand joint, instead of a preshape
        (a grasp's fingers where they stop on the object); both empty: none.
        Raises ``SimError``.
        """
        if hand_preshape and hand_preshape not in self.hand_preshapes:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"unknown hand_preshape {hand_preshape!r}; valid: "
                           f"{sorted(self.hand_preshapes)} or '' to keep")
        target = self._hand_target(*hand_target)
        if target is not None and hand_preshape:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"a goal gives either hand_preshape ({hand_preshape!r}) or a hand "
                           "target, not both")
        if coupling not in set(int(c) for c in CouplingRequest):
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"coupling {coupling} is not one of 0 (keep), 1 (free), 2 (caged), "
                           "3 (fixtured)")
        if object_name and object_name not in self.objects:
            raise SimError(ErrorCode.UNKNOWN_OBJECT,
                           f"unknown object {object_name!r}; scene objects: {sorted(self.objects)}")
        if coupling != CouplingRequest.KEEP and not object_name:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"coupling {coupling} needs an object_name")
        if coupling in (CouplingRequest.CAGED, CouplingRequest.FIXTURED):
            self._check_hand_holds(object_name, CouplingRequest(coupling))
        tol = float(start_tolerance_rad)
        if not math.isfinite(tol) or not 0.0 <= tol <= MAX_START_TOLERANCE_RAD:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"start_tolerance_rad {tol} must be in [0, MAX_START_TOLERANCE_RAD = "
                           f"{MAX_START_TOLERANCE_RAD}] rad (0 = default "
                           f"{DEFAULT_START_TOLERANCE_RAD})")
        tol = tol or DEFAULT_START_TOLERANCE_RAD
        if len(object_thetas) and (coupling != CouplingRequest.CAGED or not points):
            raise SimError(ErrorCode.INVALID_GOAL,
                           "object_theta_rad is for a caged trajectory (coupling 2 with points)")
        if not points:
            if not hand_preshape and target is None and coupling == CouplingRequest.KEEP:
                raise SimError(ErrorCode.INVALID_GOAL,
                               "empty goal: no trajectory points, no hand_preshape or hand "
                               "target and no coupling change")
            return GoalPlan(hand_preshape, object_name, CouplingRequest(coupling), None,
                            hand_target=target)
        traj = validate_trajectory(joint_names, points, self.q, self.qd, self.limits, tol)
        thetas = self._planned_thetas(object_name, object_thetas, traj, len(points)) \
            if len(object_thetas) else None
        return GoalPlan(hand_preshape, object_name, CouplingRequest(coupling), traj, thetas,
                        target)

    def _hand_target(self, names: Sequence[str], angles: Sequence[float]) -> FloatArray | None:
        """A goal's hand target as a hand-order vector [rad], or None when it gives none;
        INVALID_GOAL unless every hand joint is named once with a finite angle in its range."""
        names, angles = list(names), [float(a) for a in angles]
        if not names and not angles:
            return None
        if len(names) != len(angles):
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"hand target: {len(names)} joint names but {len(angles)} positions")
        if sorted(names) != sorted(self.hand_joint_names):
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"hand target must name each hand joint once: "
                           f"{list(self.hand_joint_names)}; got {names}")
        by_name = dict(zip(names, angles))
        target = np.array([by_name[n] for n in self.hand_joint_names])
        if not np.all(np.isfinite(target)):
            raise SimError(ErrorCode.INVALID_GOAL, "hand target has non-finite positions")
        if self.hand_limits_rad is not None:
            lo, hi = self.hand_limits_rad
            bad = np.flatnonzero((target < lo - 1e-9) | (target > hi + 1e-9))
            if len(bad):
                i = int(bad[0])
                raise SimError(ErrorCode.INVALID_GOAL,
                               f"hand target {self.hand_joint_names[i]} = {target[i]:.4f} rad is "
                               f"outside [{lo[i]:.4f}, {hi[i]:.4f}]")
        return target

    def _planned_thetas(self, object_name: str, object_thetas: Sequence[float],
                        traj: Trajectory, n_points: int) -> FloatArray:
        """The planned yaw at each of ``traj``'s points (its prepended start included):
        INVALID_GOAL unless one finite value per goal point, starting at the object's yaw
        (within ``PLANNED_THETA_START_TOL_RAD``), with the hand at the handle at every point."""
        th = np.asarray(object_thetas, dtype=float)
        if th.shape != (n_points,) or not np.all(np.isfinite(th)):
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"object_theta_rad needs one finite value per trajectory point "
                           f"({n_points}), got {len(th)}")
        obj = self.objects[object_name]
        offset = float(wrap_angle(th[0] - obj.theta_rad))
        if abs(offset) > PLANNED_THETA_START_TOL_RAD:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"object_theta_rad starts at {math.degrees(th[0]):.3f} deg but "
                           f"{object_name!r} is at {math.degrees(obj.theta_rad):.3f} deg")
        th = th - th[0] + obj.theta_rad  # continuous from the object's own yaw
        if len(traj.times_s) == n_points + 1:  # the current state was prepended
            th = np.concatenate([[obj.theta_rad], th])
        for i, (q, theta) in enumerate(zip(traj.positions, th)):
            d_m = obj.hand_to_handle_m(self._fk(q), float(theta))
            if d_m > MAX_COUPLING_DISTANCE_M:
                raise SimError(ErrorCode.INVALID_GOAL,
                               f"at trajectory point {i} the hand is {d_m:.3f} m from "
                               f"{object_name!r}'s handle at its planned yaw "
                               f"{math.degrees(theta):.2f} deg (over MAX_COUPLING_DISTANCE_M = "
                               f"{MAX_COUPLING_DISTANCE_M} m): a caged object cannot turn there")
        return th

    def _check_hand_holds(self, object_name: str, coupling: CouplingRequest) -> None:
        """INVALID_GOAL unless the grasp frame is at the object's handle (see the module doc)."""
        d_m = self.objects[object_name].hand_to_handle_m(self.hand_pose())
        if d_m > MAX_COUPLING_DISTANCE_M:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"coupling {coupling.name.lower()} needs the hand at {object_name!r}'s "
                           f"handle: the grasp frame is {d_m:.3f} m from it, over "
                           f"MAX_COUPLING_DISTANCE_M = {MAX_COUPLING_DISTANCE_M} m")

    def apply(self, plan: GoalPlan) -> None:
        """Start ``plan``: a change to free at once, then (in :meth:`advance`) the hand's
        motion to its preshape, the caged/fixtured coupling, the arm trajectory."""
        coupling = plan.coupling
        if coupling == CouplingRequest.FREE:
            self._couple(plan.object_name, coupling)
            coupling = CouplingRequest.KEEP
        if plan.hand_target is not None:
            target = plan.hand_target
            self.hand_preshape = ""  # a shape of its own (a grasp's fingers on the object)
        elif plan.hand_preshape:
            target = self.hand_preshapes[plan.hand_preshape]
            self.hand_preshape = plan.hand_preshape
        else:
            target = self.hand_q
        hand_s = float(np.max(np.abs(target - self.hand_q), initial=0.0)) / self.hand_v_max_rad_s
        self._motion = _Motion(self.hand_q.copy(), target.copy(), hand_s, coupling, plan)
        self.trajectory = plan.trajectory
        self.advance(0.0)

    def _couple(self, object_name: str, coupling: CouplingRequest) -> None:
        self.objects[object_name].couple(_COUPLING_NAMES[coupling], self.hand_pose())
        self.objects_version += 1

    def advance(self, t_s: float) -> bool:
        """Move the hand, then the arm, to where the active goal has them at ``t_s`` (s since
        it started). Returns True when there is no active motion or it has ended (then it is
        cleared)."""
        m = self._motion
        if m is None:
            return True
        t_s = max(t_s, 0.0)  # a start stamped in the future: hold until then
        if t_s < m.hand_s:
            self.hand_q = m.hand_from + (t_s / m.hand_s) * (m.hand_to - m.hand_from)
            self.hand_qd = (m.hand_to - m.hand_from) / m.hand_s
            return False
        if not m.hand_done:
            m.hand_done = True
            self.hand_q, self.hand_qd = m.hand_to.copy(), np.zeros_like(self.hand_q)
            if m.coupling != CouplingRequest.KEEP:
                self._couple(m.plan.object_name, m.coupling)
            if m.plan.object_thetas is not None:
                self.objects[m.plan.object_name].planned = True
        traj, t_arm = m.plan.trajectory, t_s - m.hand_s
        done = traj is None or t_arm >= traj.duration_s
        if traj is not None:
            q, qd = traj.sample(t_arm)
            self._set_arm(q, qd)
            if m.plan.object_thetas is not None:
                theta = float(np.interp(t_arm, traj.times_s, m.plan.object_thetas))
                self.objects[m.plan.object_name].turn_to(theta)
                self.objects_version += 1
        if done:
            self._end_motion()
        return done

    def _end_motion(self) -> None:
        m = self._motion
        if m is not None and m.plan.object_thetas is not None:
            self.objects[m.plan.object_name].planned = False  # later motions: follow the hand
        self._motion, self.trajectory = None, None
        self.hand_qd = np.zeros_like(self.hand_q)

    def hold(self) -> None:
        """Stop where the arm and hand are now (cancel): drop the motion, zero the velocity
        (a coupling that waited for the hand does not take hold)."""
        self._end_motion()
        self._set_arm(self.q, np.zeros_like(self.q))

    def _set_arm(self, q: FloatArray, qd: FloatArray) -> None:
        self.q, self.qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        coupled = [o for o in self.objects.values() if o.coupling != FREE]
        if coupled:
            T_hand = self.hand_pose()
            if any([o.follow(T_hand) for o in coupled]):
                self.objects_version += 1


def build_sim_state(wam: Any, scene: Any, q_initial: Sequence[float] | None = None) -> SimState:
    """A ``SimState`` for a ``WamModel`` (built with the scene's base pose) and a ``Scene``.

    The hand pose is the grasp frame by Pinocchio FK on the 7-DoF arm model; objects start at
    their presented orientation. ``q_initial`` defaults to ``wam.q_home``.
    """
    import pinocchio as pin

    from wam_description.models import GRASP_FRAME
    from wam_description.models.wam_parameters import FINGER_V_MAX_RAD_S, HAND_JOINTS

    model = wam.model
    data = model.createData()
    fid = model.getFrameId(GRASP_FRAME)

    def fk_hand(q: FloatArray) -> FloatArray:
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        return data.oMf[fid].homogeneous.copy()

    objects = [ObjectSpec(o.name, np.asarray(o.T_world_object(o.theta_initial_rad)),
                          np.asarray(o.pivot_xy_world, dtype=float), float(o.theta_initial_rad),
                          handle_ends(o.handle_primitive))
               for o in scene.objects.values()]
    q0 = wam.q_home if q_initial is None else q_initial
    # preshapes are joint-name -> angle mappings; the state keeps them as hand-order vectors
    shapes = {k: np.array([wam.hand_q(k)[n] for n in wam.hand_joint_names])
              for k in wam.hand_preshapes}
    joints = {j.name: j for j in HAND_JOINTS}
    limits = (np.array([joints[n].lower_rad for n in wam.hand_joint_names]),
              np.array([joints[n].upper_rad for n in wam.hand_joint_names]))
    return SimState(arm_limits(wam), wam.hand_joint_names, shapes, fk_hand, objects,
                    np.asarray(q0, dtype=float), hand_v_max_rad_s=FINGER_V_MAX_RAD_S,
                    hand_limits_rad=limits)
