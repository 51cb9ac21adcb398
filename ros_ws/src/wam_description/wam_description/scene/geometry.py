"""Pose helpers and task-space-region (TSR) arithmetic, numpy only.

Conventions (project wide): SI units (m, rad); world z up; a pose is a 4x4 homogeneous float
array named ``T_a_b`` = pose of frame b expressed in frame a; roll-pitch-yaw is fixed-axis X-Y-Z,
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

Every function accepts stacked inputs (leading batch dimensions) so that the transition
selector can evaluate thousands of poses without a Python loop.

TSRs follow Berenson et al. (IJRR 2011): a pose ``T_ref_e = T0_w @ T(d) @ Tw_e`` where ``d =
[x, y, z, roll, pitch, yaw]`` is a displacement in the TSR frame ``w`` bounded by a 6x2 array of
``[min, max]`` rows.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

TWO_PI = 2.0 * math.pi
# Below this cos(pitch) the roll/yaw split is numerically meaningless (gimbal lock).
_GIMBAL_EPS = 1e-9
# An angular interval at least this wide is the whole circle: no angle lies outside it.
_FULL_CIRCLE = TWO_PI - 1e-9


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Wrap angles (rad) into [-pi, pi)."""
    return np.mod(np.asarray(a, dtype=float) + math.pi, TWO_PI) - math.pi


#: Two object orientations closer than this [rad] (modulo a full turn) are the same one: the
#: selection's theta_t equals theta_i, no rotation is planned. Far below any sampling step
#: (the selection's is >= 0.1 deg) and far above the rounding of a wrapped difference.
SAME_ANGLE_TOL_RAD = 1e-9


def same_angle(a_rad: float, b_rad: float) -> bool:
    """True when the two orientations [rad] are the same up to a full turn."""
    return abs(float(wrap_angle(a_rad - b_rad))) <= SAME_ANGLE_TOL_RAD


def rpy_to_matrix(rpy: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) from fixed-axis roll, pitch, yaw (..., 3) in rad."""
    rpy = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def matrix_to_rpy(R: ArrayLike) -> FloatArray:
    """Roll, pitch, yaw (..., 3) in rad of rotation matrices (..., 3, 3); pitch in [-pi/2, pi/2].

    At gimbal lock (pitch = +-pi/2) yaw is set to 0 and the whole rotation goes into roll.
    """
    R = np.asarray(R, dtype=float)
    cp = np.hypot(R[..., 0, 0], R[..., 1, 0])
    pitch = np.arctan2(-R[..., 2, 0], cp)
    regular = cp > _GIMBAL_EPS
    yaw = np.where(regular, np.arctan2(R[..., 1, 0], R[..., 0, 0]), 0.0)
    locked_roll = np.where(R[..., 2, 0] < 0.0, np.arctan2(R[..., 0, 1], R[..., 1, 1]),
                           np.arctan2(-R[..., 0, 1], R[..., 1, 1]))
    roll = np.where(regular, np.arctan2(R[..., 2, 1], R[..., 2, 2]), locked_roll)
    return np.stack([roll, pitch, yaw], axis=-1)


def pose_from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> FloatArray:
    """Homogeneous poses (..., 4, 4) from positions (..., 3) in m and rpy (..., 3) in rad."""
    xyz = np.asarray(xyz, dtype=float)
    R = rpy_to_matrix(rpy)
    T = np.zeros(np.broadcast_shapes(xyz.shape[:-1], R.shape[:-2]) + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = xyz
    T[..., 3, 3] = 1.0
    return T


def xyz_rpy_from_pose(T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split poses (..., 4, 4) into positions (..., 3) in m and rpy (..., 3) in rad."""
    T = np.asarray(T, dtype=float)
    return T[..., :3, 3].copy(), matrix_to_rpy(T[..., :3, :3])


def translation(xyz: ArrayLike) -> FloatArray:
    """Pure translation poses (..., 4, 4) by xyz (..., 3) in m."""
    xyz = np.asarray(xyz, dtype=float)
    T = np.zeros(xyz.shape[:-1] + (4, 4))
    T[..., :, :] = np.eye(4)
    T[..., :3, 3] = xyz
    return T


