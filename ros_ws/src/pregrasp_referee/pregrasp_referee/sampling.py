"""Samples along a joint path, and how the validators name where they are.

``point 3`` is a path point, ``point 3+0.40`` 40 % of the way from point 3 to point 4.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["wrap", "loc", "as_path", "fractions", "interpolate"]

_TWO_PI = 2.0 * math.pi


def wrap(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) wrapped into [-pi, pi) [rad]."""
    return np.mod(np.asarray(a, dtype=float) + math.pi, _TWO_PI) - math.pi


def loc(i: int, s: float) -> str:
    """Where a sample is: path point i, or fraction s of the way on to point i + 1."""
    return f"point {i}" if s < 1e-9 else f"point {i}+{s:.2f}"


def as_path(path: np.ndarray, finite: bool = True) -> np.ndarray:
    """``path`` as an (n, 7) float array (n >= 1; finite unless ``finite`` is False)."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 7 or len(p) == 0:
        raise ValueError(f"a path is an (n, 7) array with n >= 1, got shape {p.shape}")
    if finite and not np.all(np.isfinite(p)):
        raise ValueError("the path has non-finite values (check_limits names them)")
    return p


def fractions(path: np.ndarray, resolution_rad: float,
              thetas: np.ndarray | None = None) -> list[tuple[int, float]]:
    """(segment i, fraction s) of every sample <= resolution_rad apart (max-norm over the
    joints and, with ``thetas``, the pivot angle [rad]): ``path[i] + s (path[i+1] - path[i])``,
    the last point as (n - 1, 0)."""
    th = np.zeros(len(path)) if thetas is None else np.asarray(thetas, dtype=float)
    out: list[tuple[int, float]] = []
    for i in range(len(path) - 1):
        span = max(float(np.max(np.abs(path[i + 1] - path[i]))),
                   abs(float(wrap(th[i + 1] - th[i]))))
        n = max(1, math.ceil(span / resolution_rad))
        out += [(i, k / n) for k in range(n)]
    return out + [(len(path) - 1, 0.0)]


def interpolate(path: np.ndarray, resolution_rad: float, thetas: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray | None, list[str]]:
    """Samples every <= resolution_rad (max-norm, joints and pivot angle) along the polyline.

    Returns (Q (m, 7), thetas (m,) or None, location strings)."""
    th = np.zeros(len(path)) if thetas is None else np.asarray(thetas, dtype=float)
    Q, T, locs = [], [], []
    for i, s in fractions(path, resolution_rad, thetas):
        j = min(i + 1, len(path) - 1)
        Q.append(path[i] + s * (path[j] - path[i]))
        T.append(th[i] + s * float(wrap(th[j] - th[i])))
        locs.append(loc(i, s))
    return np.array(Q), (np.array(T) if thetas is not None else None), locs
