"""Benchmark transition selection on every scene (issue 15: <= 50 ms per fetch on 2 cores).

Per scene, without a destination (the paper's selection) and with the scene's destination
(what a fetch runs: the J1-travel filter), the median of N selections (36 orientations, 3 grasps
per region, every IK solution of the J3 sweep) of

- old: the one-at-a-time evaluation from scratch (``use_cache=False``, the code before issue
  15), repeated on one context;
- cold: the batched, cached path on a fresh context each time (the first fetch of a node);
- warm: the same presented orientation again on that context (every orientation cached);
- sweep: per fetch over presented orientations 10 deg apart on a fresh context (the first one
  cold; later ones share most orientations with earlier ones, up to the last bit of theta).

Runs of old, cold and warm alternate, so a change of the machine's load hits all three; every
figure has beside it, in brackets, the median 1-minute load average while it was measured.
``--verify`` also checks that both paths select the same on every presented orientation of a
10 deg sweep, both methods, with and without the destination (bit for bit).
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import Callable

import numpy as np

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import PlanningError
from pregrasp_planner.selection.transition import (SelectionConfig, SelectionResult,
                                                   sample_thetas, select_transition)
from wam_description.scene import available_scenes



def _select(ctx: PlanningContext, obj: str, theta: float, destination: str | None,
            use_cache: bool, method: str = "pregrasp") -> SelectionResult | PlanningError:
    try:
        return select_transition(ctx, obj, theta, SelectionConfig(method=method),
                                 destination=destination, use_cache=use_cache)
    except PlanningError as err:
        return err


class Figure:
    """Durations [s] of one measured quantity and the load average at each."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.loads: list[float] = []

    def time(self, call: Callable[[], object]) -> object:
        start = time.perf_counter()
        out = call()
        self.times.append(time.perf_counter() - start)
        self.loads.append(os.getloadavg()[0])
        return out

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    def cell(self) -> str:
        return f"{self.median:7.4f} ({statistics.median(self.loads):3.1f})"


def bench_scene(name: str, destination: str | None, runs: int) -> str:
    old_ctx = PlanningContext.from_scene(name)
    obj = old_ctx.scene.default_task.object
    theta_i = old_ctx.scene.objects[obj].theta_initial_rad
    _select(old_ctx, obj, theta_i, destination, use_cache=False)  # imports, lazy geometry
    old, cold, warm, sweep = Figure(), Figure(), Figure(), Figure()
    result = None
    for _ in range(runs):
        old.time(lambda: _select(old_ctx, obj, theta_i, destination, use_cache=False))
        ctx = PlanningContext.from_scene(name)  # not timed: the node builds it at start-up
        result = cold.time(lambda: _select(ctx, obj, theta_i, destination, use_cache=True))
        warm.time(lambda: _select(ctx, obj, theta_i, destination, use_cache=True))
    ctx = PlanningContext.from_scene(name)
    for theta in sample_thetas(theta_i, 10.0):
        sweep.time(lambda: _select(ctx, obj, float(theta), destination, use_cache=True))
    if isinstance(result, PlanningError):
        target = f"failed: {result}"
    else:
        target = (f"{math.degrees(theta_i):6.1f} -> {math.degrees(result.theta_target_rad):6.1f} "
                  f"deg (N = {result.target.num_configurations})")
    mode = "paper" if destination is None else "carry"
    return (f"{name:19s} {mode:5s} {old.cell()} {cold.cell()} {warm.cell()} {sweep.cell()} "
            f"{old.median / cold.median:6.1f} {old.median / warm.median:6.0f}  {target}")


def _same(a: SelectionResult | PlanningError, b: SelectionResult | PlanningError) -> str:
    """'' if a and b are the same selection bit for bit (or the same error), else what differs."""
    if type(a) is not type(b):
        return f"{type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, PlanningError):
        return "" if (a.code, a.reason, a.details) == (b.code, b.reason, b.details) else "errors"
    if a.theta_target_rad != b.theta_target_rad or len(a.candidates) != len(b.candidates):
        return "theta_t"
    if not np.array_equal(a.target_configurations, b.target_configurations):
        return "q_t"
    for x, y in zip(a.candidates, b.candidates):
        fields = [(x.theta_rad, y.theta_rad), (x.infeasible_reason, y.infeasible_reason),
                  (x.ik_solutions, y.ik_solutions), (x.dropped_for_carry, y.dropped_for_carry),
                  (x.percentile_cost, y.percentile_cost), (x.score, y.score)]
        if any(u != v for u, v in fields) or not all(
                np.array_equal(u, v) for u, v in [(x.configurations, y.configurations),
                                                  (x.costs, y.costs),
                                                  (x.grasp_indices, y.grasp_indices)]):
            return f"candidate at {math.degrees(x.theta_rad):.1f} deg"
    return ""


def verify(name: str) -> str:
    """Old and new path on every presented orientation of a 10 deg sweep, both methods, with
    and without the destination; the new one on one context throughout (warming up)."""
    old_ctx, ctx = PlanningContext.from_scene(name), PlanningContext.from_scene(name)
    obj = ctx.scene.default_task.object
    theta_i = ctx.scene.objects[obj].theta_initial_rad
    n, bad = 0, []
    for destination in (None, ""):
        for theta in sample_thetas(theta_i, 10.0):
            for method in ("pregrasp", "direct"):
                want = _select(old_ctx, obj, float(theta), destination, False, method)
                got = _select(ctx, obj, float(theta), destination, True, method)
                n += 1
                diff = _same(got, want)
                if diff:
                    bad.append(f"{math.degrees(theta):.1f} deg {method} "
                               f"{'paper' if destination is None else 'carry'}: {diff}")
    cache = ctx.selection_cache
    return (f"{name:19s} {n} selections, {len(bad)} different; cache {cache.hits} hits, "
            f"{cache.misses} misses, {cache.nbytes / 1e6:.1f} MB" + "".join(f"\n    {b}" for b in bad))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=7, help="selections per figure (default 7)")
    parser.add_argument("--scenes", nargs="*", default=list(available_scenes()))
    parser.add_argument("--verify", action="store_true",
                        help="also compare both paths over a 10 deg sweep (minutes per scene)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    print("median s (1-min load average); ratio = old / new")
    print(f"{'scene':19s} {'mode':5s} {'old':>13s} {'cold':>13s} {'warm':>13s} {'sweep':>13s} "
          f"{'cold x':>6s} {'warm x':>6s}  theta_i -> theta_t")
    for name in args.scenes:
        for destination in (None, ""):
            print(bench_scene(name, destination, args.runs), flush=True)
    if args.verify:
        for name in args.scenes:
            print(verify(name), flush=True)


if __name__ == "__main__":
    main()