def Rz(theta: ArrayLike) -> FloatArray:  # noqa: N802 - the usual name of this matrix
    """Homogeneous rotations (..., 4, 4) about z by theta (rad)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2] = T[..., 3, 3] = 1.0
    return T


def invert_pose(T: ArrayLike) -> FloatArray:
    """Inverse of rigid poses (..., 4, 4), using R^T rather than a general matrix inverse."""
    T = np.asarray(T, dtype=float)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros(T.shape)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def object_pose(pivot_xy: ArrayLike, surface_z: float, theta: ArrayLike) -> FloatArray:
    """T_world_object for an object pivoting about a vertical axis.

    The object frame sits on the pivot axis at ``pivot_xy`` (m, world), at the height of the
    support surface ``surface_z`` (m), rotated by ``theta`` (rad, world yaw) about world z.
    """
    T = Rz(theta)
    T[..., 0, 3], T[..., 1, 3] = float(np.asarray(pivot_xy)[0]), float(np.asarray(pivot_xy)[1])
    T[..., 2, 3] = surface_z
    return T


def yaw_of(T: ArrayLike) -> FloatArray:
    """World yaw (rad) of the x axis of poses (..., 4, 4), projected on the horizontal plane."""
    T = np.asarray(T, dtype=float)
    return np.arctan2(T[..., 1, 0], T[..., 0, 0])


def z_tilt(T: ArrayLike) -> FloatArray:
    """Angle (rad) between the z axis of poses (..., 4, 4) and world z (uprightness error)."""
    return np.arccos(np.clip(np.asarray(T, dtype=float)[..., 2, 2], -1.0, 1.0))


# --------------------------------------------------------------------------- task-space regions

def displacement_pose(d: ArrayLike) -> FloatArray:
    """T(d) (..., 4, 4) for TSR displacements d = [x, y, z, roll, pitch, yaw] (..., 6)."""
    d = np.asarray(d, dtype=float)
    return pose_from_xyz_rpy(d[..., :3], d[..., 3:])


def tsr_pose(T0_w: ArrayLike, Tw_e: ArrayLike, d: ArrayLike) -> FloatArray:
    """T_ref_e = T0_w @ T(d) @ Tw_e for displacements d (..., 6)."""
    return np.asarray(T0_w, dtype=float) @ displacement_pose(d) @ np.asarray(Tw_e, dtype=float)


def _angle_excess(a: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Signed angular distance from a to the circular interval [lo, hi] (0 inside).

    Angles are compared modulo 2 pi, so 179 deg is 2 deg outside [-179 deg, 170 deg] on the far
    side rather than 349 deg away.
    """
    width = hi - lo
    rel = np.mod(a - lo, TWO_PI)
    above = rel - width          # past hi by this much, going counter-clockwise
    below = TWO_PI - rel         # short of lo by this much, going clockwise
    out = np.where(above <= below, above, -below)
    return np.where((rel <= width) | (width >= _FULL_CIRCLE), 0.0, out)


