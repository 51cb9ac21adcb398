"""The paper's simulation experiments (Section V, Figs. 4-6, Table I) on the four scenes.

For every scene, initial orientation (default: 36, 10 deg apart), seed (default 5) and method
(direct grasping, the baseline; pregrasp, the paper's method) one whole fetch is planned with
the paper's settings (36 target orientations, 3 grasps per region, t = 10, 200 rotation
expansions, 60 s per RRT, the object's upright tolerance), its plan is checked by the
independent validators (pregrasp_referee), and one JSON line is appended to the results
file as soon as the trial finishes. Re-running the same command resumes: trials whose (scene,
theta, method, seed, settings hash) already have a line are skipped. Trials run on Ray
(experiments_ray.py): a local instance started for the run by default, or an existing cluster
with --address; each worker builds one PlanningContext per scene it plans in. `scripts/report`
turns the file into docs/results/README.md and the figures.

  scripts/experiments                     # the full run (hours)
  scripts/experiments --quick             # a few orientations, one seed, short time limits
  scripts/experiments --scenes kettle_counter --thetas-deg 0 90 180 --seeds 2 --jobs 2
  scripts/experiments --address 10.0.0.5:6379   # on a running Ray cluster (ray start --head)
  scripts/experiments --rerun-failures transport:START_IN_COLLISION   # after fixing that
"""
from __future__ import annotations

import argparse
import io
import os
import platform
import signal
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, TextIO

from tqdm import tqdm

import experiments_lib as lib

#: --quick: orientations [deg], one seed and this RRT time limit [s]. Spread 120 deg apart,
#: and checked against the seed-0 run with 60 s limits (settings 14772243ddc3) so that a quick
#: run exercises failures and successes of both methods: on skillet_counter direct grasping
#: succeeds at 20 and 260 deg within 8 s (transport costs 0.10, 0.20 rad/N; pregrasp 0.04,
#: 0.05) and times out at 140 deg, where pregrasp succeeds; on kettle_counter both succeed at
#: 140 deg, direct fails in < 1 s at 20 and 260 deg. (The earlier 30/300/330 left one direct
#: success on skillet_counter once the reach got faster, at an orientation where its grasp is
#: as good as the selected one, 0.0437 vs 0.0446 rad/N: a median of one sample.)
QUICK_THETAS_DEG = (20.0, 140.0, 260.0)
QUICK_TIME_LIMIT_S = 20.0


