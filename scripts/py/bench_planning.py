"""Benchmark whole plans: for each scene and a sweep of presented orientations, the direct
baseline vs pre-grasp rotation: success and planning time per stage (median, max), the time
of the plans that failed, and the 1-minute load average when the row was printed.

The direct method runs in the same process on the same inputs, so the ratio pregrasp/direct
is a same-process baseline comparison (the paper's Table I compares the same two). Each
scene's context is warmed up first, as the planner nodes do at start-up (the selection cache,
the caging sets and hand sweeps: `warm_selection_cache`, `warm_rotation`); that time is
printed, not counted in the plans'.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.planners.rotation.planner import warm_rotation
from pregrasp_planner.selection.transition import warm_selection_cache
from pregrasp_planner.task.pipeline import PipelineConfig, plan_fetch
from wam_description.scene import available_scenes

STAGES = ("selection", "approach", "rotation", "reach", "transport")


def _fmt(values: list[float]) -> str:
    if not values:
        return "      -       -"
    return f"{statistics.median(values):7.2f} {max(values):7.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", nargs="*", default=list(available_scenes()))
    parser.add_argument("--theta-step-deg", type=float, default=45.0,
                        help="presented orientations swept in this step (default 45)")
    parser.add_argument("--seeds", type=int, default=1)
    args = parser.parse_args()
    if not (0 < args.theta_step_deg <= 360) or args.seeds < 1:
        parser.error("--theta-step-deg must be in (0, 360] and --seeds >= 1")
    config = PipelineConfig()
    thetas = np.radians(np.arange(0.0, 360.0, args.theta_step_deg))
    print(f"{'scene':19s} {'method':8s} {'ok':>7s}  {'total med/max s':>15s}  " +
          "  ".join(f"{s + ' med/max':>15s}" for s in STAGES) +
          f"  {'failed med/max s':>16s}  load")
    all_totals: dict[str, list[float]] = {"pregrasp": [], "direct": []}
    for name in args.scenes:
        ctx = PlanningContext.from_scene(name)
        obj = ctx.scene.default_task.object
        t0 = time.perf_counter()
        warm_selection_cache(ctx, obj, config.selection, ctx.scene.default_task.destination)
        warm_rotation(ctx, obj, config.rotation)
        print(f"{name:19s} context warm-up (selection cache, caging sets, hand sweeps): "
              f"{time.perf_counter() - t0:.2f} s", flush=True)
        rows = {}
        for method in ("direct", "pregrasp"):
            totals, per_stage = [], {s: [] for s in STAGES}  # of the successful plans
            failed: list[float] = []  # planning time of the plans that failed [s]
            for theta in thetas:
                for seed in range(args.seeds):
                    t0 = time.perf_counter()
                    plan = plan_fetch(ctx, obj, method=method, theta_initial_rad=float(theta),
                                      config=config, seed=seed)
                    elapsed_s = time.perf_counter() - t0
                    if not plan.success:
                        failed.append(elapsed_s)
                    else:
                        totals.append(elapsed_s)
                        for s in STAGES:
                            if plan.stage(s) is not None:
                                per_stage[s].append(plan.stage(s).planning_time_s)
            rows[method] = totals
            all_totals[method] += totals
            n = len(totals) + len(failed)
            print(f"{name:19s} {method:8s} {len(totals):3d}/{n:<3d}  {_fmt(totals):>15s}  " +
                  "  ".join(f"{_fmt(per_stage[s]):>15s}" for s in STAGES) +
                  f"  {_fmt(failed):>16s}  {os.getloadavg()[0]:4.2f}", flush=True)
        if rows["direct"] and rows["pregrasp"]:
            ratio = statistics.median(rows["pregrasp"]) / statistics.median(rows["direct"])
            print(f"{'':19s} pregrasp/direct median planning time of successful plans: "
                  f"{ratio:.2f}")
    for method, totals in all_totals.items():
        if totals:
            print(f"all scenes {method:8s}: median {statistics.median(totals):.2f} s, "
                  f"max {max(totals):.2f} s over {len(totals)} successful plans")
    return 0


if __name__ == "__main__":
    sys.exit(main())
