"""Analytic inverse kinematics of the 7-DoF Barrett WAM with J3 swept on a grid.

Chain (standard/Spong DH, ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, lengths in m, angles in rad)::

    T_world_tool = T_world_frame0 @ T_0^7(q) @ T_flange_tool

J1..J3 intersect at the shoulder (origin of frame 0), J5..J7 at the wrist centre, and the elbow carries the
``a3 = +0.045`` / ``a4 = -0.045`` offsets. For each value of the free joint J3:

* the shoulder-wrist distance depends on q4 only -> ``A cos q4 + B sin q4 = C`` (up to 2 roots, independent of q3);
* q2, q1 point the upper-arm chain at the wrist centre (2 roots);
* ``R_4^7 = Rz(q5) Ry(q6) Rz(q7)`` (ZYZ Euler angles) gives q5, q6, q7 (2 roots),

so up to 8 solutions per free value. Everything is vectorised with numpy over poses x sweep x branches.
Each candidate is wrapped into the joint limits (by +-2 pi), verified by forward kinematics of the DH chain,
refined by damped Newton steps on the six non-free joints if floating error requires (near singularities),
and dropped if it still misses the target by more than ``tol_pos_m`` / ``tol_rot_rad``.
Wrist singularity (s6 = 0: only q5 + q7 is defined) sets q5 to the seed's q5 (or 0); a shoulder singularity
(wrist centre on the J1 axis) leaves q1 to ``atan2(0, 0)``; neither produces NaN.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from wam_description.models import wam_parameters

__all__ = ["WAM_DH", "DEFAULT_FREE_STEP_RAD", "MIN_SEPARATION_RAD", "WamIkParameters", "IkSolver",
           "dh_forward_kinematics", "solve_ik", "solve_ik_batch"]

FloatArray = NDArray[np.float64]

_HALF_PI = 0.5 * np.pi
#: Barrett WAM 7-DoF standard DH rows (a [m], alpha [rad], d [m]); frame 7 is the tool flange (wam.md §1).
WAM_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, -_HALF_PI, 0.0), (0.0, _HALF_PI, 0.0), (0.045, -_HALF_PI, 0.55), (-0.045, _HALF_PI, 0.0),
    (0.0, -_HALF_PI, 0.30), (0.0, _HALF_PI, 0.0), (0.0, 0.0, 0.06),
)
#: Default sweep step of the free joint J3 [rad]; OpenRAVE's ikfast used 0.05. 0.1 gives ~57 free values and
#: up to ~450 solutions per pose in well under a millisecond, and recovers a generating configuration
#: (max-norm 0.1 rad) for ~90 % of random poses.
DEFAULT_FREE_STEP_RAD = 0.1
#: Returned solutions are pairwise at least this far apart in max-norm [rad] (up to 1e-9 rounding of the grid).
MIN_SEPARATION_RAD = 0.05
_FREE = 2  # index of the free joint (J3)
_EPS = 1e-12
_CHUNK = 32  # poses per vectorised chunk


def _as_matrix4(value: ArrayLike, name: str) -> FloatArray:
    arr = np.array(value, dtype=float)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite 4x4 homogeneous transform, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class WamIkParameters:
    """Kinematic parameters of one WAM arm and its tool.

    Attributes:
        T_world_frame0: pose of DH frame 0 (the shoulder, J1/J2 intersection) in the world, 4x4, m.
        T_flange_tool: pose of the tool frame (e.g. the grasp frame) in DH frame 7 (the flange), 4x4, m.
        dh: seven (a [m], alpha [rad], d [m]) rows; must have the WAM structure (see module docstring).
        q_lower, q_upper: joint limits [rad], shape (7,).
    """

    T_world_frame0: FloatArray
    T_flange_tool: FloatArray
    dh: tuple[tuple[float, float, float], ...] = WAM_DH
    q_lower: FloatArray = field(default_factory=lambda: np.array(wam_parameters.Q_LOWER_RAD))
    q_upper: FloatArray = field(default_factory=lambda: np.array(wam_parameters.Q_UPPER_RAD))

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_frame0", _as_matrix4(self.T_world_frame0, "T_world_frame0"))
        object.__setattr__(self, "T_flange_tool", _as_matrix4(self.T_flange_tool, "T_flange_tool"))
        dh = tuple(tuple(float(x) for x in row) for row in self.dh)
        if len(dh) != 7 or any(len(row) != 3 for row in dh):
            raise ValueError("dh must have 7 rows of (a, alpha, d)")
        object.__setattr__(self, "dh", dh)
        a, alpha, d = (np.array(col) for col in zip(*dh))
        expected_alpha = np.array([-1, 1, -1, 1, -1, 1, 0]) * _HALF_PI
        zero_mask = np.array([a[0], a[1], d[0], d[1], d[3], a[4], a[5], d[5], a[6]])
        if np.max(np.abs(alpha - expected_alpha)) > 1e-6 or np.max(np.abs(zero_mask)) > 1e-12:
            raise ValueError("dh does not have the WAM structure (spherical shoulder and wrist, elbow offsets)")
        for name in ("q_lower", "q_upper"):
            lim = np.array(getattr(self, name), dtype=float).reshape(7)
            lim.setflags(write=False)
            object.__setattr__(self, name, lim)
        if np.any(self.q_lower > self.q_upper):
            raise ValueError("q_lower must not exceed q_upper")

    @classmethod
    def from_model(cls, wam_model: Any, tool_frame: str = "bh_grasp", *, check_tol_m: float = 1e-9) -> "WamIkParameters":
        """Read T_world_frame0 and T_flange_tool from a ``WamModel`` (pinocchio, 7 revolute joints, J1 = joint 1).

        Frame 0 is the placement of joint 1 at q = 0 (its z axis is the J1 axis, its origin the shoulder);
        the tool offset is taken relative to DH frame 7 at q = 0. The DH chain is then checked against pinocchio
        forward kinematics at 20 in-limit configurations (local RNG, seed 0); a mismatch of any 4x4 entry above
        ``check_tol_m`` (m, or rotation-matrix units) raises ``ValueError``.
        """
        import pinocchio as pin

        model = wam_model.model
        if model.nq != 7 or not model.existFrame(tool_frame):
            raise ValueError(f"expected a 7-DoF model with frame {tool_frame!r}")
        data = model.createData()
        fid = model.getFrameId(tool_frame)
        pin.framesForwardKinematics(model, data, np.zeros(7))
        T_w0 = data.oMi[1].homogeneous.copy()
        T_07_zero = dh_forward_kinematics(np.zeros((1, 7)), WAM_DH)[0]
        T_ft = np.linalg.inv(T_w0 @ T_07_zero) @ data.oMf[fid].homogeneous
        params = cls(T_w0, T_ft, WAM_DH, np.asarray(wam_model.q_lower), np.asarray(wam_model.q_upper))
        rng = np.random.default_rng(0)
        qs = rng.uniform(params.q_lower, params.q_upper, size=(20, 7))
        T_dh = params.T_world_frame0 @ dh_forward_kinematics(qs, params.dh) @ params.T_flange_tool
        for q, T in zip(qs, T_dh):
            pin.framesForwardKinematics(model, data, q)
            err = np.max(np.abs(T - data.oMf[fid].homogeneous))
            if err > check_tol_m:
                raise ValueError(f"DH chain disagrees with the pinocchio model by {err:.2e} at q={q}")
        return params


def _dh_constants(dh: Sequence[Sequence[float]]) -> FloatArray:
    """``Tz(d_i) Tx(a_i) Rx(alpha_i)`` for each row, (7, 4, 4)."""
    out = np.tile(np.eye(4), (len(dh), 1, 1))
    for T, (a, alpha, d) in zip(out, dh):
        ca, sa = np.cos(alpha), np.sin(alpha)
        T[1:3, 1:3] = [[ca, -sa], [sa, ca]]
        T[0, 3], T[2, 3] = a, d
    return out


def _chain(Q: FloatArray, consts: FloatArray, all_frames: bool = False) -> list[FloatArray]:
    """Forward kinematics ``prod_i Rz(q_i) const_i`` over the columns of Q (n, J) in a column-major batch
    layout ``A[j, k, r] = T_k[r, j]`` (4, n, 3): rows 0..2 of each transform, so that right-multiplying by a
    constant is one BLAS product and ``T @ Rz(q)`` mixes two contiguous slabs. Returns the last (or all) frames."""
    n, J = Q.shape
    C, S = np.cos(Q).T[:, :, None], np.sin(Q).T[:, :, None]  # (J, n, 1)
    A = np.zeros((4, n, 3))
    A[0, :, 0], A[0, :, 1], A[1, :, 0], A[1, :, 1], A[2, :, 2] = C[0, :, 0], S[0, :, 0], -S[0, :, 0], C[0, :, 0], 1.0
    A = (consts[0].T @ A.reshape(4, -1)).reshape(4, n, 3)
    frames = [A]
    for i in range(1, J):
        B = np.empty_like(A)
        B[0] = C[i] * A[0] + S[i] * A[1]
        B[1] = C[i] * A[1] - S[i] * A[0]
        B[2:] = A[2:]
        A = (consts[i].T @ B.reshape(4, -1)).reshape(4, n, 3)
        frames.append(A)
    return frames if all_frames else [A]


def _to_matrices(A: FloatArray) -> FloatArray:
    """Layout (4, n, 3) -> homogeneous transforms (n, 4, 4)."""
    T = np.zeros((A.shape[1], 4, 4))
    T[:, :3, :] = A.transpose(1, 2, 0)
    T[:, 3, 3] = 1.0
    return T


def dh_forward_kinematics(Q: ArrayLike, dh: Sequence[Sequence[float]] = WAM_DH) -> FloatArray:
    """Flange poses T_0^7 (N, 4, 4) in frame 0 [m] for joint vectors Q (N, 7) [rad] (standard DH)."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    return _to_matrices(_chain(Q, _dh_constants(dh))[0])


