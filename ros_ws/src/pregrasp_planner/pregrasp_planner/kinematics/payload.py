"""Payload cost metric of Chang, Srinivasa, Pollard (ICRA 2010), Section IV-A, Eqs. (1)-(3).

For a unit downward force f_hat = (0, 0, -1) [N] at the grasp point (world z up)::

    tau_hat(q) = J(q)^T f_hat                       (2)   [N·m per N], J: linear rows of the grasp frame's
                                                          LOCAL_WORLD_ALIGNED Jacobian [m/rad]
    p(q)       = min_j | tau_max_j / tau_hat_j |    (3)   [N], the largest supportable load weight
    c(q)       = 1 / p(q)                           (1)   [1/N], in [0, inf]

A joint with tau_hat_j = 0 does not limit (all zero: p = inf, c = 0); p = 0 gives c = inf (no warnings).

Two refinements, both OFF by default (the paper's metric):

(i) ``subtract_gravity``: the arm and hand also weigh something. With ``g(q)`` pinocchio's generalized gravity
    (``computeGeneralizedGravity``: the joint torque that HOLDS the arm), the motor torque that statically holds
    arm + load of weight w [N] is ``tau(w) = g(q) - w tau_hat(q)`` (the load exerts ``+w tau_hat`` on the
    joints, gravity exerts ``tau_grav = -g(q)``; limits are symmetric, so ``|tau_grav + w tau_hat| <= tau_max``
    is the same condition). Solving ``|g_j - w tau_hat_j| <= tau_max_j`` for the largest w >= 0::

        p_j = (tau_max_j + sign(tau_hat_j) g_j) / |tau_hat_j|  =  (tau_max_j - sign(tau_hat_j) tau_grav_j) / |tau_hat_j|

    clamped at 0; a configuration where the arm cannot even hold itself (|g_j| > tau_max_j) gets p = 0.
(ii) ``differential_coupling``: J2/J3 and J5/J6 share two motors through cable differentials (wam.md §3), so
    besides the per-joint box ``|tau_i|/N_i + |tau_j| n_d/N_j <= 2 Tm`` must hold (N: transmission ratios,
    n_d = n3 or n6, Tm: per-motor limit). With ``tau(w)`` affine in w, ``|a| = max(a, -a)`` turns this into
    four linear inequalities per pair, each solved for w in closed form.

No ROS imports; no random numbers.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

__all__ = ["PayloadConfig", "PayloadModel", "PayloadBreakdown", "RobotLike", "STANDARD_GRAVITY_M_S2"]

FloatArray = NDArray[np.float64]
STANDARD_GRAVITY_M_S2 = 9.81  #: converts N to kg in ``payload_kg`` (the models use |g| = 9.81 m/s²)


class RobotLike(Protocol):
    """What ``PayloadModel`` reads from a ``wam_description.models.WamModel`` (any object with these attributes)."""

    model: pin.Model
    tau_peak_nm: Any  # (nv,) joint-side peak torque [N·m]
    tau_continuous_nm: Any  # (nv,) joint-side continuous torque [N·m]


@dataclass(frozen=True)
class PayloadConfig:
    """Settings of the payload metric. Defaults reproduce the paper's Eqs. (1)-(3).

    Attributes:
        grasp_frame: pinocchio frame where the load force acts.
        load_direction: unit force direction f_hat in the world (world z up) [-].
        torque_limits: 'peak' (``tau_peak_nm``) or 'continuous' (``tau_continuous_nm``) joint limits [N·m].
        subtract_gravity: refinement (i): subtract the static gravity torque of arm + hand (model gravity).
        differential_coupling: refinement (ii): add the shared-motor constraints of the differential pairs.
        motor_continuous_nm: per-motor continuous torque [N·m] (wam.md §3) used by (ii) with 'continuous';
            with 'peak', the model's ``motor_peak_nm`` is used.
        zero_tau_hat: |tau_hat_j| at or below this [N·m/N] counts as 0 (joint not loaded, does not limit).
    """

    grasp_frame: str = "bh_grasp"
    load_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    torque_limits: Literal["peak", "continuous"] = "peak"
    subtract_gravity: bool = False
    differential_coupling: bool = False
    motor_continuous_nm: tuple[float, ...] = (1.49, 1.49, 1.49, 1.49, 0.356, 0.356, 0.091)
    zero_tau_hat: float = 1e-12

    def __post_init__(self) -> None:
        if self.torque_limits not in ("peak", "continuous"):
            raise ValueError("torque_limits must be 'peak' or 'continuous'")
        if abs(np.linalg.norm(self.load_direction) - 1.0) > 1e-9:
            raise ValueError("load_direction must be a unit vector")


@dataclass(frozen=True)
class _Pair:
    """Coupled constraint ``w_i |tau_i| + w_j |tau_j| <= limit`` of a differential pair (0-based joints)."""

    i: int
    j: int
    w_i: float  # 1/N_i [1/-]
    w_j: float  # n_d/N_j [1/-]
    limit_nm: float  # 2 Tm, motor side [N·m]


@dataclass(frozen=True, eq=False)
class PayloadBreakdown:
    """Per-constraint payloads of one configuration (all in N; inf = does not limit).

    Attributes:
        payload_n: p(q) [N]; cost: c(q) [1/N].
        tau_hat: unit-load joint torques (nv,) [N·m/N]; tau_gravity_hold: g(q) (nv,) [N·m] (zeros if (i) off).
        joint_payload_n: box-limit payload per joint (nv,) [N].
        pair_payload_n: payload per differential pair [N] (empty if (ii) off).
        limiting_joint: 0-based index of the binding joint (for a pair, the member with the larger motor share
            at the limit); None if nothing limits (p = inf).
    """

    payload_n: float
    cost: float
    tau_hat: FloatArray
    tau_gravity_hold: FloatArray
    joint_payload_n: FloatArray
    pair_payload_n: FloatArray = field(default_factory=lambda: np.zeros(0))
    limiting_joint: int | None = None


class PayloadModel:
    """The payload metric for one robot model. Thread-unsafe (owns a ``pin.Data``); cheap to create.

    Args:
        wam_model: a ``wam_description.models.WamModel`` or any ``RobotLike``; with ``differential_coupling`` it also
            needs ``transmission`` (``ratio_n``, ``n3``, ``n6``, ``differential_pairs_idx0``) and ``motor_peak_nm``.
        config: ``PayloadConfig`` (default: the paper's metric).
    """

    def __init__(self, wam_model: RobotLike, config: PayloadConfig | None = None) -> None:
        self.config = PayloadConfig() if config is None else config
        self.model: pin.Model = wam_model.model
        self.data = self.model.createData()
        if not self.model.existFrame(self.config.grasp_frame):
            raise ValueError(f"model has no frame {self.config.grasp_frame!r}")
        self.frame_id = self.model.getFrameId(self.config.grasp_frame)
        nv = self.model.nv
        limits = wam_model.tau_peak_nm if self.config.torque_limits == "peak" else wam_model.tau_continuous_nm
        self.tau_max_nm = np.array(limits, dtype=float).reshape(nv)
        if np.any(self.tau_max_nm < 0.0):
            raise ValueError("torque limits must be non-negative")
        self._f_hat = np.asarray(self.config.load_direction, dtype=float)
        self.pairs: tuple[_Pair, ...] = self._pairs(wam_model) if self.config.differential_coupling else ()

    def _pairs(self, wam_model: Any) -> tuple[_Pair, ...]:
        tr = wam_model.transmission
        motor = np.asarray(wam_model.motor_peak_nm if self.config.torque_limits == "peak"
                           else self.config.motor_continuous_nm, dtype=float)
        ratio = np.asarray(tr.ratio_n, dtype=float)
        out = []
        for (i, j), n_d in zip(tr.differential_pairs_idx0, (tr.n3, tr.n6)):
            out.append(_Pair(i, j, 1.0 / ratio[i], n_d / ratio[j], 2.0 * min(motor[i], motor[j])))
        return tuple(out)

    # ------------------------------------------------------------------ per-configuration quantities
    def _as_q(self, q: ArrayLike) -> FloatArray:
        return np.asarray(q, dtype=float).reshape(self.model.nq)

    def tau_hat(self, q: ArrayLike) -> FloatArray:
        """Eq. (2): joint torques (nv,) [N·m] exerted by a unit force f_hat [N] at the grasp point."""
        J = pin.computeFrameJacobian(self.model, self.data, self._as_q(q), self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        return self._f_hat @ J[:3]

    def _terms(self, Q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """tau_hat and g for each row of Q (k, nq): one pinocchio call (two with (i)) per row."""
        k, nv = Q.shape[0], self.model.nv
        tau_hat = np.empty((k, nv))
        grav = np.zeros((k, nv))
        model, data, fid, lwa, f = self.model, self.data, self.frame_id, pin.LOCAL_WORLD_ALIGNED, self._f_hat
        jac = pin.computeFrameJacobian
        for n in range(k):
            tau_hat[n] = f @ jac(model, data, Q[n], fid, lwa)[:3]
        if self.config.subtract_gravity:
            gg = pin.computeGeneralizedGravity
            for n in range(k):
                grav[n] = gg(model, data, Q[n])
        return tau_hat, grav

    # ------------------------------------------------------------------ the metric
    def _solve(self, tau_hat: FloatArray, grav: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Largest w >= 0 [N] per constraint for tau(w) = grav - w tau_hat; returns (p, joint_p, pair_p)."""
        tmax = self.tau_max_nm
        u = np.where(np.abs(tau_hat) > self.config.zero_tau_hat, -tau_hat, 0.0)  # d tau / d w
        abs_u = np.abs(u)
        with np.errstate(divide="ignore", invalid="ignore"):
            joint_p = np.where(abs_u > 0.0, (tmax - np.sign(u) * grav) / abs_u, np.inf)
        joint_p = np.where(np.abs(grav) > tmax, 0.0, np.maximum(joint_p, 0.0))
        pair_p = np.full((tau_hat.shape[0], len(self.pairs)), np.inf)
        for k, pr in enumerate(self.pairs):
            infeasible = pr.w_i * np.abs(grav[:, pr.i]) + pr.w_j * np.abs(grav[:, pr.j]) > pr.limit_nm
            w_max = np.full(tau_hat.shape[0], np.inf)
            for s_i in (1.0, -1.0):
                for s_j in (1.0, -1.0):  # s_i w_i tau_i + s_j w_j tau_j <= limit, affine in w
                    c0 = s_i * pr.w_i * grav[:, pr.i] + s_j * pr.w_j * grav[:, pr.j]
                    d = s_i * pr.w_i * u[:, pr.i] + s_j * pr.w_j * u[:, pr.j]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        w_max = np.minimum(w_max, np.where(d > 0.0, (pr.limit_nm - c0) / d, np.inf))
            pair_p[:, k] = np.where(infeasible, 0.0, np.maximum(w_max, 0.0))
        p = np.minimum(joint_p.min(axis=1), pair_p.min(axis=1, initial=np.inf))
        return p, joint_p, pair_p

    def payloads_n(self, Q: ArrayLike) -> FloatArray:
        """p(q) [N] for each row of Q (k, nq)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        return self._solve(*self._terms(Q))[0]

    def costs(self, Q: ArrayLike) -> FloatArray:
        """Eq. (1) c(q) = 1/p(q) [1/N] for each row of Q (k, nq); p = 0 -> inf, p = inf -> 0."""
        p = self.payloads_n(Q)
        with np.errstate(divide="ignore"):
            return 1.0 / p

    def payload_n(self, q: ArrayLike) -> float:
        """Eq. (3) p(q) [N]: largest weight of a load at the grasp point the joint limits allow."""
        return float(self.payloads_n(self._as_q(q)[None])[0])

    def payload_kg(self, q: ArrayLike) -> float:
        """p(q) / 9.81 [kg]."""
        return self.payload_n(q) / STANDARD_GRAVITY_M_S2

    def cost(self, q: ArrayLike) -> float:
        """Eq. (1) c(q) [1/N]."""
        return float(self.costs(self._as_q(q)[None])[0])

    def breakdown(self, q: ArrayLike) -> PayloadBreakdown:
        """Every per-constraint payload of one configuration and which joint binds."""
        tau_hat, grav = self._terms(self._as_q(q)[None])
        p, joint_p, pair_p = self._solve(tau_hat, grav)
        p_val = float(p[0])
        limiting: int | None = None
        if np.isfinite(p_val):
            j_box = int(np.argmin(joint_p[0]))
            limiting = j_box
            if pair_p.shape[1] and pair_p[0].min() < joint_p[0, j_box]:
                pr = self.pairs[int(np.argmin(pair_p[0]))]
                tau = grav[0] - p_val * np.where(np.abs(tau_hat[0]) > self.config.zero_tau_hat, tau_hat[0], 0.0)
                limiting = pr.i if pr.w_i * abs(tau[pr.i]) >= pr.w_j * abs(tau[pr.j]) else pr.j
        with np.errstate(divide="ignore"):
            cost = float(1.0 / p[0])
        return PayloadBreakdown(p_val, cost, tau_hat[0], grav[0], joint_p[0], pair_p[0], limiting)

    def limiting_joint(self, q: ArrayLike) -> int | None:
        """0-based index of the joint that limits p(q), or None if no joint does (p = inf)."""
        return self.breakdown(q).limiting_joint

    def describe(self) -> str:
        c = self.config
        return (f"PayloadModel(frame={c.grasp_frame}, limits={c.torque_limits}, subtract_gravity={c.subtract_gravity}, "
                f"differential_coupling={c.differential_coupling})")
