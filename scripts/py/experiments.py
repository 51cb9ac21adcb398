"""The paper's simulation experiments (Section V, Figs. 4-6, Table I) on the four scenes.

For every scene, initial orientation (default: 36, 10 deg apart), seed (default 5) and method
(direct grasping, the baseline; pregrasp, the paper's method) one whole fetch is planned with
the paper's settings (36 target orientations, 3 grasps per region, t = 10, 200 rotation
expansions, 60 s per RRT, the object's upright tolerance), its plan is checked by the
independent validators (pregrasp_referee), and one JSON line is appended to the results
file as soon as the trial finishes. Re-running the same command resumes: trials whose (scene,
theta, method, seed, settings hash) already have a line are skipped. Trials run in parallel
processes, each building one PlanningContext per scene. `scripts/report` turns the file into
docs/results/README.md and the figures.

  scripts/experiments                     # the full run (hours)
  scripts/experiments --quick             # a few orientations, one seed, short time limits
  scripts/experiments --scenes kettle_counter --thetas-deg 0 90 180 --seeds 2 --jobs 2
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import signal
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Iterator, TextIO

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


def _hms(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


class ProgressBar:
    """Plain-text progress with an ETA on a stream: redrawn in place on a terminal, one line
    per finished trial otherwise (logs, pytest)."""

    def __init__(self, total: int, stream: TextIO = sys.stderr, width: int = 28) -> None:
        self.total, self.stream, self.width = total, stream, width
        self.done = 0
        self.start = time.monotonic()
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def update(self, text: str) -> None:
        self.done += 1
        elapsed = time.monotonic() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        filled = int(self.width * self.done / max(self.total, 1))
        bar = "#" * filled + "-" * (self.width - filled)
        line = (f"[{bar}] {self.done}/{self.total} {100.0 * self.done / max(self.total, 1):3.0f}%"
                f" elapsed {_hms(elapsed)} ETA {_hms(eta)} | {text}")
        try:
            if self.tty:
                self.stream.write("\r\033[K" + line + ("\n" if self.done == self.total else ""))
            else:
                self.stream.write(line + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass

    def close(self) -> None:
        if self.tty and self.done != self.total:
            _say("", self.stream)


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


def iter_progress(records: Iterator[dict[str, Any]], bar: ProgressBar
                  ) -> Iterator[dict[str, Any]]:
    for record in records:
        bar.update(describe(record))
        yield record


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
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="parallel worker processes (default: the number of cores)")
    p.add_argument("--results", type=Path, default=None,
                   help=f"results file (default {lib.DEFAULT_RESULTS.relative_to(lib.REPO_ROOT)}"
                        "; --quick: docs/results/quick.jsonl)")
    p.add_argument("--time-limit-s", type=float, default=None,
                   help="time limit of every RRT query [s] (default: the paper's 60; --quick: "
                        f"{QUICK_TIME_LIMIT_S:g})")
    p.add_argument("--quick", action="store_true",
                   help=f"orientations {' '.join(f'{t:g}' for t in QUICK_THETAS_DEG)} deg, one "
                        "seed, short time limits: a smoke run of the whole machinery")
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
    if args.jobs < 1:
        p.error("--jobs must be >= 1")
    if args.time_limit_s is None and args.quick:
        args.time_limit_s = QUICK_TIME_LIMIT_S
    if args.time_limit_s is not None and not args.time_limit_s > 0:
        p.error("--time-limit-s must be > 0")
    if args.results is None:
        args.results = lib.RESULTS_DIR / ("quick.jsonl" if args.quick else "results.jsonl")
    return args


def header(args: argparse.Namespace, settings: dict, digest: str, todo: int) -> dict:
    return {"type": "header", "settings_hash": digest, "settings": settings,
            "experiment": {"scenes": args.scenes, "thetas_deg": args.thetas_deg,
                           "seeds": args.seeds, "methods": args.methods, "jobs": args.jobs,
                           "quick": bool(args.quick), "time_limit_s": args.time_limit_s,
                           "trials_to_run": todo},
            "code": lib.code_version(), "environment": lib.environment(),
            "host": platform.node(), "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": sys.argv}


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    settings = lib.settings_of(args.time_limit_s)
    digest = lib.settings_hash(settings)
    trials = lib.grid(args.scenes, args.thetas_deg, args.methods, args.seeds)
    _, existing = lib.read_results(args.results)
    done = lib.done_keys(existing)
    todo = [t for t in trials if t.key(digest) not in done]
    jobs = max(1, min(args.jobs, len(todo)))
    _say(f"experiments: {len(trials)} trials ({len(args.scenes)} scenes x "
          f"{len(args.thetas_deg)} orientations x {args.seeds} seeds x {len(args.methods)} "
          f"methods), {len(trials) - len(todo)} already in {args.results}, {len(todo)} to run "
          f"on {jobs} processes; settings {digest}"
          f"{' (QUICK)' if args.quick else ''}")
    if args.dry_run or not todo:
        return 0
    # One thread per worker: the workers are the parallelism (BLAS threads would oversubscribe).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    log_path = args.results.with_suffix(".log")
    fh = lib.open_for_append(args.results)
    lib.append_record(fh, header(args, settings, digest, len(todo)))
    bar = ProgressBar(len(todo))
    commit = lib.code_version()["commit"]
    outcomes: Counter[tuple[str, bool]] = Counter()
    invalid = internal = 0
    # SIGTERM (kill, a batch system's time limit) stops like Ctrl-C: the workers are
    # terminated and the summary says how to resume. A run started in the background from a
    # script ignores SIGINT (POSIX), so this is the signal that reaches it.
    signal.signal(signal.SIGTERM, _interrupt)
    # 'spawn': every worker imports OMPL/pinocchio itself; nothing native crosses a fork.
    pool = mp.get_context("spawn").Pool(
        jobs, initializer=lib.init_worker,
        initargs=(args.time_limit_s, str(log_path)))
    try:
        for record in iter_progress(pool.imap_unordered(lib.run_trial, todo), bar):
            record.update(settings_hash=digest, code_commit=commit, quick=bool(args.quick))
            lib.append_record(fh, record)
            outcomes[(record["method"], bool(record.get("success")))] += 1
            invalid += int(record.get("valid") is False)
            internal += int(bool(record.get("internal_error")))
        pool.close()
    except KeyboardInterrupt:
        for sig in (signal.SIGINT, signal.SIGTERM):  # a second one must not cut the cleanup
            signal.signal(sig, signal.SIG_IGN)
        pool.terminate()
        bar.close()
        _say(f"interrupted: {sum(outcomes.values())} of {len(todo)} trials written to "
             f"{args.results}; run the same command again to resume")
        return 130
    finally:
        pool.join()
        fh.close()
    bar.close()
    summary = ", ".join(f"{m} {outcomes[(m, True)]}/{outcomes[(m, True)] + outcomes[(m, False)]}"
                        " succeeded" for m in args.methods)
    _say(f"experiments: done; {summary}; {invalid} plan(s) failed validation, {internal} "
         f"internal error(s); worker output in {log_path}")
    return 1 if internal else 0


if __name__ == "__main__":
    sys.exit(main())
