"""ROS-free core of the kinematic simulator: joint state, goals, object coupling.

Units: rad, rad/s, s, m. Poses are 4x4 arrays ``T_a_b`` (frame b in frame a), world z up.
Trajectories are checked by `wam_sim.trajectory_validation` before they become active.

The arm follows a validated trajectory perfectly (a kinematic simulator: desired == actual).
The hand jumps to its preshape. Each scene object is in one of three couplings:

- ``free``: the object stays where it is.
- ``caged`` (pre-grasp rotation): the object turns about the vertical axis through its pivot,
  following the hand. With ``phi`` the atan2 angle of the grasp-frame position about that axis
  (world xy, measured from the pivot), ``theta = theta_at_cage_start + (phi - phi_at_cage_start)``,
  and the pose is the cage-start pose rotated about the pivot axis by the same change. ``phi`` is
  unwrapped step by step, so a sweep through +-pi (or several turns) keeps counting; while the
  grasp point is within 1e-4 m of the axis its angle is undefined and the object holds still.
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
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from wam_description.error_codes import ErrorCode
from wam_description.scene.geometry import wrap_angle
from wam_sim.trajectory_validation import (DEFAULT_START_TOLERANCE_RAD, MAX_START_TOLERANCE_RAD,
                                          ArmLimits, RawPoint, SimError, Trajectory, arm_limits,
                                          validate_trajectory)

FloatArray = NDArray[np.float64]

_AXIS_EPS_M = 1e-4              # grasp point this close to the pivot axis: angle undefined
MAX_COUPLING_DISTANCE_M = 0.05  # caging/fixturing: grasp frame to the handle's axis segment


class CouplingRequest(IntEnum):
    """Mirror of the ``COUPLING_*`` constants of ``ExecuteTrajectory.action``."""

    KEEP = 0
    FREE = 1
    CAGED = 2
    FIXTURED = 3


FREE, CAGED, FIXTURED = "free", "caged", "fixtured"
_COUPLING_NAMES = {CouplingRequest.FREE: FREE, CouplingRequest.CAGED: CAGED,
                   CouplingRequest.FIXTURED: FIXTURED}


def _rot_about_z_axis(xy: FloatArray, angle: float) -> FloatArray:
    """World transform rotating by ``angle`` (rad) about the vertical line through ``xy`` (m)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = xy - T[:2, :2] @ xy
    return T


# ----------------------------------------------------------------------------- objects

@dataclass(frozen=True)
class ObjectSpec:
    """A scene object at start-up: its pose (world) and the pivot axis through it.

    ``pivot_xy_world`` (m) is where the vertical pivot axis meets the world xy plane;
    ``theta_rad`` is the object's yaw about that axis in ``T_world_object``;
    ``handle_ends_in_object`` (2, 3) (m, object frame) are the ends of the handle's axis.
    """

    name: str
    T_world_object: FloatArray
    pivot_xy_world: FloatArray
    theta_rad: float
    handle_ends_in_object: FloatArray


@dataclass
class ObjectState:
    """Live state of one object (see the module docstring for the coupling rules)."""

    name: str
    T_world_object: FloatArray
    theta_rad: float
    pivot_in_object: FloatArray          # a point of the pivot axis, object frame (m)
    handle_ends_in_object: FloatArray    # (2, 3) ends of the handle's axis, object frame (m)
    coupling: str = FREE
    _T_ref: FloatArray = field(default_factory=lambda: np.eye(4))   # pose when coupling began
    _theta_ref: float = 0.0
    _phi_prev: float | None = None       # caged: last grasp-point angle about the axis (rad)
    _delta: float = 0.0                  # caged: unwrapped angle change since caging (rad)
    _T_hand_object: FloatArray = field(default_factory=lambda: np.eye(4))

    def pivot_xy_world(self) -> FloatArray:
        """Where the pivot axis currently is (m, world xy)."""
        return (self.T_world_object @ np.append(self.pivot_in_object, 1.0))[:2]

    def hand_to_handle_m(self, T_world_hand: FloatArray) -> float:
        """Distance (m) from the grasp frame's origin to the handle's axis segment."""
        p = (np.linalg.inv(self.T_world_object) @ np.append(T_world_hand[:3, 3], 1.0))[:3]
        a, b = self.handle_ends_in_object
        ab = b - a
        s = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
        return float(np.linalg.norm(p - (a + s * ab)))

    def _hand_angle(self, T_world_hand: FloatArray) -> float | None:
        """atan2 angle (rad) of the hand position about the pivot axis; None on the axis."""
        rel = T_world_hand[:2, 3] - self.pivot_xy_world()
        return math.atan2(rel[1], rel[0]) if math.hypot(rel[0], rel[1]) >= _AXIS_EPS_M else None

    def couple(self, coupling: str, T_world_hand: FloatArray) -> None:
        """Switch coupling, capturing the references the new coupling measures from."""
        self.coupling = coupling
        self._T_ref = self.T_world_object.copy()
        self._theta_ref = self.theta_rad
        self._delta = 0.0
        self._phi_prev = None
        if coupling == CAGED:
            self._phi_prev = self._hand_angle(T_world_hand)
        elif coupling == FIXTURED:
            self._T_hand_object = np.linalg.inv(T_world_hand) @ self.T_world_object

    def follow(self, T_world_hand: FloatArray) -> bool:
        """Move with the hand according to the coupling; True if the pose changed."""
        if self.coupling == CAGED:
            phi, prev = self._hand_angle(T_world_hand), self._phi_prev
            self._phi_prev = phi
            # on the axis the angle is undefined: restart measuring once the hand is off it
            if phi is None or prev is None or phi == prev:
                return False
            self._delta += float(wrap_angle(phi - prev))
            pivot = (self._T_ref @ np.append(self.pivot_in_object, 1.0))[:2]
            self.T_world_object = _rot_about_z_axis(pivot, self._delta) @ self._T_ref
            self.theta_rad = self._theta_ref + self._delta
            return True
        if self.coupling == FIXTURED:
            T = T_world_hand @ self._T_hand_object
            changed = not np.array_equal(T, self.T_world_object)
            # theta = world yaw of the object x axis (as for T_world_object(theta)), unwrapped
            self.theta_rad += float(wrap_angle(math.atan2(T[1, 0], T[0, 0]) - self.theta_rad))
            self.T_world_object = T
            return changed
        return False


