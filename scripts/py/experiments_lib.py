"""Pieces of the experiment runner (``scripts/py/experiments.py``) and the report
(``scripts/py/report.py``): the trial grid, the settings and their hash, the code version, the
results file (JSON lines) and the per-process worker that plans and validates one trial.

The results file holds one JSON object per line: ``{"type": "header", ...}`` (every setting,
the code version, the grid; one per run of the runner that had work to do) and
``{"type": "trial", ...}`` (one per finished trial). A trial is identified by its key (scene,
initial orientation, method, seed, settings hash); the runner skips keys already present, which
is what makes an interrupted run resume. Lines are written whole, flushed and fsync'ed by the
parent process only, and a reader ignores a torn last line, so an interrupted run leaves a
valid file.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import subprocess
import sys
import time
import traceback
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, TextIO

REPO_ROOT = Path(__file__).resolve().parents[2]
RESULTS_DIR = REPO_ROOT / "docs" / "results"
DEFAULT_RESULTS = RESULTS_DIR / "results.jsonl"
#: The paper's four tasks in the order of its Fig. 3 (a)-(d).
SCENES = ("skillet_cabinet", "skillet_counter", "kettle_counter", "watering_can_plant")
METHODS = ("direct", "pregrasp")
#: Version of the record layout; part of the settings hash.
SCHEMA = 1
#: Settings of the independent validators run on every successful plan (recorded, hashed).
VALIDATION = {"max_step_rad": 0.05 + 1e-9, "junction_tol_rad": 1e-3, "start_tol_rad": 1e-6,
              "collision_resolution_rad": 0.01}
#: A failure counts as a time-out when its stage ran at least this fraction of its limit.
TIMEOUT_FRACTION = 0.95


@dataclass(frozen=True, order=True)
class Trial:
    """One planning problem: a scene's default task with the object presented at theta_deg."""

    scene: str
    theta_deg: float
    method: str
    seed: int

    def key(self, settings_hash: str) -> str:
        return trial_key(self.scene, self.theta_deg, self.method, self.seed, settings_hash)

    @property
    def plan_seed(self) -> int:
        """The seed given to the planners: the same for both methods of one (scene, theta,
        seed), different across orientations (so the seeds are not correlated over theta)."""
        return zlib.crc32(f"{self.scene}|{self.theta_deg:.3f}|{self.seed}".encode())


def trial_key(scene: str, theta_deg: float, method: str, seed: int, settings_hash: str) -> str:
    return f"{scene}|{theta_deg:.3f}|{method}|{seed}|{settings_hash}"


def record_key(record: dict[str, Any]) -> str:
    return trial_key(record["scene"], record["theta_deg"], record["method"], record["seed"],
                     record["settings_hash"])


def grid(scenes: Iterable[str], thetas_deg: Iterable[float], methods: Iterable[str],
         seeds: int) -> list[Trial]:
    """Every trial, seed-major (a run stopped early still covers every orientation with the
    first seeds) and the two methods of one problem next to each other."""
    thetas = [float(t) % 360.0 for t in thetas_deg]
    return [Trial(s, t, m, k) for k in range(seeds) for t in thetas for s in scenes
            for m in methods]


# --------------------------------------------------------------------------- settings

def build_config(time_limit_s: float | None = None):  # -> PipelineConfig (lazy import)
    """The paper's settings (the library defaults) with an optional common time limit [s] for
    every RRT query (approach, reach and transport; the paper's is 60 s)."""
    from pregrasp_planner.task.pipeline import PipelineConfig

    config = PipelineConfig()
    if time_limit_s is None:
        return config
    return dataclasses.replace(
        config, reach=dataclasses.replace(config.reach, time_limit_s=float(time_limit_s)),
        transport=dataclasses.replace(config.transport, time_limit_s=float(time_limit_s)))


def settings_of(time_limit_s: float | None) -> dict[str, Any]:
    """Everything that decides a trial's outcome besides (scene, theta, method, seed)."""
    from pregrasp_planner.collision import checker as collision, dense_check
    from wam_description.models.urdf_builder import build_urdf
    from wam_description.scene.loader import SCENES_DIR

    return {"schema": SCHEMA, "pipeline": dataclasses.asdict(build_config(time_limit_s)),
            # The worlds themselves: a scene file edit (e.g. the floor added) is a new grid.
            "scene_files_sha256": {name: hashlib.sha256(
                (SCENES_DIR / f"{name}.yaml").read_bytes()).hexdigest()[:16] for name in SCENES},
            # ... and the robot: its URDF holds the joint limits and HERB's body.
            "robot_urdf_sha256": hashlib.sha256(build_urdf().encode()).hexdigest()[:16],
            "collision": {"contact_margin_m": collision.CONTACT_MARGIN_M,
                          "near_furniture_m": collision.NEAR_FURNITURE_M,
                          "support_clearance_m": collision.SUPPORT_CLEARANCE_M,
                          "dense_check_refine": dense_check.REFINE},
            "validation": dict(VALIDATION), "timeout_fraction": TIMEOUT_FRACTION}


