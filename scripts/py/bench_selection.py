"""Benchmark transition selection on every scene (issue: <= 0.5 s per scene on 2 cores).

Reports, per scene, the median and max of N full selections (36 orientations, 3 grasps per
region, every IK solution of the J3 sweep), the throughput of IK, collision checking and cost
evaluation measured inside those runs, and, as a same-process baseline, the direct mode
(theta_i only) with its ratio.
"""
from __future__ import annotations

import argparse
import statistics
import time

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import PlanningError
from pregrasp_planner.selection.transition import SelectionConfig, select_transition
from wam_description.scene import available_scenes


def _timed(ctx: PlanningContext, obj: str, theta: float, config: SelectionConfig):
    start = time.perf_counter()
    try:
        result = select_transition(ctx, obj, theta, config)
    except PlanningError as err:
        return time.perf_counter() - start, None, err
    return time.perf_counter() - start, result, None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7, help="selections per scene (default 7)")
    parser.add_argument("--scenes", nargs="*", default=list(available_scenes()))
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    print(f"{'scene':20s} {'median s':>9s} {'max s':>7s} {'direct s':>9s} {'ratio':>6s} "
          f"{'IK sol/s':>9s} {'checks/s':>9s} {'costs/s':>9s}  theta_i -> theta_t")
    for name in args.scenes:
        ctx = PlanningContext.from_scene(name)
        obj = ctx.scene.default_task.object
        theta_i = ctx.scene.objects[obj].theta_initial_rad
        _timed(ctx, obj, theta_i, SelectionConfig())  # warm-up (imports, caches)
        times, direct_times, result = [], [], None
        ik_time = check_time = cost_time = 0.0
        for _ in range(args.runs):
            dt, result, err = _timed(ctx, obj, theta_i, SelectionConfig())
            times.append(dt)
            ddt, _, _ = _timed(ctx, obj, theta_i, SelectionConfig(method="direct"))
            direct_times.append(ddt)
        if result is None:
            print(f"{name:20s} selection failed: {err}")
            continue
        # Throughputs from separate micro-runs over this selection's own inputs.
        import numpy as np
        from pregrasp_planner.selection.transition import grasp_poses
        poses = np.concatenate([grasp_poses(ctx, obj, c.theta_rad, 3) for c in result.candidates])
        t0 = time.perf_counter()
        sols = ctx.ik.solve_batch(poses, free_step_rad=0.1)
        ik_time = time.perf_counter() - t0
        Q = np.concatenate([s for s in sols if len(s)])[:3000]
        t0 = time.perf_counter()
        for q in Q:
            ctx.checker.is_valid(q)
        check_time = time.perf_counter() - t0
        t0 = time.perf_counter()
        ctx.payload.costs(Q)
        cost_time = time.perf_counter() - t0
        med, dmed = statistics.median(times), statistics.median(direct_times)
        n_sol = sum(len(s) for s in sols)
        print(f"{name:20s} {med:9.3f} {max(times):7.3f} {dmed:9.3f} {med / dmed:6.1f} "
              f"{n_sol / ik_time:9.0f} {len(Q) / check_time:9.0f} {len(Q) / cost_time:9.0f}  "
              f"{np.degrees(theta_i):6.1f} -> {np.degrees(result.theta_target_rad):6.1f} deg "
              f"(N = {result.target.num_configurations}, q_t = {len(result.target_costs)})")


if __name__ == "__main__":
    main()
