"""Figures and the results page from an experiments results file (scripts/experiments).

Writes, into --out-dir (default docs/results/): fig4_success.png (success rate vs initial
orientation, polar, both methods), fig5_transport_cost.png (transport path cost: direct vs
pregrasp split by rotation / selected direct grasp), fig6_cost_along_path.png (cost along the
path of each method's median-cost trial) and README.md (tables, the invariants, and our numbers
beside the paper's, the scene layout procedure and, with --baseline-settings-hash, an earlier
grid's numbers beside these). Everything is computed from the results file and the code.

  scripts/report                                   # docs/results/results.jsonl
  scripts/report --results docs/results/quick.jsonl --out-dir /tmp/quick_report
  scripts/report --settings-hash NEW --baseline-settings-hash OLD   # OLD's numbers beside
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import experiments_lib as lib  # noqa: E402
import report_lib as rl  # noqa: E402
from report_page import write_page  # noqa: E402

COLORS = {"direct": "tab:red", "pregrasp": "tab:blue"}
LABELS = {"direct": "direct grasping", "pregrasp": "pre-grasp rotation (ours)"}
FIGURES = ("fig4_success.png", "fig5_transport_cost.png", "fig6_cost_along_path.png")


def _grid(n: int, polar: bool = False):
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.6 * rows), squeeze=False,
                             subplot_kw={"projection": "polar"} if polar else None)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _empty(ax) -> None:
    ax.text(0.5, 0.5, "no successful plan", transform=ax.transAxes, ha="center", va="center",
            color="0.4")


def fig4(res: rl.Results, path: Path) -> None:
    """Success rate vs presented orientation (the handle's world yaw), one polar axis per
    scene; the dashed ray is 'handle toward the robot'."""
    fig, axes = _grid(len(res.scenes), polar=True)
    for ax, scene in zip(axes, res.scenes):
        for k, method in enumerate(lib.METHODS):
            table = rl.success_by_theta(res, scene, method)
            if not table:
                continue
            th = [math.radians(t) for t in table]
            rate = [s / n for s, n in table.values()]
            # Two rings so the methods do not hide each other at 0 and 1.
            r = [0.15 + 0.85 * x - 0.04 * k for x in rate]
            ax.plot(th + th[:1], r + r[:1], "-", color=COLORS[method], alpha=0.35, lw=1)
            ax.scatter(th, r, s=22, color=COLORS[method], label=LABELS[method], zorder=3,
                       marker="o" if method == "pregrasp" else "x")
        toward = math.radians(rl.handle_toward_robot_deg(scene))
        ax.plot([toward, toward], [0, 1.05], "k--", lw=1)
        ax.annotate("handle toward robot", (toward, 1.08), fontsize=7, ha="center")
        ax.set_ylim(0, 1.1)
        ax.set_yticks([0.15, 0.575, 1.0], ["0", "0.5", "1"], fontsize=7)
        ax.set_title(scene, fontsize=10, pad=14)
    axes[0].legend(loc="lower left", bbox_to_anchor=(-0.25, -0.2), fontsize=8)
    fig.suptitle("Fig. 4 analogue: success rate vs initial orientation (radius; angle = "
                 "handle yaw)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig5(res: rl.Results, path: Path) -> None:
    """Box plots of the transport path cost of successful plans, per Fig. 5 column."""
    fig, axes = _grid(len(res.scenes))
    for ax, scene in zip(axes, res.scenes):
        groups = rl.costs(res, scene)
        data = [groups[g] for g in rl.COST_GROUPS]
        present = [i for i, d in enumerate(data) if d]
        if present:
            ax.boxplot([data[i] for i in present], positions=[i + 1 for i in present],
                       widths=0.5, showfliers=False)
        for i, d in enumerate(data):
            ax.scatter([i + 1] * len(d), d, marker="x" if i == 0 else "o", s=18,
                       color=COLORS["direct" if i == 0 else "pregrasp"], alpha=0.7, zorder=3,
                       facecolors="none" if i else None)
        ax.set_xticks([1, 2, 3], [f"{g}\n(n = {len(d)})".replace("pregrasp: ", "pregrasp:\n")
                                  for g, d in zip(rl.COST_GROUPS, data)], fontsize=7)
        ax.set_xlim(0.4, 3.6)
        ax.set_ylabel("transport path cost [rad/N]", fontsize=8)
        ax.set_title(scene, fontsize=10)
        if not present:
            _empty(ax)
    fig.suptitle("Fig. 5 analogue: transport path cost of the successful plans", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig6(res: rl.Results, path: Path) -> None:
    """Cost c(q) [1/N] along the transport path (joint-space arc length) of the median-cost
    successful trial of each method."""
    fig, axes = _grid(len(res.scenes))
    for ax, scene in zip(axes, res.scenes):
        for method in lib.METHODS:
            t = rl.median_trial(res, scene, method)
            if t is None:
                continue
            tr = t["transport"]
            ax.plot(tr["arc_length_rad"], tr["costs_along"], color=COLORS[method],
                    label=f"{LABELS[method]}: {t['theta_deg']:g} deg, seed {t['seed']}, "
                          f"cost {tr['cost']:.3g}")
        ax.set_xlabel("path length in joint space [rad]", fontsize=8)
        ax.set_ylabel("cost c(q) [1/N]", fontsize=8)
        ax.set_title(scene, fontsize=10)
        if ax.lines:
            ax.legend(fontsize=7)
        else:
            _empty(ax)
    fig.suptitle("Fig. 6 analogue: cost along the transport path, median-cost trial",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--results", type=Path, default=lib.DEFAULT_RESULTS)
    p.add_argument("--out-dir", type=Path, default=None,
                   help="where the figures and README.md go (default: the results file's "
                        "directory for results.jsonl, else a folder named after the file, "
                        "e.g. docs/results/quick/ for quick.jsonl)")
    p.add_argument("--settings-hash", default=None,
                   help="which settings' trials to report (default: the last run's)")
    p.add_argument("--baseline-settings-hash", default=None, metavar="HASH",
                   help="also show this settings hash's trials of the same file (an earlier "
                        "world's grid) beside the reported ones (default: no comparison)")
    args = p.parse_args(argv)
    res = rl.load(args.results, args.settings_hash)
    baseline = None
    if args.baseline_settings_hash:
        baseline = rl.load(args.results, args.baseline_settings_hash)
        if not baseline.trials:
            raise SystemExit(f"report: no trials of settings {args.baseline_settings_hash} in "
                             f"{args.results}")
    out = args.out_dir or (args.results.parent if args.results.stem == "results"
                           else args.results.parent / args.results.stem)
    out.mkdir(parents=True, exist_ok=True)
    for name, draw in zip(FIGURES, (fig4, fig5, fig6)):
        draw(res, out / name)
    page = write_page(res, out / "README.md", FIGURES, baseline)
    print(f"report: {len(res.trials)} trials (settings {res.settings_hash}"
          f"{', QUICK run' if res.quick else ''}) -> {page} and {', '.join(FIGURES)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