def _say(text: str, stream: TextIO | None = None) -> None:
    """Write a line to stderr; a closed stderr (the wrapper's output filter ended by the same
    Ctrl-C) must not turn a clean stop into a traceback."""
    try:
        print(text, file=stream or sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


class ProgressBar:
    """tqdm's bar: trials done, successes so far, elapsed time and ETA. On a terminal it is
    redrawn in place below one line per finished trial; elsewhere (logs, pytest) each finished
    trial's line carries the bar's text."""

    def __init__(self, total: int, stream: TextIO = sys.stderr) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.successes = 0
        # smoothing=0: the ETA from the mean rate (trials take seconds to minutes; the last
        # few say little about the rest).
        self.bar = tqdm(total=total, unit="trial", smoothing=0.0, dynamic_ncols=self.tty,
                        ncols=None if self.tty else 60, file=stream if self.tty else io.StringIO())

    def update(self, text: str, success: bool) -> None:
        self.successes += int(success)
        self.bar.set_postfix_str(f"{self.successes} succeeded", refresh=False)
        self.bar.update(1)
        if self.tty:
            self.bar.write(text, file=self.stream)
        else:
            _say(f"{self.bar} | {text}", self.stream)

    def close(self) -> None:
        self.bar.close()


def describe(record: dict[str, Any]) -> str:
    """One-line summary of a trial record for the progress line."""
    head = (f"{record['scene']} {record['theta_deg']:5.1f} deg {record['method']:8s} "
            f"seed {record['seed']}")
    if record.get("success"):
        extra = " rotated" if record.get("rotation_used") else ""
        ok = "valid" if record.get("valid") else "INVALID"
        return f"{head}: ok{extra} ({ok}), {record.get('planning_time_s') or 0:.1f} s"
    f = record.get("failure") or {}
    return (f"{head}: failed at {f.get('stage')} ({f.get('code_name')})"
            f"{' time-out' if record.get('timed_out') else ''}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", nargs="+", default=None, metavar="SCENE",
                   help=f"scenes (default: all four: {' '.join(lib.SCENES)})")
    p.add_argument("--seeds", type=int, default=None, help="seeds per problem (default 5; "
                   "--quick: 1)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--thetas-deg", nargs="+", type=float, default=None, metavar="DEG",
                       help="initial orientations [deg]")
    group.add_argument("--theta-step-deg", type=float, default=None,
                       help="initial orientations every STEP deg from 0 (default 10)")
    p.add_argument("--methods", nargs="+", choices=lib.METHODS, default=list(lib.METHODS))
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel workers (default: this machine's cores; with --address, "
                        "the cluster's CPUs)")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="join the Ray cluster at HOST:PORT (default: $RAY_ADDRESS, else a "
                        "local Ray instance started for this run)")
    p.add_argument("--results", type=Path, default=None,
                   help=f"results file (default {lib.DEFAULT_RESULTS.relative_to(lib.REPO_ROOT)}"
                        "; --quick: docs/results/quick.jsonl)")
    p.add_argument("--time-limit-s", type=float, default=None,
                   help="time limit of every RRT query [s] (default: the paper's 60; --quick: "
                        f"{QUICK_TIME_LIMIT_S:g})")
    p.add_argument("--quick", action="store_true",
                   help=f"orientations {' '.join(f'{t:g}' for t in QUICK_THETAS_DEG)} deg, one "
                        "seed, short time limits: a smoke run of the whole machinery")
    p.add_argument("--rerun-failures", nargs="+", default=None, metavar="STAGE:CODE",
                   help="plan again the trials of the grid whose last record failed so (e.g. "
                        "transport:START_IN_COLLISION), after a fix of that failure; the new "
                        "records are appended and the report reads the last one per trial")
    p.add_argument("--dry-run", action="store_true", help="print the plan of work and exit")
    args = p.parse_args(argv)
    args.scenes = args.scenes or list(lib.SCENES)
    unknown = sorted(set(args.scenes) - set(lib.SCENES))
    if unknown:
        p.error(f"unknown scene(s) {unknown}; choose from {list(lib.SCENES)}")
    if args.thetas_deg is None:
        if args.theta_step_deg is not None:
            if not 0.0 < args.theta_step_deg <= 360.0:
                p.error("--theta-step-deg must be in (0, 360]")
            n = max(1, int(round(360.0 / args.theta_step_deg)))
            args.thetas_deg = [round(k * args.theta_step_deg, 6) for k in range(n)]
        else:
            args.thetas_deg = list(QUICK_THETAS_DEG) if args.quick else \
                [10.0 * k for k in range(36)]
    args.thetas_deg = sorted({round(float(t) % 360.0, 6) for t in args.thetas_deg})
    if args.seeds is None:
        args.seeds = 1 if args.quick else 5
    if args.seeds < 1:
        p.error("--seeds must be >= 1")
    if args.jobs is not None and args.jobs < 1:
        p.error("--jobs must be >= 1")
    if args.time_limit_s is None and args.quick:
        args.time_limit_s = QUICK_TIME_LIMIT_S
    if args.time_limit_s is not None and not args.time_limit_s > 0:
        p.error("--time-limit-s must be > 0")
    if args.results is None:
        args.results = lib.RESULTS_DIR / ("quick.jsonl" if args.quick else "results.jsonl")
    return args


def header(args: argparse.Namespace, settings: dict, digest: str, todo: int, jobs: int,
           cluster: dict[str, Any]) -> dict:
    return {"type": "header", "settings_hash": digest, "settings": settings,
            "experiment": {"scenes": args.scenes, "thetas_deg": args.thetas_deg,
                           "seeds": args.seeds, "methods": args.methods, "jobs": jobs,
                           "quick": bool(args.quick), "time_limit_s": args.time_limit_s,
                           "trials_to_run": todo},
            "cluster": cluster,
            "code": lib.code_version(), "environment": lib.environment(),
            "host": platform.node(), "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": sys.argv}


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


