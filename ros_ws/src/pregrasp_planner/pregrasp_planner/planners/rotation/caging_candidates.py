"""Caging-grasp candidates from the geometry of the handle and of the hand (paper Sec. III-A).

The paper (Chang, Srinivasa, Pollard, ICRA 2010, Sec. III-A, after Diankov et al. 2008): "For
each object model of constrained motion about the rotation axis, the pre-computation phase
generates a set of caging grasps given the geometry of the object and the end effector." This
module generates the candidates; :mod:`.caging` keeps those that pass the caging test (no
penetration at rest, the pivot sweep blocked while the handle is inside the cage volume).

Candidates, all in the OBJECT frame, for the cage frame c of a caging preshape: the ``bh_grasp``
frame g turned about its z so that c's x runs along the caged bar (for 'cage' c = g: x the F1/F2
spread axis, y the closing direction with F3 on +y; for 'spread_cage' c's x is g's y, between F1
and F2 spread to face each other). Every formula below is in c; ``CandidateGrid.T_cage_grasp``
turns a pose to g:

- the bar frame b (:func:`bar_frame`): origin at the middle of the handle bar (the handle
  primitive, a cylinder or capsule), x along the bar axis (the primitive's z), z the roll-0
  approach: horizontally toward the pivot axis for a bar that is not radial (the kettle's and
  watering can's vertical grips: palm facing the body, as their power grasps), else downward
  (the skillet's radial handle: from above); y = z x x;
- ``T_object_grasp = T_object_bar @ Trans(u, 0, 0) @ Rx(roll) @ Rz(side * pi) @ Trans(0, 0, -s)``:
  the bar along the hand's spread axis, the bar axis ``s`` in front of the grasp origin
  (the standoff) along the approach;
- u [m]: every ``bar_step_m`` along the bar, centred on its middle, within the bar length less
  the hand's half width at each end (the whole hand on the bar: |u| <= L/2 - w, w = the outer
  faces of F1/F2 along g x, 0.041 m for the 'cage' preshape); a bar shorter than the hand gets
  its middle only;
- roll [rad]: a full circle about the bar every ``roll_step_deg``, from 0 (index 0 is roll 0;
  angles wrapped to [-pi, pi));
- s [m]: the configured standoffs that keep the bar's whole cross-section inside the cage
  volume's z span (palm face + radius to fingertips - radius);
- side 0/1: the hand as is, or turned 180 deg about its approach axis (F3 on the other side
  of the bar, the hand's x against the bar's).

Candidates through the object (from the body side, into the mounts) are dropped by the caging
test, which also drops those from which the handle escapes; candidates below the support are
kept here (the test is hand vs object only, as in Diankov et al.) and refused at planning time by
the collision check against the world.

Rejected alternative: a regular grid over a per-object ``caging_region`` TSR written in the scene
file (what this replaced). Those regions were the power-grasp approach narrowed (same place on
the handle, same approach direction, +-20 deg of roll), so rotation could only start where a
direct grasp already had IK solutions, the caging set was an author's guess rather than the
geometry, and the kettle with its handle turned 20-50 deg away was not cageable (its body allows
+-50 deg of roll around the bar, the region +-20 deg).

The caged region the rotation's state check uses (:class:`KeptCells`): a hand pose is caging if
it lies on the candidates' manifold (bar along the hand's x and the bar axis in the hand's x-z
plane, within the caging test's perturbation tolerance) and its nearest node of this grid
(within half a step, plus the tolerance) is a kept candidate of the same side.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wam_description.scene import ObjectModel
from wam_description.scene import geometry as geo

from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.planners.rotation.config import (MAX_CAGING_CANDIDATES, STAGE,
                                                       CagingConfig)

__all__ = ["CagingSummary", "CandidateGrid", "KeptCells", "SideSummary", "bar_coordinates",
           "bar_frame", "caging_candidates", "summarize"]

#: A bar within 30 deg of the horizontal direction toward the pivot is radial.
_RADIAL_COS = math.cos(math.radians(30.0))


def _rx(a: np.ndarray) -> np.ndarray:
    """Homogeneous rotations (..., 4, 4) about x by a [rad]."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    T = np.zeros(a.shape + (4, 4))
    T[..., 0, 0] = T[..., 3, 3] = 1.0
    T[..., 1, 1], T[..., 1, 2], T[..., 2, 1], T[..., 2, 2] = c, -s, s, c
    return T