def _linear_excess(v: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    return np.where(v < lo, v - lo, np.where(v > hi, v - hi, 0.0))


def tsr_distance(T0_w: ArrayLike, Tw_e: ArrayLike, bounds: ArrayLike,
                 T_ref_e: ArrayLike) -> FloatArray:
    """Displacement (..., 6) from poses T_ref_e (..., 4, 4) to the region; zero inside.

    Components are [m, m, m, rad, rad, rad] in the TSR frame w: how far each coordinate of the
    pose's displacement lies below its min (negative) or above its max (positive).
    An rpy triple is ambiguous ((r, p, y) and (r + pi, pi - p, y + pi) are the same rotation),
    so both are tried and the smaller angular excess wins; otherwise a pose sampled with
    |pitch| > pi/2 would be reported outside its own region.
    """
    b = np.asarray(bounds, dtype=float)
    T_w_d = invert_pose(T0_w) @ np.asarray(T_ref_e, dtype=float) @ invert_pose(Tw_e)
    xyz, rpy = xyz_rpy_from_pose(T_w_d)
    lin = _linear_excess(xyz, b[:3, 0], b[:3, 1])
    alt = np.stack([rpy[..., 0] + math.pi, math.pi - rpy[..., 1], rpy[..., 2] + math.pi], -1)
    ang1 = _angle_excess(rpy, b[3:, 0], b[3:, 1])
    ang2 = _angle_excess(alt, b[3:, 0], b[3:, 1])
    pick2 = (np.linalg.norm(ang2, axis=-1) < np.linalg.norm(ang1, axis=-1))[..., None]
    return np.concatenate([lin, np.where(pick2, ang2, ang1)], axis=-1)


def tsr_sample_displacements(bounds: ArrayLike, rng: np.random.Generator, n: int) -> FloatArray:
    """n displacements (n, 6) drawn uniformly within bounds (6, 2)."""
    b = np.asarray(bounds, dtype=float)
    return rng.uniform(b[:, 0], b[:, 1], size=(int(n), 6))


def grid_axis(lo: float, hi: float, count: int, angular: bool) -> FloatArray:
    """Evenly spaced values on one TSR coordinate.

    A degenerate interval (lo == hi) always yields the single value lo, whatever count says,
    so a grid never holds duplicate poses. count == 1 yields the midpoint. A full-circle
    angular interval leaves out its upper end, which is the same angle as its lower end.
    """
    if count < 1:
        raise ValueError(f"grid count must be >= 1, got {count}")
    if hi <= lo or count == 1:
        return np.array([0.5 * (lo + hi)])
    if angular and hi - lo >= _FULL_CIRCLE:
        return lo + (hi - lo) * np.arange(count) / count
    return np.linspace(lo, hi, count)


def tsr_grid_displacements(bounds: ArrayLike, counts_per_dim: int | Sequence[int]) -> FloatArray:
    """All displacements (m, 6) of a regular grid over bounds (6, 2), x varying slowest.

    ``counts_per_dim`` is one count for every coordinate or six counts; see ``grid_axis`` for
    how degenerate coordinates collapse to a single value.
    """
    b = np.asarray(bounds, dtype=float)
    counts = [int(counts_per_dim)] * 6 if np.isscalar(counts_per_dim) else list(counts_per_dim)
    if len(counts) != 6:
        raise ValueError(f"counts_per_dim needs 6 entries, got {len(counts)}")
    axes = [grid_axis(b[i, 0], b[i, 1], int(counts[i]), i >= 3) for i in range(6)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1)


# --------------------------------------------------------------------------- primitive extents

def box_corners(size_xyz: ArrayLike, T_a_box: ArrayLike) -> FloatArray:
    """The 8 corners (8, 3) in frame a of a box of full size (m) centred at its frame."""
    h = 0.5 * np.asarray(size_xyz, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    T = np.asarray(T_a_box, dtype=float)
    return (signs * h) @ T[:3, :3].T + T[:3, 3]


def primitive_aabb(kind: str, dims: Sequence[float],
                   T_a_prim: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Axis-aligned bounds (lo, hi), each (3,) in m, of a primitive in frame a.

    kinds and dims: box (sx, sy, sz) full sizes; cylinder (radius, length) and capsule (radius,
    length of the straight part, caps add radius at each end), both along the primitive's z;
    sphere (radius,). Exact for all four kinds, not just a bound on the bound.
    """
    T = np.asarray(T_a_prim, dtype=float)
    c = T[:3, 3]
    if kind == "box":
        pts = box_corners(dims, T)
        return pts.min(axis=0), pts.max(axis=0)
    if kind == "sphere":
        r = float(dims[0])
        return c - r, c + r
    r, half = float(dims[0]), 0.5 * float(dims[1])
    axis = np.abs(T[:3, 2])
    if kind == "cylinder":
        ext = axis * half + r * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
    elif kind == "capsule":
        ext = axis * half + r
    else:
        raise ValueError(f"unknown primitive kind {kind!r}")
    return c - ext, c + ext
