"""Keep-upright constraint on a held object (paper Section III-C) and CBiRRT on it.

The object is fixtured in the hand: ``T_world_object(q) = T_world_grasp(q) @ T_grasp_object``.
Its tilt is the angle between the object's z axis and world z (roll and pitch combined; yaw is
free)::

    z_o(q)   = R_world_grasp(q) @ R_grasp_object @ e_z
    tilt(q)  = acos(z_o . e_z)                                       [rad]

The constraint in Berenson's TSR-distance style is zero on the whole allowed set and grows
outside it, so that a projection only moves configurations that are outside (CBiRRT)::

    f(q) = max(0, tilt(q) - tol_inner),   tol_inner = tol * (1 - margin)

Jacobian: the object turns with the grasp frame's world angular velocity w = J_w(q) dq (the
angular rows of the LOCAL_WORLD_ALIGNED frame Jacobian), dz_o = w x z_o, hence
``d(z_o . e_z) = w . (z_o x e_z)`` and ``d tilt = -(z_o x e_z)/|z_o x e_z| . w``: the gradient is
the unit tilt axis times J_w, well defined wherever tilt > 0 (in particular wherever f > 0).
The margin keeps projected configurations strictly inside ``tol``, so that short straight
joint-space segments between them stay within ``tol`` too.

Projection leaves out joints that would cross a limit, because the grasp configurations the
payload metric picks often sit at a wrist limit. :func:`vertical_lift` is the straight lift
(orientation held) at either end of a transport; the planner on this set is :mod:`.cbirrt`.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from wam_description.models import WamModel

from pregrasp_planner.kinematics.forward import GraspFrameFK

__all__ = ["UprightConstraint", "tilt_of_pose", "vertical_lift", "Valid"]

FloatArray = NDArray[np.float64]
Valid = Callable[[np.ndarray], bool]


def tilt_of_pose(T_world_object: np.ndarray) -> float:
    """Angle [rad] between the z axis of a pose (4x4 or 3x3 rotation) and world z."""
    R = np.asarray(T_world_object, dtype=float)[:3, :3]
    return float(math.acos(min(1.0, max(-1.0, R[2, 2]))))


class UprightConstraint:
    """Tilt of a held object, its excess over the tolerance, Jacobians and projection.

    Not thread-safe (keeps a pinocchio Data); make one per thread.

    Args:
        wam: robot model (its 7-DoF ``model`` and grasp frame are used).
        T_grasp_object: 4x4 pose of the object in the grasp frame (only the rotation matters).
        tolerance_rad: allowed tilt tol, in (0, pi/2).
        margin: fraction of tol kept free by projection (tol_inner = tol (1 - margin)), [0, 1).
    """

    def __init__(self, wam: WamModel, T_grasp_object: np.ndarray, tolerance_rad: float,
                 margin: float = 0.15) -> None:
        if not 0.0 < tolerance_rad < 0.5 * math.pi:
            raise ValueError(f"tolerance_rad must be in (0, pi/2), got {tolerance_rad}")
        if not 0.0 <= margin < 1.0:
            raise ValueError(f"margin must be in [0, 1), got {margin}")
        self.wam = wam
        self.model = wam.model
        self.data = self.model.createData()
        self.frame_id = self.model.getFrameId(WamModel.GRASP_FRAME)
        self.R_grasp_object = np.array(T_grasp_object, dtype=float)[:3, :3]
        self.tolerance_rad = float(tolerance_rad)
        self.tolerance_inner_rad = float(tolerance_rad) * (1.0 - margin)
        self.q_lower = np.asarray(wam.q_lower, dtype=float)
        self.q_upper = np.asarray(wam.q_upper, dtype=float)

    # -------------------------------------------------------------- kinematics
    def object_z(self, q: np.ndarray) -> FloatArray:
        """World direction (3,) of the object's z axis at configuration q (7,) [rad]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.frame_id].rotation @ self.R_grasp_object[:, 2]

    def tilt(self, q: np.ndarray) -> float:
        """Tilt [rad] of the held object at q."""
        z = self.object_z(q)
        return float(math.acos(min(1.0, max(-1.0, z[2]))))

    def tilt_and_gradient(self, q: np.ndarray) -> tuple[float, FloatArray]:
        """(tilt [rad], d tilt / dq (7,) [rad/rad]); the gradient is 0 at tilt = 0, where the
        tilt is not differentiable (it is a cone apex), which only matters for f's interior."""
        pin.computeJointJacobians(self.model, self.data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(self.model, self.data)
        # Scalars, not small arrays: this runs ~3 times per projection, ~20 000 projections
        # in a transport query, and numpy's per-call cost on 3-vectors was most of it.
        zx, zy, zz = (self.data.oMf[self.frame_id].rotation @ self.R_grasp_object[:, 2]).tolist()
        tilt = math.acos(min(1.0, max(-1.0, zz)))
        s = math.sqrt(zy * zy + zx * zx)  # |z x e_z|, z x e_z = (zy, -zx, 0)
        if s < 1e-12:
            return tilt, np.zeros(self.model.nv)
        J_w = pin.getFrameJacobian(self.model, self.data, self.frame_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:5]
        return tilt, J_w[1] * (zx / s) - J_w[0] * (zy / s)

    # -------------------------------------------------------------- constraint
    def excess(self, q: np.ndarray) -> float:
        """f(q) = max(0, tilt - tol_inner) [rad]: zero inside the (inner) tolerance."""
        return max(0.0, self.tilt(q) - self.tolerance_inner_rad)

    def excess_and_jacobian(self, q: np.ndarray) -> tuple[float, FloatArray]:
        """(f(q), df/dq (7,)): the Jacobian is zero where f = 0."""
        tilt, grad = self.tilt_and_gradient(q)
        f = tilt - self.tolerance_inner_rad
        if f <= 0.0:
            return 0.0, np.zeros_like(grad)
        return f, grad

    def satisfied(self, q: np.ndarray) -> bool:
        """Whether the object tilt at q is within the full tolerance tol."""
        return self.tilt(q) <= self.tolerance_rad

    def project(self, q: np.ndarray, max_iterations: int = 20, damping: float = 1e-6,
                max_step_rad: float = 0.2) -> FloatArray | None:
        """Move q onto the set tilt <= tol_inner (+1e-9) by damped Gauss-Newton steps
        ``dq = -J^T f / (J J^T + damping)`` (minimum-norm for a 1-row J), each capped at
        ``max_step_rad`` (max-norm) and clamped to the joint limits. Returns a new array, or
        None if it did not converge. A q already inside is returned unchanged (copied)."""
        lo, hi = self.q_lower, self.q_upper
        q = np.minimum(np.maximum(np.array(q, dtype=float), lo), hi)  # np.clip, cheaper
        for _ in range(max_iterations):
            f, J = self.excess_and_jacobian(q)
            if f <= 1e-9:
                return q
            # A joint whose step would cross its limit is left out and the step recomputed:
            # the grasp configurations the payload metric picks often sit at a wrist limit,
            # where a plain (clipped) Gauss-Newton step would stall. (A joint with J = 0 does
            # not move, so it cannot cross.)
            for _ in range(3):
                dq = J * (-f / (float(J @ J) + damping))
                q_new = q + dq
                out = (q_new < lo) | (q_new > hi)
                if not out.any():
                    break
                J = np.where(out, 0.0, J)
            peak = float(np.max(np.abs(dq)))
            if peak > max_step_rad:
                q_new = q + dq * (max_step_rad / peak)
            q = np.minimum(np.maximum(q_new, lo), hi)
        return q if self.excess(q) <= 1e-9 else None


# ================================================== motions that keep the grasp upright
def _track(model: pin.Model, data: pin.Data, fid: int, q: np.ndarray, target: pin.SE3,
           lo: np.ndarray, hi: np.ndarray) -> FloatArray | None:
    """Damped least-squares IK from q to the grasp-frame pose ``target``; a joint whose step
    would leave its limits is frozen and the step recomputed (the redundancy works around it).
    None if it does not converge to 1e-7."""
    q = q.copy()
    for _ in range(20):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        err = pin.log6(data.oMf[fid].actInv(target)).vector  # in the grasp frame
        if np.linalg.norm(err) < 1e-7:
            return q
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
        free = np.ones(len(q), dtype=bool)
        for _ in range(3):
            Jf = J * free
            dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + 1e-8 * np.eye(6), err)
            out = free & ((q + dq < lo) | (q + dq > hi))
            if not out.any():
                break
            free &= ~out
        q = np.clip(q + dq, lo, hi)
    return None