def _dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """Row-wise dot product over the last axis (broadcasting)."""
    return np.einsum("...i,...i->...", u, v)


def _pose_errors(A: FloatArray, A_target: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position error [m] and rotation angle [rad] between poses in the (4, n, 3) layout.

    Uses ``||R - R_t||_F = 2 sqrt(2) |sin(theta / 2)|``, exact and free of cancellation at small angles."""
    dp, dR = A[3] - A_target[3], A[:3] - A_target[:3]
    err_p = np.sqrt(np.einsum("ni,ni->n", dp, dp))
    fro = np.sqrt(np.einsum("jni,jni->n", dR, dR))
    return err_p, 2.0 * np.arcsin(np.minimum(fro / (2.0 * np.sqrt(2.0)), 1.0))


class IkSolver:
    """Analytic WAM IK with precomputed constants; see the module docstring for the method.

    Args:
        params: kinematic parameters.
        free_step_rad: default J3 sweep step [rad] (0.1 default; 0.05 matches ikfast, ~2x slower, more solutions).
        tol_pos_m, tol_rot_rad: acceptance tolerance of the DH forward kinematics against the target.
        newton_iters: maximum Newton refinement steps for candidates missing the target by more than 1e-12.
    """

    def __init__(self, params: WamIkParameters, *, free_step_rad: float = DEFAULT_FREE_STEP_RAD,
                 tol_pos_m: float = 1e-9, tol_rot_rad: float = 1e-9, newton_iters: int = 6) -> None:
        self.params = params
        self.free_step_rad = float(free_step_rad)
        self.tol_pos_m, self.tol_rot_rad, self.newton_iters = tol_pos_m, tol_rot_rad, newton_iters
        (_, _, _), (_, _, _), (a3, _, d3), (a4, _, _), (_, _, d5), _, (_, _, d7) = params.dh
        self._a3, self._d3, self._a4, self._L, self._d7 = a3, d3, a4, d5, d7
        # |p_w|^2 = K + A cos q4 + B sin q4 (shoulder-wrist distance, independent of q3).
        self._K = a3 * a3 + d3 * d3 + a4 * a4 + d5 * d5
        A, B = 2.0 * (a3 * a4 + d3 * d5), 2.0 * (a3 * d5 - d3 * a4)
        self._phi4, self._R4 = float(np.arctan2(B, A)), float(np.hypot(A, B))
        self._consts = _dh_constants(params.dh)
        self._consts_tool = self._consts.copy()  # the last constant carries the tool offset
        self._consts_tool[-1] = self._consts[-1] @ params.T_flange_tool
        self._T_0world = np.linalg.inv(params.T_world_frame0)
        self._T_tool_flange = np.linalg.inv(params.T_flange_tool)

    # ------------------------------------------------------------------ public API
    def solve(self, T_world_tool: ArrayLike, *, free_step_rad: float | None = None,
              q_seed: ArrayLike | None = None, max_solutions: int | None = None) -> FloatArray:
        """All distinct in-limit solutions (k, 7) [rad] for one tool pose (4x4, world frame)."""
        seeds = None if q_seed is None else np.asarray(q_seed, dtype=float).reshape(1, 7)
        return self.solve_batch(np.asarray(T_world_tool, dtype=float)[None], free_step_rad=free_step_rad,
                                q_seeds=seeds, max_solutions=max_solutions)[0]

    def solve_batch(self, T_world_tools: ArrayLike, *, free_step_rad: float | None = None,
                    q_seeds: ArrayLike | None = None, max_solutions: int | None = None,
                    poll: Callable[[], None] | None = None) -> list[FloatArray]:
        """Solve P poses (P, 4, 4) at once; returns P arrays (k_i, 7), sorted by L2 distance to the seed if given.

        With seeds (P, 7) (or one (7,) for all), the J3 grid of each pose passes through the seed's q3.
        ``poll`` is called before every chunk of poses (a planner's cancel / deadline check, which
        raises to stop a long batch); it does not change the solutions.
        """
        T = np.asarray(T_world_tools, dtype=float).reshape(-1, 4, 4)
        step = self.free_step_rad if free_step_rad is None else float(free_step_rad)
        if not step > 0.0:
            raise ValueError("free_step_rad must be positive")
        seeds = None if q_seeds is None else np.broadcast_to(np.asarray(q_seeds, dtype=float), (T.shape[0], 7))
        out: list[FloatArray] = []
        for k in range(0, T.shape[0], _CHUNK):  # chunks keep the temporaries in cache
            if poll is not None:
                poll()
            out += self._solve_chunk(T[k:k + _CHUNK], step, None if seeds is None else seeds[k:k + _CHUNK],
                                     max_solutions)
        return out

    def _solve_chunk(self, T: FloatArray, step: float, seeds: FloatArray | None,
                     max_solutions: int | None) -> list[FloatArray]:
        P = T.shape[0]
        T_target0 = self._T_0world @ T  # tool pose in frame 0
        T07 = T_target0 @ self._T_tool_flange
        lo, hi = self.params.q_lower, self.params.q_upper
        anchor = np.zeros(P) if seeds is None else seeds[:, _FREE]
        first = lo[_FREE] + np.mod(anchor - lo[_FREE], step)
        n_grid = int(np.floor((hi[_FREE] - lo[_FREE]) / step + 1e-9)) + 1
        q3 = first[:, None] + step * np.arange(n_grid)[None, :]
        grid_ok = q3 <= hi[_FREE] + 1e-12
        q3 = np.minimum(q3, hi[_FREE])
        flat, Qc, near = self._closed_form(T07, q3, grid_ok, None if seeds is None else seeds[:, 4])
        G = q3.shape[1]
        Qc, ok = self._wrap_to_limits(Qc)  # flat is ascending: pose-major, then grid value, then branch
        flat, Qc = flat[ok], Qc[ok]
        Qc, ok = self._verify_and_refine(Qc, T_target0[flat // (G * 8)])
        flat, Qc = flat[ok], Qc[ok]
        group = flat // 8  # ascending, like flat
        near_groups = np.flatnonzero(near.reshape(-1))
        first_member = np.searchsorted(group, near_groups, "left")
        end_member = np.searchsorted(group, near_groups, "right")
        shared = end_member - first_member > 1  # most flagged groups keep one candidate or none
        if shared.any():  # coincident q4 or q2 roots: drop near-duplicates within (pose, q3) groups
            keep = np.ones(len(flat), dtype=bool)
            for g, a, b in zip(near_groups[shared].tolist(), first_member[shared].tolist(),
                               end_member[shared].tolist()):
                members = np.arange(a, b)
                if seeds is not None:  # keep the one nearest to the seed
                    members = members[np.argsort(np.linalg.norm(Qc[members] - seeds[g // G], axis=1))]
                keep[members] = self._dedupe_greedy_mask(Qc[members])
            flat, Qc = flat[keep], Qc[keep]
        bounds = np.searchsorted(flat // (G * 8), np.arange(P + 1))
        out: list[FloatArray] = []
        for p in range(P):
            sols = Qc[bounds[p]:bounds[p + 1]]
            if seeds is not None and len(sols):
                sols = sols[np.argsort(np.linalg.norm(sols - seeds[p], axis=1), kind="stable")]
            if step < MIN_SEPARATION_RAD - 1e-9:  # neighbouring q3 values are closer than the separation
                sols = sols[self._dedupe_greedy_mask(sols)]
            if max_solutions is not None:
                sols = sols[:max_solutions]
            out.append(np.ascontiguousarray(sols))
        return out

    # ------------------------------------------------------------------ closed form
    def _closed_form(self, T07: FloatArray, q3: FloatArray, grid_ok: NDArray[np.bool_],
                     seed_q5: FloatArray | None) -> tuple[NDArray[np.intp], FloatArray, NDArray[np.bool_]]:
        """Candidates (n, 7) with their flat indices into (P, G, 2[q4], 2[q2], 2[wrist]) (arm joints already
        inside the limits), and a (P, G) flag of groups whose q4 or q2 root pairs nearly coincide (the only
        way two branches of one group can be duplicates)."""
        P, G = q3.shape
        a3, d3, a4, L = self._a3, self._d3, self._a4, self._L
        R07 = T07[:, :3, :3]
        pw = T07[:, :3, 3] - self._d7 * R07[:, :, 2]  # wrist centre in frame 0, (P, 3)
        # q4 from the shoulder-wrist distance.
        arg4 = (np.einsum("pi,pi->p", pw, pw) - self._K) / self._R4
        ok4 = np.abs(arg4) <= 1.0 + 1e-9
        acos4 = np.arccos(np.clip(arg4, -1.0, 1.0))
        q4 = self._phi4 + np.stack([acos4, -acos4], axis=-1)  # (P, 2)
        X = a4 * np.cos(q4) + L * np.sin(q4)
        Y = a4 * np.sin(q4) - L * np.cos(q4)
        # Wrist centre in frame 2: v = Rz(q3) (a3 + X, 0, d3 - Y); shape (P, G, 2).
        c3, s3 = np.cos(q3)[:, :, None], np.sin(q3)[:, :, None]
        vx, vy = c3 * (a3 + X)[:, None, :], s3 * (a3 + X)[:, None, :]
        vz = np.broadcast_to((d3 - Y)[:, None, :], vx.shape)
        # q2: vz cos q2 - vx sin q2 = pw_z  ->  r cos(q2 + psi) = pw_z.
        r = np.hypot(vx, vz)
        arg2 = pw[:, None, None, 2] / np.maximum(r, _EPS)
        ok2 = (np.abs(arg2) <= 1.0 + 1e-9) & (r > _EPS)
        acos2 = np.arccos(np.clip(arg2, -1.0, 1.0))
        q2 = -np.arctan2(vx, vz)[..., None] + np.stack([acos2, -acos2], axis=-1)  # (P, G, 2, 2)
        ux = np.cos(q2) * vx[..., None] + np.sin(q2) * vz[..., None]
        q1 = np.arctan2(pw[:, 1], pw[:, 0])[:, None, None, None] - np.arctan2(vy[..., None], ux)
        # Keep only arm candidates with q1, q2, q4 (after a 2 pi wrap of q1) inside the limits.
        lo, hi = self.params.q_lower, self.params.q_upper
        two_pi = 2.0 * np.pi
        q1 = np.where(q1 < lo[0], q1 + two_pi, np.where(q1 > hi[0], q1 - two_pi, q1))
        q4b = q4[:, None, :, None]
        ok = (grid_ok[:, :, None, None] & ok4[:, None, None, None] & ok2[..., None]
              & (q1 >= lo[0]) & (q1 <= hi[0]) & (q2 >= lo[1]) & (q2 <= hi[1]) & (q4b >= lo[3]) & (q4b <= hi[3]))
        arm_idx = np.flatnonzero(ok)  # into (P, G, 2, 2)
        n = arm_idx.size
        arm = np.empty((n, 4))
        arm[:, 0], arm[:, 1] = q1.reshape(-1)[arm_idx], q2.reshape(-1)[arm_idx]
        arm[:, 2] = np.broadcast_to(q3[:, :, None, None], ok.shape).reshape(-1)[arm_idx]
        arm[:, 3] = np.broadcast_to(q4b, ok.shape).reshape(-1)[arm_idx]
        # Wrist: M = R_4^7 = R_0^4^T R_0^7 = Rz(q5) Ry(q6) Rz(q7); only a few entries of M are needed.
        (A04,) = _chain(arm, self._consts)
        x4, y4, z4 = A04[0], A04[1], A04[2]
        R07c = R07[arm_idx // (G * 4)]
        x7, y7, z7 = R07c[:, :, 0], R07c[:, :, 1], R07c[:, :, 2]
        m02, m12, m22 = (_dot(v, z7) for v in (x4, y4, z4))
        m20, m21 = _dot(z4, x7), _dot(z4, y7)
        s6 = np.hypot(m02, m12)
        q6p = np.arctan2(s6, m22)
        q5p = np.arctan2(m12, m02)
        q7p = np.arctan2(m21, -m20)
        sing = s6 < 1e-10  # wrist singularity: only q5 + q7 (or q5 - q7) is defined
        if np.any(sing):
            m00, m10 = _dot(x4, x7), _dot(y4, x7)
            q5s = np.zeros(n) if seed_q5 is None else seed_q5[arm_idx // (G * 4)]
            flip = m22 < 0.0
            phi = np.where(flip, np.arctan2(-m10, -m00), np.arctan2(m10, m00))
            q5p = np.where(sing, q5s, q5p)
            q7p = np.where(sing, np.where(flip, q5s - phi, phi - q5s), q7p)
        Q = np.empty((n, 2, 7))
        Q[:, :, :4] = arm[:, None, :]
        Q[:, 0, 4], Q[:, 1, 4] = q5p, q5p + np.pi  # the wrist flip is always pi away in q5 and q7
        Q[:, 0, 5], Q[:, 1, 5] = q6p, -q6p
        Q[:, 0, 6], Q[:, 1, 6] = q7p, q7p + np.pi
        flat = (2 * arm_idx[:, None] + np.arange(2)).reshape(-1)  # into (P, G, 2, 2, 2)

        def close(gap: FloatArray) -> NDArray[np.bool_]:
            return np.minimum(gap, 2.0 * np.pi - gap) < MIN_SEPARATION_RAD

        near = close(2.0 * acos4)[:, None] | np.any(close(2.0 * acos2), axis=-1)
        return flat, Q.reshape(-1, 7), near

    # ------------------------------------------------------------------ post-processing
    def _wrap_to_limits(self, Q: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Shift each angle of Q (n, 7) by a multiple of 2 pi into [q_lower, q_upper]; mask of those that fit."""
        lo, hi = self.params.q_lower, self.params.q_upper
        tol = 1e-10
        two_pi = 2.0 * np.pi
        Qw = np.where(Q < lo - tol, Q + two_pi, np.where(Q > hi + tol, Q - two_pi, Q))
        outside = (Qw < lo - tol) | (Qw > hi + tol)
        if np.any(outside):  # more than one turn away (rare): exact modular reduction
            Qw = np.where(outside, lo + np.mod(Q - lo + tol, two_pi) - tol, Qw)
            outside = Qw > hi + tol
        return np.minimum(np.maximum(Qw, lo), hi), (outside.view(np.uint8) @ np.ones(7, np.uint8)) == 0

    def _verify_and_refine(self, Q: FloatArray, T_target0: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """FK check of candidates Q (n, 7) against tool targets (n, 4, 4) in frame 0; Newton for the misses."""
        if len(Q) == 0:
            return Q, np.zeros(0, dtype=bool)
        (A,) = _chain(Q, self._consts_tool)
        ep, er = _pose_errors(A, T_target0[:, :3, :].transpose(2, 0, 1))
        bad = np.flatnonzero((ep > 1e-12) | (er > 1e-12))
        if bad.size:
            Qb = self._newton(Q[bad], T_target0[bad])
            Qb, inside = self._wrap_to_limits(np.where(np.isfinite(Qb), Qb, 1e9))
            (A,) = _chain(Qb, self._consts_tool)
            ep_b, er_b = _pose_errors(A, T_target0[bad, :3, :].transpose(2, 0, 1))
            Q = Q.copy()
            Q[bad] = Qb
            ep[bad], er[bad] = np.where(inside, ep_b, np.inf), er_b
        return Q, (ep <= self.tol_pos_m) & (er <= self.tol_rot_rad)

    def _newton(self, Q: FloatArray, T_target: FloatArray) -> FloatArray:
        """Damped Newton on the six non-free joints (q3 stays on its grid value)."""
        from scipy.spatial.transform import Rotation

        cols = [j for j in range(7) if j != _FREE]
        Q = Q.copy()
        for _ in range(self.newton_iters):
            frames = _chain(Q, self._consts_tool, all_frames=True)
            T = _to_matrices(frames[-1])
            e = np.empty((len(Q), 6))
            e[:, :3] = T_target[:, :3, 3] - T[:, :3, 3]
            Rerr = T_target[:, :3, :3] @ np.swapaxes(T[:, :3, :3], -1, -2)
            e[:, 3:] = Rotation.from_matrix(Rerr).as_rotvec()
            if np.max(np.abs(e)) < 1e-14:
                break
            # Joint i + 1 turns about z of frame i (frame 0 = identity) through its origin.
            z = np.stack([np.broadcast_to([0.0, 0.0, 1.0], (len(Q), 3))] + [f[2] for f in frames[:-1]], axis=1)
            o = np.stack([np.zeros((len(Q), 3))] + [f[3] for f in frames[:-1]], axis=1)
            z, o = z[:, cols], o[:, cols]
            J = np.concatenate([np.cross(z, T[:, None, :3, 3] - o), z], axis=-1).transpose(0, 2, 1)  # (n, 6, 6)
            JJt = J @ J.transpose(0, 2, 1) + 1e-12 * np.eye(6)
            dq = np.einsum("nji,nj->ni", J, np.linalg.solve(JJt, e[..., None])[..., 0])
            Q[:, cols] += np.clip(dq, -0.2, 0.2)
        return Q

    @staticmethod
    def _dedupe_greedy_mask(sols: FloatArray) -> NDArray[np.bool_]:
        """Greedy keep-first mask such that kept rows are pairwise >= MIN_SEPARATION_RAD apart (max-norm)."""
        keep = np.zeros(len(sols), dtype=bool)
        kept: list[int] = []
        for i in range(len(sols)):
            if not kept or np.min(np.max(np.abs(sols[kept] - sols[i]), axis=1)) >= MIN_SEPARATION_RAD - 1e-9:
                kept.append(i)
                keep[i] = True
        return keep


def solve_ik(params: WamIkParameters, T_world_tool: ArrayLike, *, free_step_rad: float = DEFAULT_FREE_STEP_RAD,
             q_seed: ArrayLike | None = None, max_solutions: int | None = None) -> FloatArray:
    """All distinct in-limit IK solutions (k, 7) [rad] of one world tool pose; see ``IkSolver``."""
    return IkSolver(params).solve(T_world_tool, free_step_rad=free_step_rad, q_seed=q_seed,
                                  max_solutions=max_solutions)


def solve_ik_batch(params: WamIkParameters, T_world_tools: ArrayLike, *,
                   free_step_rad: float = DEFAULT_FREE_STEP_RAD, q_seeds: ArrayLike | None = None,
                   max_solutions: int | None = None) -> list[FloatArray]:
    """``solve_ik`` for P poses (P, 4, 4), vectorised over all poses; returns P arrays (k_i, 7)."""
    return IkSolver(params).solve_batch(T_world_tools, free_step_rad=free_step_rad, q_seeds=q_seeds,
                                        max_solutions=max_solutions)
