"""Trials per hour of scripts/experiments on Ray (issue 17): 1 and 2 local workers, and a
two-node Ray cluster on this machine.

Every configuration runs the same small grid through `scripts/experiments` into a results file
of its own (no resume between them), so each figure includes what a user waits for: Ray's
start, the workers' scene contexts, the trials. Reported per configuration: trials, wall time,
trials per hour and its ratio to the 1-worker run of this same invocation (the baseline), the
median Ray overhead per trial (the driver's round trip minus the worker's own trial time) as a
fraction of the median trial time, which node each trial ran on, and the load average.

The cluster run starts a head node and a second node (`ray start`, one CPU each, the second
with `--address` of the first, both on this machine), runs the grid with `--address`, and stops
them with `ray stop`, which ends every Ray process of this user on this machine: do not run
the benchmark beside another Ray job.

  scripts/bench_experiments                       # the default grid
  scripts/bench_experiments --thetas-deg 0 90 180 270 --time-limit-s 10
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[2]
CLUSTER_PORT = 6391  # the benchmark's head node (GCS) port


def _experiments(results: Path, args: argparse.Namespace, *extra: str) -> float:
    """Run scripts/experiments on the benchmark grid; its wall time [s]."""
    cmd = [str(REPO_ROOT / "scripts" / "experiments"), "--scenes", *args.scenes,
           "--thetas-deg", *map(str, args.thetas_deg), "--methods", *args.methods,
           "--seeds", str(args.seeds), "--time-limit-s", str(args.time_limit_s),
           "--results", str(results), *extra]
    t0 = time.monotonic()
    run = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True)
    wall_s = time.monotonic() - t0
    if run.returncode != 0:
        sys.exit(f"bench_experiments: {' '.join(cmd)} failed ({run.returncode}):\n"
                 f"{run.stderr[-3000:]}")
    return wall_s


def _summary(name: str, results: Path, wall_s: float, load: float) -> dict[str, Any]:
    trials = [json.loads(ln) for ln in results.read_text().splitlines()]
    trials = [t for t in trials if t["type"] == "trial"]
    times = [t["wall_time_s"] for t in trials]
    overhead = [t["dispatch_time_s"] - t["wall_time_s"] for t in trials]
    nodes = Counter(t["worker_node"][:8] for t in trials)
    outcomes = {(t["scene"], t["theta_deg"], t["method"], t["seed"]):
                (t["success"], (t["failure"] or {}).get("code_name"),
                 (t["transport"] or {}).get("cost")) for t in trials}
    return {"name": name, "trials": len(trials), "wall_s": wall_s,
            "per_hour": 3600.0 * len(trials) / wall_s,
            "median_trial_s": statistics.median(times),
            "median_overhead_s": statistics.median(overhead),
            "overhead_ratio": statistics.median(overhead) / statistics.median(times),
            "nodes": dict(nodes), "succeeded": sum(bool(t["success"]) for t in trials),
            "load_1m_before": load, "outcomes": outcomes}


def _ray(*args: str) -> None:
    ray_cli = shutil.which("ray")
    if ray_cli is None:
        sys.exit("bench_experiments: the 'ray' command is not on PATH (run through "
                 "scripts/bench_experiments)")
    run = subprocess.run([ray_cli, *args], capture_output=True, text=True)
    if run.returncode != 0:
        sys.exit(f"bench_experiments: ray {' '.join(args)} failed:\n{run.stderr[-2000:]}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    # Default: the quick grid (scripts/experiments --quick on two scenes): trials of 1-20 s,
    # successes and failures of both methods.
    p.add_argument("--scenes", nargs="+", default=["skillet_counter", "kettle_counter"])
    p.add_argument("--thetas-deg", nargs="+", type=float, default=[20.0, 140.0, 260.0])
    p.add_argument("--methods", nargs="+", default=["direct", "pregrasp"])
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--time-limit-s", type=float, default=20.0)
    p.add_argument("--no-cluster", action="store_true", help="skip the two-node run")
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_experiments_") as tmp:
        for jobs in (1, 2):
            load = os.getloadavg()[0]
            results = Path(tmp) / f"local_{jobs}.jsonl"
            wall_s = _experiments(results, args, "--jobs", str(jobs))
            rows.append(_summary(f"local, {jobs} worker{'s' if jobs > 1 else ''}", results,
                                 wall_s, load))
        if not args.no_cluster:
            head = f"127.0.0.1:{CLUSTER_PORT}"
            try:
                _ray("start", "--head", "--num-cpus", "1", "--port", str(CLUSTER_PORT),
                     "--include-dashboard=false", "--disable-usage-stats")
                _ray("start", "--address", head, "--num-cpus", "1", "--disable-usage-stats")
                load = os.getloadavg()[0]
                results = Path(tmp) / "cluster.jsonl"
                wall_s = _experiments(results, args, "--address", head)
                rows.append(_summary("2-node cluster on localhost (1 CPU each)", results,
                                     wall_s, load))
            finally:
                _ray("stop", "--force")
    base = rows[0]["per_hour"]
    print(f"{'configuration':42s} {'trials':>6s} {'ok':>3s} {'differ':>6s} {'wall s':>7s} "
          f"{'trials/h':>9s} {'x base':>6s} {'trial s':>8s} {'Ray s':>7s} {'Ray/trial':>9s} "
          f"{'load':>5s} nodes")
    for r in rows:
        differ = sum(r["outcomes"].get(k) != v for k, v in rows[0]["outcomes"].items())
        print(f"{r['name']:42s} {r['trials']:6d} {r['succeeded']:3d} {differ:6d} {r['wall_s']:7.1f} "
              f"{r['per_hour']:9.0f} {r['per_hour'] / base:6.2f} {r['median_trial_s']:8.2f} "
              f"{r['median_overhead_s']:7.4f} {r['overhead_ratio']:9.5f} "
              f"{r['load_1m_before']:5.2f} {r['nodes']}")
    print("(medians over the trials; 'differ': trials whose outcome (success, failure code, "
          "transport cost) is not the 1-worker run's; 'Ray s': the driver's round trip minus the "
          "worker's trial time; 'load': 1-min load average before the run; 'nodes': trials per "
          "Ray node id)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
