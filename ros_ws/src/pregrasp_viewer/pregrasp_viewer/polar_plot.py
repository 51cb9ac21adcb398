"""s(theta) as a polar plot image for the view's panel (matplotlib, Agg; no display needed).

The angle is the object's yaw theta in the world (0 along world x, counter-clockwise seen
from above, as in the 3D view); the radius is s(theta) (lower is better). Orientations with
no feasible configuration (s = inf) are grey crosses on the rim; theta_i and theta_t are
radial lines.
"""
from __future__ import annotations

import io

import numpy as np

from pregrasp_viewer.selection_scores import SelectionScores

__all__ = ["polar_image"]


def polar_image(scores: SelectionScores, note: str = "", size_px: int = 360) -> np.ndarray:
    """(size_px, size_px, 3) uint8 RGB image of `scores`; `note` goes under the title."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from PIL import Image

    dpi = 100
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="polar")
    order = np.argsort(np.mod(scores.theta_rad, 2 * np.pi))
    theta = np.mod(scores.theta_rad[order], 2 * np.pi)
    s = scores.score[order]
    finite = np.isfinite(s) & (s > 0)
    r = np.full(s.shape, np.nan)
    r[finite] = np.log10(s[finite])
    lo = float(np.floor(r[finite].min())) if finite.any() else 0.0
    rim = float(np.ceil(r[finite].max() + 0.05)) if finite.any() else 1.0
    closed = np.append(r, r[:1])
    ax.plot(np.append(theta, theta[:1]), closed, "-o", color="#1f77b4", markersize=3,
            linewidth=1.2, label="log10 s(θ)")
    ax.plot(theta[~finite], np.full((~finite).sum(), rim), "x", color="0.5", markersize=4,
            label="infeasible")
    for value, color, label in ((scores.theta_initial_rad, "#d62728", "θi"),
                                (scores.theta_target_rad, "#2ca02c", "θt")):
        ax.plot([value, value], [lo, rim], color=color, linewidth=2, label=label)
    ax.set_ylim(lo, rim)
    ticks = np.arange(lo, rim + 0.5)
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"1e{int(t)}" for t in ticks], fontsize=6, color="0.4")
    ax.tick_params(axis="x", labelsize=7)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.14), fontsize=7, ncol=4,
              frameon=False)
    title = f"s(θ), {scores.object_name}" + (f" ({scores.scene}, recomputed)" if scores.scene
                                             else " (as recorded)")
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.92, top=0.84, bottom=0.1)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return np.asarray(Image.open(buf).convert("RGB"))
