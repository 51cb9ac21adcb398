"""Benchmark the collision check (CollisionChecker.is_valid), the planners' hot path.

Per scene: the median time per check over random configurations (repeated; the median of the
repeats), for the checker as it is and, as a same-process baseline, with shape placement done
the way python-fcl's examples do it (``setTransform(Transform(R, t))``), and their ratio. Both
must give the same verdicts; the script fails if they do not.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Callable

import fcl
import numpy as np

from pregrasp_planner import collision
from pregrasp_planner.context import PlanningContext
from wam_sim.scene import available_scenes


def _baseline_place(obj: fcl.CollisionObject, T: np.ndarray) -> None:
    obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))


def _per_check_us(check: Callable[[np.ndarray], bool], Q: np.ndarray,
                  repeats: int) -> tuple[float, list[bool]]:
    times, verdicts = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        verdicts = [check(q) for q in Q]
        times.append((time.perf_counter() - t0) / len(Q) * 1e6)
    return statistics.median(times), verdicts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", nargs="*", default=list(available_scenes()))
    parser.add_argument("--configurations", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.configurations < 1 or args.repeats < 1:
        parser.error("--configurations and --repeats must be >= 1")
    print(f"{'scene':19s} {'checks':>7s} {'valid':>6s} {'ours us':>8s} {'baseline us':>12s} "
          f"{'ratio':>6s}")
    ok = True
    for name in args.scenes:
        ctx = PlanningContext.from_scene(name)
        obj = ctx.scene.default_task.object
        rng = np.random.default_rng(args.seed)
        Q = rng.uniform(ctx.wam.q_lower, ctx.wam.q_upper, (args.configurations, 7))

        def check(q: np.ndarray) -> bool:
            return ctx.checker.is_valid(q, hand_may_touch=(obj,))

        ours, v_ours = _per_check_us(check, Q, args.repeats)
        placed = collision._place
        collision._place = _baseline_place
        try:
            base, v_base = _per_check_us(check, Q, args.repeats)
        finally:
            collision._place = placed
        ok &= v_ours == v_base
        print(f"{name:19s} {len(Q):7d} {sum(v_ours):6d} {ours:8.1f} {base:12.1f} "
              f"{ours / base:6.2f}" + ("" if v_ours == v_base else "  VERDICTS DIFFER"),
              flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