def bar_frame(obj: ObjectModel) -> np.ndarray:
    """T_object_bar (4, 4): the handle bar's frame (module docstring), object frame [m]."""
    prim = obj.handle_primitive
    if prim.kind not in ("cylinder", "capsule"):
        raise ValueError(f"handle {prim.name!r} of {obj.name!r} is a {prim.kind}, not a bar")
    x = prim.T_object_prim[:3, 2] / np.linalg.norm(prim.T_object_prim[:3, 2])
    c = prim.T_object_prim[:3, 3]
    inward = np.array([-c[0], -c[1], 0.0])  # horizontally toward the pivot axis (object z)
    n = np.linalg.norm(inward)
    z = None
    if n > 1e-9 and abs(x @ inward) / n < _RADIAL_COS:
        z = inward - (x @ inward) * x
    if z is None or np.linalg.norm(z) < 1e-9:
        down = np.array([0.0, 0.0, -1.0])
        z = down - (x @ down) * x
        if np.linalg.norm(z) < 1e-9:  # a vertical bar on the pivot axis: any horizontal
            z = np.array([1.0, 0.0, 0.0]) - x[0] * x
    z /= np.linalg.norm(z)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, c
    return T


@dataclass(frozen=True, eq=False)
class CandidateGrid:
    """The candidate grid of one object (module docstring).

    Attributes:
        T_object_bar: (4, 4) the bar frame in the object frame [m].
        positions_m: (nu,) grasp positions u along the bar from its middle [m], increasing.
        rolls_rad: (nr,) rolls about the bar [rad], index k = k * step wrapped to [-pi, pi).
        standoffs_m: (ns,) bar axis in front of the grasp origin along the approach [m].
        T_cage_grasp: (4, 4) the grasp frame in the cage frame, a turn about their common z
            (identity for 'cage'; the bar lies along the cage frame's x, see
            ``config.CAGING_PRESHAPES``). The grid's formulas hold for the cage frame.
    """

    T_object_bar: np.ndarray
    positions_m: np.ndarray
    rolls_rad: np.ndarray
    standoffs_m: np.ndarray
    T_cage_grasp: np.ndarray = field(default_factory=lambda: np.eye(4))

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(nu, nr, ns, 2): grid points per coordinate (u, roll, standoff, side)."""
        return (len(self.positions_m), len(self.rolls_rad), len(self.standoffs_m), 2)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def index(self) -> np.ndarray:
        """(n, 4) integer coordinates (iu, iroll, istandoff, side) of every candidate, C order."""
        return np.stack(np.meshgrid(*[np.arange(c) for c in self.shape], indexing="ij"),
                        axis=-1).reshape(-1, 4)

    def poses(self, index: np.ndarray | None = None) -> np.ndarray:
        """T_object_grasp (n, 4, 4) [m] of the candidates at ``index`` (default: all, C order)."""
        idx = self.index() if index is None else np.asarray(index, dtype=int).reshape(-1, 4)
        u = geo.translation(np.stack([self.positions_m[idx[:, 0]], np.zeros(len(idx)),
                                      np.zeros(len(idx))], axis=-1))
        back = geo.translation(np.stack([np.zeros(len(idx)), np.zeros(len(idx)),
                                         -self.standoffs_m[idx[:, 2]]], axis=-1))
        return (self.T_object_bar @ u @ _rx(self.rolls_rad[idx[:, 1]])
                @ geo.Rz(math.pi * idx[:, 3]) @ back @ self.T_cage_grasp)

    def half_steps(self) -> tuple[float, float, float]:
        """Half the grid spacing along u [m], roll [rad], standoff [m] (0 for a single value)."""
        def half(v: np.ndarray) -> float:
            return 0.5 * float(np.min(np.diff(v))) if len(v) > 1 else 0.0
        dr = math.pi / len(self.rolls_rad) if len(self.rolls_rad) > 1 else 0.0
        return half(self.positions_m), dr, half(self.standoffs_m)


def caging_candidates(obj: ObjectModel, config: CagingConfig, hand_half_width_m: float,
                      cage_z_m: tuple[float, float], bar_yaw_rad: float = 0.0) -> CandidateGrid:
    """The candidate grid of ``obj``'s handle (module docstring).

    Args:
        hand_half_width_m: the caging hand's half width along the bar [m].
        cage_z_m: (palm face, fingertips) z of the cage volume in the grasp frame [m].
        bar_yaw_rad: the bar's direction in the grasp frame, about its z from x [rad].
    Raises:
        PlanningError(INVALID_GOAL): more than ``MAX_CAGING_CANDIDATES`` candidates, or no
            configured standoff keeps the bar inside the cage.
    """
    prim = obj.handle_primitive
    usable = 0.5 * prim.length - hand_half_width_m
    n_u = int(math.floor(2.0 * usable / config.bar_step_m + 1e-9)) + 1 if usable > 0 else 1
    positions = (np.arange(n_u) - 0.5 * (n_u - 1)) * config.bar_step_m
    n_r = int(round(360.0 / config.roll_step_deg))
    rolls = np.asarray(geo.wrap_angle(np.arange(n_r) * 2.0 * math.pi / n_r), dtype=float)
    r = prim.radius
    standoffs = np.array(sorted(s for s in config.standoffs_m
                                if cage_z_m[0] + r <= s <= cage_z_m[1] - r), dtype=float)
    if len(standoffs) == 0:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"no standoff of {config.standoffs_m} m keeps the {2 * r:.3f} m "
                            f"handle of {obj.name!r} inside the cage (z {cage_z_m} m)")
    grid = CandidateGrid(bar_frame(obj), positions, rolls, standoffs, geo.Rz(-bar_yaw_rad))
    if grid.size > MAX_CAGING_CANDIDATES:
        raise PlanningError(STAGE, ErrorCode.INVALID_GOAL,
                            f"the caging grid of {obj.name!r} has {grid.size} candidates "
                            f"{grid.shape}, more than MAX_CAGING_CANDIDATES = "
                            f"{MAX_CAGING_CANDIDATES}; raise bar_step_m or roll_step_deg")
    return grid


def bar_coordinates(T_object_bar: np.ndarray, T_object_grasp: np.ndarray) -> np.ndarray:
    """Bar coordinates (..., 6) of hand poses (..., 4, 4), object frame:

    (u [m] along the bar of the axis point nearest the grasp origin, roll [rad] of the approach
    about the bar, standoff s [m] of the bar axis in front of the grasp origin, side (0: hand x
    along the bar's x, 1: against it), tilt [rad] between the hand's x and the bar, lateral
    offset [m] of the bar axis from the hand's x-z plane). A candidate has tilt = lateral = 0.
    """
    M = geo.invert_pose(T_object_bar) @ np.asarray(T_object_grasp, dtype=float)
    R, p = M[..., :3, :3], M[..., :3, 3]
    side = (R[..., 0, 0] < 0.0).astype(float)  # hand x . bar x
    tilt = np.arccos(np.clip(np.abs(R[..., 0, 0]), -1.0, 1.0))
    roll = np.arctan2(-R[..., 1, 2], R[..., 2, 2])  # hand z in the bar's y-z plane
    # The bar axis in the hand frame (direction a, origin c) and its point q at hand x = 0.
    a = R[..., 0, :]                            # bar x in hand coordinates (row 0 of R)
    c = -np.einsum("...ji,...j->...i", R, p)    # bar origin in hand coordinates (-R^T p)
    ax = np.where(np.abs(a[..., 0]) > 1e-9, a[..., 0], 1.0)
    q = c - (c[..., 0] / ax)[..., None] * a
    u = p[..., 0]  # the bar coordinate of the axis point nearest the grasp origin
    return np.stack([u, roll, q[..., 2], side, tilt, q[..., 1]], axis=-1)


@dataclass(frozen=True, eq=False)
class KeptCells:
    """The caged region of a caging set: the grid cells of its kept candidates (module
    docstring), with the caging test's perturbation tolerance.

    Attributes:
        grid: the candidate grid.
        kept_index: (n, 4) grid coordinates of the kept candidates.
        tol_m: position tolerance [m] (the test's hand offset).
        tol_rad: angle tolerance [rad] (the test's hand tilt).
    """

    grid: CandidateGrid
    kept_index: np.ndarray
    tol_m: float
    tol_rad: float

    def __post_init__(self) -> None:
        g, idx = self.grid, np.asarray(self.kept_index, dtype=int).reshape(-1, 4)
        per_side = {side: (g.positions_m[idx[idx[:, 3] == side, 0]],
                           g.rolls_rad[idx[idx[:, 3] == side, 1]],
                           g.standoffs_m[idx[idx[:, 3] == side, 2]]) for side in (0, 1)}
        hu, hr, hs = g.half_steps()
        object.__setattr__(self, "_T_grasp_cage", geo.invert_pose(g.T_cage_grasp))
        object.__setattr__(self, "_per_side", per_side)
        object.__setattr__(self, "_reach", (hu + self.tol_m, hr + self.tol_rad, hs + self.tol_m))

    def contains(self, T_object_grasp: np.ndarray) -> bool | np.ndarray:
        """Whether the hand at T_object_grasp (4, 4), or at each of (m, 4, 4), is in a kept
        candidate's cell (a bool, or an (m,) bool array)."""
        T_object_cage = np.asarray(T_object_grasp, dtype=float) @ self._T_grasp_cage  # type: ignore[attr-defined]
        coords = bar_coordinates(self.grid.T_object_bar, T_object_cage)
        if coords.ndim == 1:
            return bool(self._in_cells(coords[None])[0])
        return self._in_cells(coords)

    def _in_cells(self, coords: np.ndarray) -> np.ndarray:
        """(m,) bool for bar coordinates (m, 6): the hand within the tolerances of the bar
        and within reach of a kept cell of its side."""
        u, roll, s, side, tilt, lateral = coords.T
        inside = (tilt <= self.tol_rad) & (np.abs(lateral) <= self.tol_m)
        ru, rr, rs = self._reach  # type: ignore[attr-defined]
        for hand_side in (0, 1):
            rows = np.flatnonzero(inside & (side == hand_side))
            if rows.size == 0:
                continue
            us, rolls, ss = self._per_side[hand_side]  # type: ignore[attr-defined]
            d_roll = np.abs((roll[rows, None] - rolls + math.pi) % (2.0 * math.pi) - math.pi)
            inside[rows] = np.any((np.abs(u[rows, None] - us) <= ru) & (d_roll <= rr)
                                  & (np.abs(s[rows, None] - ss) <= rs), axis=1)
        return inside


@dataclass(frozen=True)
class SideSummary:
    """Where on the handle the kept caging grasps of one hand side are.

    Attributes:
        side: 0 (hand x along the bar frame's x) or 1 (turned 180 deg about the approach).
        kept: kept grasps of this side.
        positions_m: (min, max) grasp position along the bar from its middle [m].
        roll_arcs_deg: kept rolls about the bar as arcs (first, last) [deg] going
            counter-clockwise in steps of the grid (a full circle is (-180, 180 - step)).
        standoffs_m: the standoffs [m] that have kept grasps.
    """

    side: int
    kept: int
    positions_m: tuple[float, float]
    roll_arcs_deg: tuple[tuple[float, float], ...]
    standoffs_m: tuple[float, ...]


@dataclass(frozen=True)
class CagingSummary:
    """How many caging candidates of an object were tested and kept, and where.

    Attributes:
        object_name: the object.
        tested: candidates tested.
        kept: candidates kept.
        grid_shape: (positions, rolls, standoffs, sides) of the candidate grid.
        sides: one :class:`SideSummary` per side with kept grasps.
    """

    object_name: str
    tested: int
    kept: int
    grid_shape: tuple[int, int, int, int]
    sides: tuple[SideSummary, ...]

    def text(self) -> str:
        """One line per side, for notes and logs."""
        lines = [f"{self.object_name}: {self.kept} of {self.tested} candidates cage "
                 f"(grid {self.grid_shape[0]} positions x {self.grid_shape[1]} rolls x "
                 f"{self.grid_shape[2]} standoffs x 2 sides)"]
        for s in self.sides:
            arcs = ", ".join(f"{a:g}..{b:g}" for a, b in s.roll_arcs_deg)
            lines.append(f"  side {s.side}: {s.kept} kept; bar position "
                         f"{s.positions_m[0] * 100:+.1f}..{s.positions_m[1] * 100:+.1f} cm; "
                         f"roll {arcs} deg; standoff "
                         f"{', '.join(f'{v * 100:.1f}' for v in s.standoffs_m)} cm")
        return "\n".join(lines)


def _arcs(indices: np.ndarray, n: int) -> list[tuple[int, int]]:
    """Runs of consecutive indices on a circle of n: (first, last) index pairs."""
    present = np.zeros(n, dtype=bool)
    present[np.asarray(indices, dtype=int)] = True
    if present.all():
        return [(n // 2, n // 2 - 1)]  # the whole circle, from -180 deg
    start = int(np.argmin(present))  # an index not present: runs do not wrap past it
    runs, first = [], None
    for i in range(start, start + n + 1):
        k = i % n
        if present[k] and first is None:
            first = k
        elif not present[k] and first is not None:
            runs.append((first, (k - 1) % n))
            first = None
    return runs


def summarize(object_name: str, grid: CandidateGrid, kept_index: np.ndarray) -> CagingSummary:
    """The :class:`CagingSummary` of a caging set (its grid and kept grid coordinates)."""
    idx = np.asarray(kept_index, dtype=int).reshape(-1, 4)
    deg = np.degrees(grid.rolls_rad)
    sides = []
    for side in (0, 1):
        mine = idx[idx[:, 3] == side]
        if len(mine) == 0:
            continue
        u = grid.positions_m[mine[:, 0]]
        arcs = tuple((round(float(deg[a]), 6), round(float(deg[b]), 6))
                     for a, b in _arcs(mine[:, 1], len(deg)))
        sides.append(SideSummary(side, len(mine), (float(u.min()), float(u.max())), arcs,
                                 tuple(float(v) for v in grid.standoffs_m[np.unique(mine[:, 2])])))
    return CagingSummary(object_name, grid.size, len(idx), grid.shape, tuple(sides))
