"""Colours of a path's payload cost c(q) [1/N]: matplotlib's 'plasma' from 0 to 0.85, dark
blue (low cost, a large payload margin) through magenta to orange (high cost); its light
yellow end is left out, which vanishes on the view's white floor."""
from __future__ import annotations

import numpy as np
from matplotlib import colormaps

__all__ = ["COLORMAP", "cost_colors", "cost_range"]

COLORMAP = "plasma"
COLORMAP_SPAN = (0.0, 0.85)   # the part of the colormap used, low to high cost


def cost_range(costs: np.ndarray) -> tuple[float, float]:
    """(low, high) of the finite costs [1/N]; (0, 1) when none is finite; a constant path
    gets a range of width 1e-12 around its value."""
    finite = np.asarray(costs, float)[np.isfinite(costs)]
    if not finite.size:
        return 0.0, 1.0
    lo, hi = float(finite.min()), float(finite.max())
    return (lo, hi) if hi > lo else (lo - 5e-13, hi + 5e-13)


def cost_colors(costs: np.ndarray, lo: float | None = None,
                hi: float | None = None) -> np.ndarray:
    """(K, 3) uint8 RGB of each cost, its value scaled to [lo, hi] (default: cost_range);
    an infinite cost (no payload at all) is drawn red."""
    costs = np.asarray(costs, dtype=float)
    if lo is None or hi is None:
        lo, hi = cost_range(costs)
    u = np.clip((np.nan_to_num(costs, posinf=hi) - lo) / (hi - lo), 0.0, 1.0)
    u = COLORMAP_SPAN[0] + u * (COLORMAP_SPAN[1] - COLORMAP_SPAN[0])
    rgb = (np.asarray(colormaps[COLORMAP](u))[:, :3] * 255.0).round().astype(np.uint8)
    rgb[~np.isfinite(costs)] = (220, 30, 30)
    return rgb