# ----------------------------------------------------------------------------- simulator

@dataclass(frozen=True)
class GoalPlan:
    """A validated goal: what to apply before moving and the trajectory (None: no motion)."""

    hand_preshape: str
    object_name: str
    coupling: CouplingRequest
    trajectory: Trajectory | None


class SimState:
    """Arm + hand joint state, the active trajectory and the objects. Not thread-safe.

    Args:
        limits: arm joint names and limits.
        hand_joint_names: the 8 hand joint names, in the order of the preshape vectors.
        hand_preshapes: preshape name -> hand joint positions (rad).
        fk_hand: q_arm (rad, 7) -> T_world_hand (the grasp frame).
        objects: the scene objects at start-up.
        q_initial: arm start (rad); must be within limits.
        preshape_initial: the hand's start preshape.
    """

    def __init__(self, limits: ArmLimits, hand_joint_names: Sequence[str],
                 hand_preshapes: Mapping[str, FloatArray],
                 fk_hand: Callable[[FloatArray], FloatArray], objects: Sequence[ObjectSpec],
                 q_initial: FloatArray, preshape_initial: str = "open") -> None:
        self.limits = limits
        self.hand_joint_names = tuple(hand_joint_names)
        self.hand_preshapes = {k: np.asarray(v, dtype=float) for k, v in hand_preshapes.items()}
        self._fk = fk_hand
        self.q = np.array(q_initial, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.hand_preshape = preshape_initial
        self.hand_q = self.hand_preshapes[preshape_initial].copy()
        self.objects: dict[str, ObjectState] = {}
        for o in objects:
            T = np.asarray(o.T_world_object, dtype=float)
            axis_pt = np.array([o.pivot_xy_world[0], o.pivot_xy_world[1], T[2, 3], 1.0])
            self.objects[o.name] = ObjectState(
                o.name, T.copy(), float(o.theta_rad), (np.linalg.inv(T) @ axis_pt)[:3],
                np.asarray(o.handle_ends_in_object, dtype=float).reshape(2, 3))
        self.trajectory: Trajectory | None = None
        self.objects_version = 0   # bumped whenever an object moves or changes coupling

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All 15 joint names: arm, then hand."""
        return self.limits.joint_names + self.hand_joint_names

    def positions(self) -> FloatArray:
        """All 15 joint positions (rad), in ``joint_names`` order."""
        return np.concatenate([self.q, self.hand_q])

    def velocities(self) -> FloatArray:
        """All 15 joint velocities (rad/s); the hand changes preshape instantly, so 0."""
        return np.concatenate([self.qd, np.zeros(len(self.hand_q))])

    def hand_pose(self) -> FloatArray:
        """T_world_hand (grasp frame) at the current arm configuration."""
        return self._fk(self.q)

    def prepare(self, joint_names: Sequence[str], points: Sequence[RawPoint], hand_preshape: str,
                object_name: str, coupling: int, start_tolerance_rad: float) -> GoalPlan:
        """Validate a whole ExecuteTrajectory goal against the current state; no side effects.

        ``start_tolerance_rad == 0`` means the default; at most ``MAX_START_TOLERANCE_RAD``.
        Raises ``SimError``.
        """
        if hand_preshape and hand_preshape not in self.hand_preshapes:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"unknown hand_preshape {hand_preshape!r}; valid: "
                           f"{sorted(self.hand_preshapes)} or '' to keep")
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
        if not points:
            if not hand_preshape and coupling == CouplingRequest.KEEP:
                raise SimError(ErrorCode.INVALID_GOAL,
                               "empty goal: no trajectory points, no hand_preshape and no "
                               "coupling change")
            return GoalPlan(hand_preshape, object_name, CouplingRequest(coupling), None)
        traj = validate_trajectory(joint_names, points, self.q, self.qd, self.limits, tol)
        return GoalPlan(hand_preshape, object_name, CouplingRequest(coupling), traj)

    def _check_hand_holds(self, object_name: str, coupling: CouplingRequest) -> None:
        """INVALID_GOAL unless the grasp frame is at the object's handle (see the module doc)."""
        d_m = self.objects[object_name].hand_to_handle_m(self.hand_pose())
        if d_m > MAX_COUPLING_DISTANCE_M:
            raise SimError(ErrorCode.INVALID_GOAL,
                           f"coupling {coupling.name.lower()} needs the hand at {object_name!r}'s "
                           f"handle: the grasp frame is {d_m:.3f} m from it, over "
                           f"MAX_COUPLING_DISTANCE_M = {MAX_COUPLING_DISTANCE_M} m")

    def apply(self, plan: GoalPlan) -> None:
        """Apply the preshape and coupling of ``plan`` and make its trajectory active."""
        if plan.hand_preshape:
            self.hand_preshape = plan.hand_preshape
            self.hand_q = self.hand_preshapes[plan.hand_preshape].copy()
        if plan.coupling != CouplingRequest.KEEP:
            self.objects[plan.object_name].couple(_COUPLING_NAMES[plan.coupling], self.hand_pose())
            self.objects_version += 1
        self.trajectory = plan.trajectory

    def advance(self, t_s: float) -> bool:
        """Move the arm to the active trajectory at ``t_s`` (s since it started).

        Returns True when there is no active trajectory or it has ended (then it is cleared).
        """
        if self.trajectory is None:
            return True
        q, qd = self.trajectory.sample(t_s)
        done = t_s >= self.trajectory.duration_s
        self._set_arm(q, qd)
        if done:
            self.trajectory = None
        return done

    def hold(self) -> None:
        """Stop where the arm is now (cancel): drop the trajectory, zero the velocity."""
        self.trajectory = None
        self._set_arm(self.q, np.zeros_like(self.q))

    def _set_arm(self, q: FloatArray, qd: FloatArray) -> None:
        self.q, self.qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        coupled = [o for o in self.objects.values() if o.coupling != FREE]
        if coupled:
            T_hand = self.hand_pose()
            if any([o.follow(T_hand) for o in coupled]):
                self.objects_version += 1


def _handle_ends(handle: Any) -> FloatArray:
    """(2, 3) ends (m, object frame) of a handle primitive's axis: its z for a cylinder or
    capsule, its longest side for a box, its centre (twice) for a sphere."""
    T = handle.T_object_prim
    if handle.kind in ("cylinder", "capsule"):
        half = 0.5 * handle.length * T[:3, 2]
    elif handle.kind == "box":
        k = int(np.argmax(handle.dims))
        half = 0.5 * handle.dims[k] * T[:3, k]
    else:
        half = np.zeros(3)
    return np.array([T[:3, 3] - half, T[:3, 3] + half])


def build_sim_state(wam: Any, scene: Any, q_initial: Sequence[float] | None = None) -> SimState:
    """A ``SimState`` for a ``WamModel`` (built with the scene's base pose) and a ``Scene``.

    The hand pose is the grasp frame by Pinocchio FK on the 7-DoF arm model; objects start at
    their presented orientation. ``q_initial`` defaults to ``wam.q_home``.
    """
    import pinocchio as pin

    from wam_description.models import GRASP_FRAME

    model = wam.model
    data = model.createData()
    fid = model.getFrameId(GRASP_FRAME)

    def fk_hand(q: FloatArray) -> FloatArray:
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        return data.oMf[fid].homogeneous.copy()

    objects = [ObjectSpec(o.name, np.asarray(o.T_world_object(o.theta_initial_rad)),
                          np.asarray(o.pivot_xy_world, dtype=float), float(o.theta_initial_rad),
                          _handle_ends(o.handle_primitive))
               for o in scene.objects.values()]
    q0 = wam.q_home if q_initial is None else q_initial
    # preshapes are joint-name -> angle mappings; the state keeps them as hand-order vectors
    shapes = {k: np.array([wam.hand_q(k)[n] for n in wam.hand_joint_names])
              for k in wam.hand_preshapes}
    return SimState(arm_limits(wam), wam.hand_joint_names, shapes, fk_hand, objects,
                    np.asarray(q0, dtype=float))