#: Ray's switch (read when ray is imported) for whether this machine may join a multi-node
#: cluster; its name is from when Windows and macOS ran single-node only.
RAY_CLUSTER_ENV_VAR = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def import_ray_runner(address: str | None) -> Any:
    """experiments_ray, with Ray set up for where the run goes: a local instance (no
    ``address``, no RAY_ADDRESS) listens on loopback only.

    On Linux Ray takes this machine's network address as the node's and binds its servers
    (GCS, raylet, workers) on every interface, even for a one-machine run; with cluster
    support switched off before ray is imported it uses 127.0.0.1 and binds that alone
    (Ray 2.61, a one-trial run: all 7 listening sockets on 127.0.0.1, where 6 were on every
    interface and 1 on the network address). ``ray.init(_node_ip_address="127.0.0.1")``
    changes nothing: Ray maps a loopback node address back to the network one. A run on a
    cluster keeps Ray's binding: the user asked for other machines to connect.
    """
    if not (address or os.environ.get("RAY_ADDRESS")):
        os.environ[RAY_CLUSTER_ENV_VAR] = "0"
    import experiments_ray  # noqa: PLC0415 - ray reads the variable on import
    return experiments_ray


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    settings = lib.settings_of(args.time_limit_s)
    digest = lib.settings_hash(settings)
    trials = lib.grid(args.scenes, args.thetas_deg, args.methods, args.seeds)
    _, existing = lib.read_results(args.results)
    done = lib.done_keys(existing)
    todo = [t for t in trials if t.key(digest) not in done]
    already = len(trials) - len(todo)
    if args.rerun_failures:
        again = lib.failed_keys(existing, args.rerun_failures)
        todo += [t for t in trials if t.key(digest) in again]
    again_text = f" (again: failed {', '.join(args.rerun_failures)})" if args.rerun_failures \
        else ""
    _say(f"experiments: {len(trials)} trials ({len(args.scenes)} scenes x "
         f"{len(args.thetas_deg)} orientations x {args.seeds} seeds x {len(args.methods)} "
         f"methods), {already} already in {args.results}, {len(todo)} to run{again_text}"
         f"; settings {digest}{' (QUICK)' if args.quick else ''}")
    if args.dry_run or not todo:
        return 0
    # SIGTERM (kill, a batch system's time limit) stops like Ctrl-C: the workers are killed
    # and the summary says how to resume. A run started in the background from a script
    # ignores SIGINT (POSIX), so this is the signal that reaches it. Set before Ray starts, so
    # a signal during its start-up is handled the same way.
    signal.signal(signal.SIGTERM, _interrupt)
    log_path = args.results.with_suffix(".log")
    experiments_ray = import_ray_runner(args.address)
    outcomes: Counter[tuple[str, bool]] = Counter()
    invalid = internal = 0
    fh = pool = bar = None
    try:
        workers = experiments_ray.start_ray(args.address, args.jobs)
        # Ray's start installs a native SIGTERM handler that ends the process at once.
        signal.signal(signal.SIGTERM, _interrupt)
        workers = max(1, min(workers, len(todo)))
        cluster = experiments_ray.cluster_description()
        _say(f"experiments: {workers} workers on Ray {cluster['ray_version']} "
             f"({cluster['nodes']} node(s), {cluster['cpus']} CPUs, {cluster['address']}); "
             f"worker output in {log_path}")
        fh = lib.open_for_append(args.results)
        lib.append_record(fh, header(args, settings, digest, len(todo), workers, cluster))
        bar = ProgressBar(len(todo))
        commit = lib.code_version()["commit"]
        pool = experiments_ray.TrialPool(workers, args.time_limit_s, log_path)
        for record in pool.run(todo):
            record.update(settings_hash=digest, code_commit=commit, quick=bool(args.quick))
            lib.append_record(fh, record)
            bar.update(describe(record), bool(record.get("success")))
            outcomes[(record["method"], bool(record.get("success")))] += 1
            invalid += int(record.get("valid") is False)
            internal += int(bool(record.get("internal_error")))
    except KeyboardInterrupt:
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second one must not cut the cleanup
            signal.signal(sig, signal.SIG_IGN)
        if bar is not None:
            bar.close()
        _say(f"interrupted: {sum(outcomes.values())} of {len(todo)} trials written to "
             f"{args.results}; run the same command again to resume")
        return 130
    except experiments_ray.WorkersFailedToStart as err:
        _say(f"experiments: stopped: {err}\n{sum(outcomes.values())} of {len(todo)} trials "
             f"written to {args.results}")
        return 1
    finally:
        if pool is not None:
            pool.stop()
        if fh is not None:
            fh.close()
        experiments_ray.shutdown()
    bar.close()
    summary = ", ".join(f"{m} {outcomes[(m, True)]}/{outcomes[(m, True)] + outcomes[(m, False)]}"
                        " succeeded" for m in args.methods)
    _say(f"experiments: done; {summary}; {invalid} plan(s) failed validation, {internal} "
         f"internal error(s); worker output in {log_path}")
    if pool.retried:
        _say(f"retried after their worker died: {'; '.join(pool.retried)}")
    for name, stats in sorted(pool.stats.items()):
        _say(f"  worker {name}: {stats.trials} trials, {stats.busy_s:.0f} s planning, "
             f"{stats.per_hour():.0f} trials/h while busy")
    return 1 if internal else 0


if __name__ == "__main__":
    sys.exit(main())