def vertical_lift(wam: WamModel, q: np.ndarray, height_m: float, step_m: float,
                  is_valid: Valid, max_step_rad: float) -> FloatArray:
    """Joint path (k, 7) from q raising the grasp frame straight up by up to ``height_m``,
    orientation held (Cartesian steps <= ``step_m``, halved where a joint would move more than
    ``max_step_rad``). Stops early (possibly k = 1) where the IK fails, the step falls below
    0.5 mm (e.g. a wrist limit), or a point is invalid."""
    fk = GraspFrameFK(wam.model)
    model, data, fid = fk.model, fk.data, fk.frame_id
    lo, hi = np.asarray(wam.q_lower), np.asarray(wam.q_upper)
    q = np.array(q, dtype=float)
    T0 = fk.T_world_grasp(q)
    path, z, dz = [q.copy()], 0.0, step_m
    while z < height_m - 1e-9 and dz >= 5e-4:
        dz = min(dz, height_m - z)
        target = pin.SE3(T0[:3, :3], T0[:3, 3] + np.array([0.0, 0.0, z + dz]))
        qk = _track(model, data, fid, q, target, lo, hi)
        if qk is None or float(np.max(np.abs(qk - q))) > max_step_rad:
            dz *= 0.5
            continue
        if not is_valid(qk):
            break
        q, z, dz = qk, z + dz, min(step_m, 2.0 * dz)
        path.append(q.copy())
    return np.array(path)