def settings_hash(settings: dict[str, Any]) -> str:
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def code_version() -> dict[str, Any]:
    """HEAD commit and whether the working tree differs from it (results excluded)."""
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True,
                                  timeout=20, check=True).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    changed = [ln for ln in git("status", "--porcelain", "--", ".",
                                ":(exclude)docs/results").splitlines() if ln.strip()]
    return {"commit": git("rev-parse", "HEAD") or "unknown", "dirty": bool(changed),
            "changed_files": [ln[3:] for ln in changed[:50]]}


def environment() -> dict[str, Any]:
    """Versions and machine facts that affect timings."""
    import importlib.metadata as md

    def version(pkg: str) -> str:
        try:
            return md.version(pkg)
        except md.PackageNotFoundError:
            return "?"

    return {"python": sys.version.split()[0], "cpu_count": os.cpu_count(),
            "packages": {p: version(p) for p in ("ompl", "numpy", "pin", "coal", "python-fcl",
                                                 "toppra", "scipy")}}


# --------------------------------------------------------------------------- results file

def read_results(path: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(headers, trials) in file order; lines that are not whole JSON objects (a torn last
    line after a hard kill) are ignored."""
    headers: list[dict[str, Any]] = []
    trials: list[dict[str, Any]] = []
    if not path.exists():
        return headers, trials
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict) and record.get("type") == "header":
                headers.append(record)
            elif isinstance(record, dict) and record.get("type") == "trial":
                trials.append(record)
    return headers, trials


def done_keys(trials: Iterable[dict[str, Any]]) -> set[str]:
    """Keys of finished trials; an internal error (a bug, not a planning outcome) is redone."""
    return {record_key(t) for t in trials if not t.get("internal_error")}


def failed_keys(trials: Iterable[dict[str, Any]], failures: Iterable[str]) -> set[str]:
    """Keys whose last record (the one the report reads) failed with one of ``failures``,
    each 'STAGE:CODE_NAME' (e.g. 'transport:START_IN_COLLISION'): the trials a fix of that
    failure may change, to plan again."""
    wanted = set(failures)
    last: dict[str, dict[str, Any]] = {}
    for t in trials:
        last[record_key(t)] = t
    return {k for k, t in last.items() if t.get("failure")
            and f"{t['failure'].get('stage')}:{t['failure'].get('code_name')}" in wanted}


def open_for_append(path: Path) -> TextIO:
    """Append handle; a torn last line is terminated first so the next record stays whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and path.stat().st_size > 0:
        with path.open("rb") as fh:
            fh.seek(-1, os.SEEK_END)
            torn = fh.read(1) != b"\n"
        if torn:
            with path.open("a", encoding="utf-8") as fh:
                fh.write("\n")
    return path.open("a", encoding="utf-8")


def append_record(fh: TextIO, record: dict[str, Any]) -> None:
    """One line, flushed and fsync'ed: a finished trial survives any later crash."""
    fh.write(json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def _num(x: float | None, digits: int = 6) -> float | None:
    """JSON-safe float (None for inf/NaN), rounded to `digits` significant digits."""
    if x is None or not math.isfinite(float(x)):
        return None
    return float(f"{float(x):.{digits}g}")


def _nums(xs: Iterable[float], digits: int = 5) -> list[float | None]:
    return [_num(x, digits) for x in xs]


# --------------------------------------------------------------------------- worker

_WORKER: dict[str, Any] = {}


def init_worker(time_limit_s: float | None, log_path: str | None) -> None:
    """A worker process's start (experiments_ray.TrialWorker): remember the settings, send
    this process's output (OMPL and nanobind messages) to the log file so the driver's
    progress line stays readable, and let the driver alone handle Ctrl-C."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if log_path:
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
    _WORKER.update(time_limit_s=time_limit_s, contexts={}, worlds={})


def _context(scene: str):
    """This process's PlanningContext of `scene`, built on first use."""
    from pregrasp_planner.context import PlanningContext

    cache = _WORKER.setdefault("contexts", {})
    if scene not in cache:
        cache[scene] = PlanningContext.from_scene(scene)
    return cache[scene]


def _validator_world(scene: str):
    """(WamModel, Scene) loaded from wam_description directly, not through the planner's context."""
    from wam_description.models import load_wam
    from wam_description.scene import load_scene

    cache = _WORKER.setdefault("worlds", {})
    if scene not in cache:
        s = load_scene(scene)
        cache[scene] = (load_wam(s.robot_base_pose), s)
    return cache[scene]


def _error(err: Any) -> dict[str, Any] | None:
    if err is None:
        return None
    return {"stage": err.stage, "code": int(err.code), "code_name": err.code.name,
            "reason": err.reason}


def run_trial(trial: Trial) -> dict[str, Any]:
    """Plan one trial and validate its plan; a JSON-ready record (never raises)."""
    start, cpu_start = time.perf_counter(), time.process_time()
    record: dict[str, Any] = {"type": "trial", "scene": trial.scene,
                              "theta_deg": trial.theta_deg, "method": trial.method,
                              "seed": trial.seed, "plan_seed": trial.plan_seed}
    try:
        record.update(_plan_and_validate(trial))
    except Exception as exc:  # noqa: BLE001 - a bug must not kill the run; it is recorded
        record.update(success=False, internal_error=True, valid=None,
                      failure={"stage": "internal", "code": 99, "code_name": "INTERNAL_ERROR",
                               "reason": "".join(traceback.format_exception_only(exc)).strip()},
                      traceback=traceback.format_exc()[-4000:])
    record["wall_time_s"] = _num(time.perf_counter() - start)
    # CPU time of this (single-threaded) worker: with the wall time and the load average it
    # tells how much a busy machine stretched the timings.
    record["cpu_time_s"] = _num(time.process_time() - cpu_start)
    record["worker_pid"] = os.getpid()
    record["loadavg_1m"] = _num(os.getloadavg()[0], 3)
    record["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    return record


def _plan_and_validate(trial: Trial) -> dict[str, Any]:
    from pregrasp_planner.errors import ErrorCode
    from pregrasp_planner.task.pipeline import plan_fetch

    ctx = _context(trial.scene)
    config = build_config(_WORKER.get("time_limit_s"))
    task = ctx.scene.default_task
    theta_i = math.radians(trial.theta_deg)
    cpu0 = time.process_time()
    plan = plan_fetch(ctx, task.object, task.destination, method=trial.method,
                      theta_initial_rad=theta_i, config=config, seed=trial.plan_seed)
    planning_cpu = time.process_time() - cpu0
    times = {s.name: _num(s.planning_time_s) for s in plan.stages}
    failed_time = max(0.0, plan.planning_time_s - sum(s.planning_time_s for s in plan.stages))
    failure = _error(plan.failure)
    limit = {"reach": config.reach.time_limit_s, "approach": config.reach.time_limit_s,
             "transport": config.transport.time_limit_s}
    timed_out = plan.failure is not None and (
        plan.failure.code == ErrorCode.TIMEOUT
        or (plan.failure.stage in limit
            and failed_time >= TIMEOUT_FRACTION * limit[plan.failure.stage]))
    selection = plan.selection
    ev = plan.transport_evaluation
    out: dict[str, Any] = {
        "object": task.object, "destination": task.destination, "success": plan.success,
        "failure": failure, "timed_out": bool(timed_out),
        "failed_stage_time_s": _num(failed_time) if failure else None,
        "rotation_used": plan.rotation_used, "rotation_fell_back": plan.rotation_fell_back,
        "reach_widened": plan.reach_widened,
        "transport_refusal": _error(plan.transport_refusal),
        "rotation_failure": _error(plan.rotation_failure),
        "theta_t_deg": _num(math.degrees(plan.theta_target_rad) % 360.0),
        "theta_t_selected_deg": (None if selection is None else
                                 _num(math.degrees(selection.theta_target_rad) % 360.0)),
        "times_s": times, "planning_time_s": _num(plan.planning_time_s),
        "planning_cpu_s": _num(planning_cpu),
        # "Offline" in the paper's Table I: the transition sampling (selection) precomputed.
        "selection_time_s": times.get("selection", 0.0),
        "time_offline_s": _num(plan.planning_time_s - (times.get("selection") or 0.0)),
        "transport": None if ev is None else {
            "cost": _num(ev.cost), "length_rad": _num(ev.length_rad),
            "min_payload_n": _num(ev.min_payload_n), "costs_along": _nums(ev.costs_along),
            "arc_length_rad": _nums(ev.arc_length_rad)},
        "valid": None, "violations": [],
    }
    if plan.success:
        t0 = time.perf_counter()
        violations = validate_fetch_plan(trial.scene, plan)
        out.update(valid=not violations, violations=violations[:20],
                   num_violations=len(violations), validation_time_s=_num(time.perf_counter() - t0))
    return out


def validate_fetch_plan(scene_name: str, plan: Any) -> list[str]:
    """The referee's whole-plan check (``pregrasp_referee.fetch_plan``) of a FetchPlan, with
    this runner's recorded tolerances (VALIDATION)."""
    from pregrasp_referee.fetch_plan import validate_fetch_plan as referee_check

    wam, scene = _validator_world(scene_name)
    return referee_check(wam, scene, plan, **VALIDATION)
