"""Same seeds, same plans: dump every stage's joint path of whole plans on all four scenes at
fixed seeds, or compare two such dumps to a tolerance.

    scripts/same_plans dump OUT.npz [--theta-step-deg 90] [--seeds 1] [--scenes S ...]
    scripts/same_plans compare A.npz B.npz [--atol 1e-9]

A restructure that claims to preserve behaviour runs `dump` on the revision before and after
and `compare`s the two files: every plan must succeed or fail the same way (stage and error
code) and every stage's path must match element by element within `--atol` [rad].

The imports fall back to the flat module names of revisions before the subpackage layout, so
that the same script can dump a baseline from an older checkout.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

try:
    from pregrasp_planner.context import PlanningContext
    from pregrasp_planner.task import PipelineConfig, plan_fetch
    from wam_description.scene import available_scenes
except ImportError:  # a revision before the restructure (f0e15ea and earlier)
    from pregrasp_planner.context import PlanningContext
    from pregrasp_planner.pipeline import PipelineConfig, plan_fetch
    from wam_sim.scene import available_scenes


def dump(out: str, theta_step_deg: float, seeds: int, scenes: list[str]) -> int:
    arrays: dict[str, np.ndarray] = {}
    thetas = np.radians(np.arange(0.0, 360.0, theta_step_deg))
    for scene in scenes:
        ctx = PlanningContext.from_scene(scene)
        obj = ctx.scene.default_task.object
        for method in ("direct", "pregrasp"):
            for theta in thetas:
                for seed in range(seeds):
                    key = f"{scene}/{method}/{np.degrees(theta):05.1f}/{seed}"
                    t0 = time.perf_counter()
                    plan = plan_fetch(ctx, obj, method=method, theta_initial_rad=float(theta),
                                      config=PipelineConfig(), seed=seed)
                    outcome = "ok" if plan.success else (
                        f"{plan.failure.stage}:{int(plan.failure.code)}")
                    arrays[f"{key}/outcome"] = np.array(outcome)
                    arrays[f"{key}/theta_target"] = np.array(plan.theta_target_rad)
                    for stage in plan.stages:
                        arrays[f"{key}/{stage.name}"] = np.asarray(stage.path, dtype=float)
                        if len(stage.object_thetas):
                            arrays[f"{key}/{stage.name}_object"] = np.asarray(stage.object_thetas)
                    print(f"{key}: {outcome} ({time.perf_counter() - t0:.1f} s)", flush=True)
    np.savez_compressed(out, **arrays)
    print(f"wrote {len(arrays)} arrays to {out}")
    return 0


def compare(a_path: str, b_path: str, atol: float) -> int:
    a, b = np.load(a_path), np.load(b_path)
    problems = [f"only in {a_path}: {k}" for k in sorted(set(a.files) - set(b.files))]
    problems += [f"only in {b_path}: {k}" for k in sorted(set(b.files) - set(a.files))]
    worst = 0.0
    for key in sorted(set(a.files) & set(b.files)):
        x, y = a[key], b[key]
        if x.dtype.kind in "US" or y.dtype.kind in "US":
            if str(x) != str(y):
                problems.append(f"{key}: {x} != {y}")
        elif x.shape != y.shape:
            problems.append(f"{key}: shape {x.shape} != {y.shape}")
        elif x.size:
            diff = float(np.max(np.abs(x - y)))
            worst = max(worst, diff)
            if diff > atol:
                problems.append(f"{key}: max |difference| {diff:.3g} > {atol:g}")
    for line in problems:
        print(line)
    n_plans = sum(1 for k in a.files if k.endswith("/outcome"))
    print(f"{n_plans} plans, {len(set(a.files) & set(b.files))} arrays compared, "
          f"largest difference {worst:.3g} rad: {'SAME' if not problems else 'DIFFERENT'}")
    return 0 if not problems else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="verb", required=True)
    d = sub.add_parser("dump", help="plan and write every stage's path to an .npz")
    d.add_argument("out")
    d.add_argument("--theta-step-deg", type=float, default=90.0)
    d.add_argument("--seeds", type=int, default=1)
    d.add_argument("--scenes", nargs="*", default=None, help="default: every packaged scene")
    c = sub.add_parser("compare", help="compare two dumps")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--atol", type=float, default=1e-9)
    args = parser.parse_args()
    if args.verb == "dump":
        if not (0 < args.theta_step_deg <= 360) or args.seeds < 1:
            parser.error("--theta-step-deg must be in (0, 360] and --seeds >= 1")
        scenes = args.scenes or list(available_scenes())
        unknown = sorted(set(scenes) - set(available_scenes()))
        if unknown:
            parser.error(f"unknown scenes {unknown}; valid: {sorted(available_scenes())}")
        return dump(args.out, args.theta_step_deg, args.seeds, scenes)
    return compare(args.a, args.b, args.atol)


if __name__ == "__main__":
    sys.exit(main())
