"""Benchmark the collision check (CollisionChecker.is_valid), the planners' hot path.

Per scene: the median time per check (the median of the repeats) over random configurations
and over configurations at the edge of contact (bisected between a free and a colliding one,
like the states planners spend their time on near a grasp), for the checker as it is
(pinocchio + coal broadphase in C++, :mod:`pregrasp_planner.collision.arm_geometry`) and, as a
same-process baseline, the same question asked with python-fcl (``is_valid_fcl``: every shape
placed from Python, then broadphase manager queries), and their ratio. Ours keeps
``collision.CONTACT_MARGIN_M`` of clearance and python-fcl none, so near contact ours may call a
few configurations colliding that fcl calls free (column "stricter"); the script fails if ours
ever calls free a configuration that fcl calls colliding.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Callable

import numpy as np

from pregrasp_planner.collision import checker as collision
from pregrasp_planner.context import PlanningContext
from wam_description.scene import available_scenes


def _edge_of_contact(check: Callable[[np.ndarray], bool], Q: np.ndarray) -> np.ndarray:
    """Pairs (free, colliding) of Q bisected 10 times: both ends of each, near contact."""
    free, hit = [q for q in Q if check(q)], [q for q in Q if not check(q)]
    out = []
    for a, b in zip(free, hit):
        for _ in range(10):
            m = 0.5 * (a + b)
            a, b = (m, b) if check(m) else (a, m)
        out += [a, b]
    return np.array(out).reshape(-1, 7)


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
    print(f"ours keeps {collision.CONTACT_MARGIN_M * 1e3:g} mm clearance; 'stricter': "
          "configurations ours calls colliding and python-fcl free")
    print(f"{'scene':19s} {'set':8s} {'checks':>7s} {'valid':>6s} {'ours us':>8s} "
          f"{'baseline us':>12s} {'ratio':>6s} {'stricter':>8s}")
    ok = True
    for name in args.scenes:
        ctx = PlanningContext.from_scene(name)
        touch = (ctx.scene.default_task.object,)
        rng = np.random.default_rng(args.seed)

        def ours(q: np.ndarray) -> bool:
            return ctx.checker.is_valid(q, hand_may_touch=touch)

        def baseline(q: np.ndarray) -> bool:
            return ctx.checker.is_valid_fcl(q, hand_may_touch=touch)

        random = rng.uniform(ctx.wam.q_lower, ctx.wam.q_upper, (args.configurations, 7))
        for label, Q in (("random", random), ("contact", _edge_of_contact(baseline, random))):
            t_ours, v_ours = _per_check_us(ours, Q, args.repeats)
            t_base, v_base = _per_check_us(baseline, Q, args.repeats)
            unsafe = sum(o and not b for o, b in zip(v_ours, v_base))
            stricter = sum(b and not o for o, b in zip(v_ours, v_base))
            ok &= unsafe == 0
            print(f"{name:19s} {label:8s} {len(Q):7d} {sum(v_ours):6d} {t_ours:8.1f} "
                  f"{t_base:12.1f} {t_ours / t_base:6.2f} {stricter:8d}"
                  + (f"  {unsafe} FREE BY OURS, COLLIDING BY FCL" if unsafe else ""), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
