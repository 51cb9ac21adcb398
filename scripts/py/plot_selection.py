"""Plot a transition selection: s(theta) (polar), the cost distribution per theta, theta_i and
theta_t, and the winning posture. Writes a PNG (default docs/selection_<scene>.png)."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from pregrasp_planner.context import PlanningContext  # noqa: E402
from pregrasp_planner.errors import PlanningError  # noqa: E402
from pregrasp_planner.selection.transition import (  # noqa: E402
    SelectionConfig, SelectionResult, select_transition)
from wam_description.scene import SceneError, available_scenes  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _box_edges(size, T):
    sx, sy, sz = np.asarray(size) / 2
    corners = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
    world = corners @ T[:3, :3].T + T[:3, 3]
    edges = [(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6),
             (5, 7), (6, 7)]
    return [(world[a], world[b]) for a, b in edges]


def _draw_posture(ax, ctx: PlanningContext, q: np.ndarray, object_name: str, theta: float):
    model, data = ctx.wam.model, ctx.wam.model.createData()
    pin.framesForwardKinematics(model, data, q)
    chain = ["wam_shoulder", "wam_link3", "wam_link4", "wam_link7", "bh_base", "bh_grasp"]
    pts = np.array([data.oMf[model.getFrameId(f)].translation for f in chain
                    if model.existFrame(f)])
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color="tab:red", lw=3, ms=4, label="arm")
    for box in ctx.scene.furniture:
        for a, b in _box_edges(box.size_xyz_m, box.T_world_box):
            ax.plot(*zip(a, b), color="0.6", lw=0.8)
    obj = ctx.scene.objects[object_name]
    T_obj = obj.T_world_object(theta)
    for prim in obj.geometry:
        T = T_obj @ prim.T_object_prim
        ax.scatter(*T[:3, 3], color="tab:blue", s=30)
    handle = T_obj @ obj.handle_primitive.T_object_prim
    ax.scatter(*handle[:3, 3], color="tab:green", s=60, label="handle")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    centre = pts.mean(axis=0)
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - 0.6, c + 0.6)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=35, azim=-135)  # from behind-left of the robot, looking forward
    ax.legend(loc="upper left", fontsize=7)


def _plot_scores(ax: Axes, result: SelectionResult, theta_i: float) -> None:
    """Polar bars of 1/s(theta) with theta_i and theta_t (rad) marked."""
    cands = result.candidates
    thetas = np.array([c.theta_rad for c in cands])
    scores = np.array([c.score for c in cands])
    finite = np.isfinite(scores)
    # Plot 1/s so that better orientations stand out (s itself spans orders of magnitude).
    quality = np.where(finite, 1.0 / np.where(finite, scores, 1.0), 0.0)
    ax.bar(thetas, quality, width=np.radians(8), color=np.where(finite, "tab:blue", "0.8"))
    ax.plot([theta_i, theta_i], [0, quality.max()], color="tab:orange", lw=2, label="theta_i")
    ax.plot([result.theta_target_rad] * 2, [0, quality.max()], color="tab:red", lw=2,
            label="theta_t")
    ax.set_title("1 / s(theta): larger is better\n(world yaw of the object)", fontsize=9)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.1, -0.15))


def _plot_costs(ax: Axes, result: SelectionResult, theta_i: float) -> None:
    """Payload-cost boxes [1/N] per feasible orientation (deg), 10th percentile in red."""
    feasible = [c for c in result.candidates if c.num_configurations]
    ax.boxplot([c.costs for c in feasible], positions=[math.degrees(c.theta_rad) for c in feasible],
               widths=6, showfliers=False, manage_ticks=False)
    for c in feasible:
        ax.plot(math.degrees(c.theta_rad), c.percentile_cost, "_", color="tab:red", ms=10)
    ax.axvline(math.degrees(theta_i), color="tab:orange", label="theta_i")
    ax.axvline(math.degrees(result.theta_target_rad), color="tab:red", label="theta_t")
    ax.set_xlabel("theta [deg]")
    ax.set_ylabel("payload cost c(q) [1/N] (red: 10th percentile)")
    ax.set_title("cost distribution per orientation", fontsize=9)
    ax.legend(fontsize=7)


def _plot_winner(ax: Axes, ctx: PlanningContext, result: SelectionResult, object_name: str) -> None:
    """The best configuration at theta_t with its payload [N] and limiting joint."""
    best_q = result.target_configurations[0]
    _draw_posture(ax, ctx, best_q, object_name, result.theta_target_rad)
    p = ctx.payload.payload_n(best_q)
    joint = ctx.payload.limiting_joint(best_q) + 1
    ax.set_title(f"winning posture at theta_t = {math.degrees(result.theta_target_rad):.0f} deg"
                 f"\npayload p = {p:.1f} N, limiting joint J{joint}", fontsize=9)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("scene", help=f"one of {', '.join(available_scenes())} or a YAML path")
    parser.add_argument("--object", help="object to fetch (default: the scene's task)")
    parser.add_argument("--theta-deg", type=float, help="presented orientation (default: scene)")
    parser.add_argument("--out", type=Path, help="PNG path (default docs/selection_<scene>.png)")
    args = parser.parse_args()
    try:
        ctx = PlanningContext.from_scene(args.scene)
    except SceneError as err:
        print(f"plot_selection: {err}", file=sys.stderr)
        return 2
    name = args.object or ctx.scene.default_task.object
    try:
        obj = ctx.object(name)
        theta_i = obj.theta_initial_rad if args.theta_deg is None else math.radians(args.theta_deg)
        result = select_transition(ctx, name, theta_i, SelectionConfig())
    except PlanningError as err:
        print(f"plot_selection: {err}", file=sys.stderr)
        return 1
    fig = plt.figure(figsize=(15, 5))
    _plot_scores(fig.add_subplot(1, 3, 1, projection="polar"), result, theta_i)
    _plot_costs(fig.add_subplot(1, 3, 2), result, theta_i)
    _plot_winner(fig.add_subplot(1, 3, 3, projection="3d"), ctx, result, name)
    fig.suptitle(f"{ctx.scene.name}: {name}, theta_i = {math.degrees(theta_i):.0f} deg -> "
                 f"theta_t = {math.degrees(result.theta_target_rad):.0f} deg "
                 f"({result.planning_time_s:.2f} s)")
    out = args.out or ROOT / "docs" / f"selection_{ctx.scene.name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(out)
    return 0

if __name__ == "__main__":
    sys.exit(main())
