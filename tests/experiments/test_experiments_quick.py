"""scripts/experiments --quick and scripts/report on real planning runs (issue 6).

One quick run (2 scenes x the quick orientations x 1 seed x both methods, 2 Ray workers, short
time limits) into a temporary results file, then the issue's invariants on its records:
direct success => pregrasp success (a pregrasp time-out is planned again with longer limits and
must then succeed), every successful plan passed the independent validators; a second identical run adds nothing (resume); the
report builds its files from the quick results. The file-format helpers (torn lines, keys) are
checked without planning.
"""
from __future__ import annotations

import importlib.util
import inspect
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from pregrasp_referee.fetch_plan import validate_fetch_plan

REPO_ROOT = Path(__file__).resolve().parents[2]


def _load_script_module(name: str) -> ModuleType:
    """A module of scripts/py loaded from its file (Python's "importing a source file directly"
    recipe): scripts/py is the scripts' folder, not a package on the path; the runs themselves
    are tested through the scripts, as subprocesses."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "scripts" / "py" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


lib = _load_script_module("experiments_lib")

SCENES = ("skillet_counter", "kettle_counter")
RUN_TIMEOUT_S = 420.0


def _script(name: str, *args: Any, timeout: float = RUN_TIMEOUT_S
            ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(REPO_ROOT / "scripts" / name), *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=timeout)


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(ln) for ln in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("quick")
    results = out / "quick.jsonl"
    args = ("--quick", "--scenes", *SCENES, "--jobs", 2, "--results", results)
    t0 = time.monotonic()
    first = _script("experiments", *args)
    first_s = time.monotonic() - t0
    assert first.returncode == 0, first.stderr[-3000:]
    after_first = results.read_text()
    second = _script("experiments", *args, timeout=120)
    records = _lines(results)
    trials = [r for r in records if r["type"] == "trial"]
    print(f"quick run: {len(trials)} trials in {first_s:.0f} s")
    for t in trials:
        print(f"  {t['scene']:16s} {t['theta_deg']:5.0f} {t['method']:8s} "
              f"success={t['success']} valid={t['valid']} time={t['planning_time_s']} "
              f"cost={(t.get('transport') or {}).get('cost')} failure={t['failure']}")
    return {"dir": out, "results": results, "first": first, "second": second,
            "after_first": after_first, "records": records, "trials": trials}


@pytest.mark.slow
def test_quick_run_records_every_trial_with_its_settings(quick) -> None:
    headers = [r for r in quick["records"] if r["type"] == "header"]
    assert len(headers) == 1
    h = headers[0]
    assert h["experiment"]["quick"] and h["experiment"]["seeds"] == 1
    assert h["code"]["commit"] and isinstance(h["code"]["dirty"], bool)
    assert h["settings"]["pipeline"]["selection"]["theta_step_deg"] == 10.0
    assert h["settings"]["pipeline"]["rotation"]["max_expansions"] == 200
    assert h["settings_hash"] == lib.settings_hash(h["settings"])
    trials = quick["trials"]
    thetas = h["experiment"]["thetas_deg"]
    expected = {(s, t, m) for s in SCENES for t in thetas for m in lib.METHODS}
    assert {(t["scene"], t["theta_deg"], t["method"]) for t in trials} == expected
    assert len(trials) == len(expected)
    assert not [t for t in trials if t.get("internal_error")], "internal errors in the run"
    for t in trials:
        assert t["settings_hash"] == h["settings_hash"]
        assert t["success"] == (t["failure"] is None)
        if t["success"]:
            assert t["transport"]["cost"] > 0 and len(t["transport"]["costs_along"]) == \
                len(t["transport"]["arc_length_rad"]) >= 2
            assert t["time_offline_s"] == pytest.approx(
                t["planning_time_s"] - t["selection_time_s"], abs=1e-3)
    # The same seed for both methods of a problem.
    seeds = {}
    for t in trials:
        seeds.setdefault((t["scene"], t["theta_deg"]), set()).add(t["plan_seed"])
    assert all(len(s) == 1 for s in seeds.values())
    assert any(t["success"] for t in trials), "nothing succeeded: the quick run checks nothing"


#: RRT time limit [s] of a re-plan of a quick-run time-out: six times the quick run's 20 s.
REPLAN_TIME_LIMIT_S = 120.0


@pytest.mark.slow
def test_direct_success_implies_pregrasp_success(quick, tmp_path: Path) -> None:
    """The paper's claim on the quick grid: wherever direct grasping succeeds, pregrasp
    planning succeeds too (it falls back to a direct grasp, so it cannot do worse).

    The quick run's RRTs have 20 s of wall clock on a shared machine, so a pregrasp stage can
    run out of time where the same problem is solvable: a time-out says something about the
    clock, not the method. Such a problem is planned again, same seed and settings but a
    REPLAN_TIME_LIMIT_S limit, and must then succeed and pass the validators; any other
    failure fails at once."""
    by = {(t["scene"], t["theta_deg"], t["seed"], t["method"]): t for t in quick["trials"]}
    timeouts, broken = [], []
    for (scene, theta, seed, method), t in by.items():
        if method == "direct" and t["success"]:
            p = by[(scene, theta, seed, "pregrasp")]
            if not p["success"]:
                (timeouts if p["timed_out"] else broken).append((scene, theta, p["failure"]))
    assert not broken, f"pregrasp failed (not a time-out) where direct succeeded: {broken}"
    for scene, theta, failure in timeouts:
        results = tmp_path / f"replan_{scene}_{theta:.0f}.jsonl"
        run = _script("experiments", "--scenes", scene, "--thetas-deg", theta, "--methods",
                      "pregrasp", "--seeds", 1, "--jobs", 1, "--time-limit-s",
                      REPLAN_TIME_LIMIT_S, "--results", results)
        assert run.returncode == 0, run.stderr[-3000:]
        (t,) = [r for r in _lines(results) if r["type"] == "trial"]
        assert t["success"] and t["valid"] is True, (
            f"{scene} {theta} deg: pregrasp timed out in the quick run ({failure}) and failed "
            f"again with {REPLAN_TIME_LIMIT_S:.0f} s limits: {t['failure']} {t['violations'][:3]}")


#: What makes two runs of one trial the same plan (times, processes and nodes differ).
SAME_PLAN_FIELDS = ("success", "failure", "theta_t_deg", "theta_t_selected_deg",
                    "rotation_used", "rotation_fell_back", "transport", "valid")
#: In-process re-runs of the quick run's trials: a few successes and failures of each scene.
SAME_PLAN_TRIALS_PER_SCENE = 2

IN_PROCESS_RUN = """
import json, sys
import experiments_lib as lib
lib._WORKER.update(time_limit_s=float(sys.argv[1]), contexts={}, worlds={})
for line in sys.stdin:
    t = json.loads(line)
    print(json.dumps(lib.run_trial(lib.Trial(t["scene"], t["theta_deg"], t["method"], t["seed"]))),
          flush=True)
"""


@pytest.mark.slow
def test_ray_workers_plan_what_one_plain_process_plans(quick) -> None:
    """The same trials (seeds, settings) planned in one process without Ray give the same
    plans as the quick run's Ray workers: Ray changes where a trial runs, not its result.
    Time-outs are left out (wall clock decides them, not the seed)."""
    header = next(r for r in quick["records"] if r["type"] == "header")
    chosen = []
    for scene in SCENES:
        mine = [t for t in quick["trials"] if t["scene"] == scene and not t["timed_out"]]
        chosen += [t for t in mine if t["success"]][:SAME_PLAN_TRIALS_PER_SCENE]
        chosen += [t for t in mine if not t["success"]][:1]
    assert any(t["success"] for t in chosen), "no success to compare"
    # scripts/py is the scripts' folder, not a package: the child finds experiments_lib
    # through its PYTHONPATH, as the Ray workers do.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO_ROOT / "scripts" / "py"), os.environ.get("PYTHONPATH", "")) if p))
    run = subprocess.run([sys.executable, "-c", IN_PROCESS_RUN,
                          str(header["experiment"]["time_limit_s"])],
                         input="".join(json.dumps(t) + "\n" for t in chosen),
                         capture_output=True, text=True, timeout=RUN_TIMEOUT_S, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    again = [json.loads(ln) for ln in run.stdout.splitlines() if ln.startswith("{")]
    assert len(again) == len(chosen)
    for ray_trial, plain in zip(chosen, again):
        assert ray_trial.get("worker_node") is not None  # it did run on a Ray worker
        if plain["timed_out"]:
            continue  # this machine was slower this time: nothing to compare
        for name in SAME_PLAN_FIELDS:
            assert plain[name] == ray_trial[name], (
                ray_trial["scene"], ray_trial["theta_deg"], ray_trial["method"], name)


@pytest.mark.slow
def test_every_successful_plan_passed_the_validators(quick) -> None:
    bad = [(t["scene"], t["theta_deg"], t["method"], t["violations"][:3])
           for t in quick["trials"] if t["success"] and t["valid"] is not True]
    assert not bad


@pytest.mark.slow
def test_a_second_run_resumes_with_nothing_to_do(quick) -> None:
    assert quick["second"].returncode == 0, quick["second"].stderr[-2000:]
    assert quick["results"].read_text() == quick["after_first"]
    assert " 0 to run" in quick["second"].stderr


@pytest.mark.slow
def test_report_builds_its_page_and_figures_from_the_quick_results(quick) -> None:
    out = quick["dir"] / "report"
    result = _script("report", "--results", quick["results"], "--out-dir", out, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    for name in ("fig4_success.png", "fig5_transport_cost.png", "fig6_cost_along_path.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    page = (out / "README.md").read_text()
    assert "QUICK RUN" in page.split("## Provenance")[0]  # prominent: before everything else
    for section in ("Fig. 4", "Fig. 5", "Fig. 6", "Table I", "Invariants", "41 s",
                    "Chang, Zeglin, Pollard 2008"):
        assert section in page, section
    # Fig. 5's medians, recomputed here from the records: the page states the outcome, whichever
    # way it goes (issue 12: a scene that does not show the paper's result is reported, not
    # forced; the paper's "pregrasp at or below direct" is a target of the full grid, and a
    # quick grid's one or two successes per method cannot decide it).
    for scene in {t["scene"] for t in quick["trials"]}:
        direct = [t["transport"]["cost"] for t in quick["trials"]
                  if t["scene"] == scene and t["method"] == "direct" and t["success"]]
        if direct:
            row = f"| {scene} | direct | {len(direct)} | {statistics.median(direct):.4f} |"
            assert row in page, (row, [ln for ln in page.splitlines() if scene in ln])


# --------------------------------------------------------------------------- no planning

def test_reader_ignores_a_torn_line_and_appending_terminates_it(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    record = {"type": "trial", "scene": "s", "theta_deg": 10.0, "method": "direct", "seed": 0,
              "settings_hash": "h"}
    path.write_text(json.dumps({"type": "header", "settings_hash": "h"}) + "\n"
                    + json.dumps(record) + "\n" + '{"type": "trial", "sce')
    headers, trials = lib.read_results(path)
    assert len(headers) == 1 and trials == [record]
    with lib.open_for_append(path) as fh:
        lib.append_record(fh, dict(record, seed=1))
    headers, trials = lib.read_results(path)
    assert [t["seed"] for t in trials] == [0, 1]
    assert lib.done_keys(trials) == {lib.trial_key("s", 10.0, "direct", k, "h") for k in (0, 1)}
    assert lib.Trial("s", 10.0, "direct", 0).key("other") not in lib.done_keys(trials)


def test_rerun_failures_picks_the_trials_whose_last_record_failed_so() -> None:
    def rec(seed: int, failure: tuple[str, str] | None) -> dict:
        return {"type": "trial", "scene": "s", "theta_deg": 10.0, "method": "direct",
                "seed": seed, "settings_hash": "h",
                "failure": None if failure is None else {"stage": failure[0],
                                                         "code_name": failure[1]}}
    lift = ("transport", "START_IN_COLLISION")
    trials = [rec(0, lift), rec(1, lift), rec(1, None),  # seed 1 planned again: succeeded
              rec(2, ("reach", "START_IN_COLLISION")), rec(3, ("transport", "TIMEOUT"))]
    assert lib.failed_keys(trials, ["transport:START_IN_COLLISION"]) == {
        lib.trial_key("s", 10.0, "direct", 0, "h")}
    assert lib.failed_keys(trials, ["transport:TIMEOUT", "reach:START_IN_COLLISION"]) == {
        lib.trial_key("s", 10.0, "direct", k, "h") for k in (2, 3)}


def test_settings_hash_follows_the_settings_and_the_grid_is_seed_major() -> None:
    assert lib.settings_hash(lib.settings_of(None)) == lib.settings_hash(lib.settings_of(None))
    assert lib.settings_hash(lib.settings_of(None)) != lib.settings_hash(lib.settings_of(20.0))
    g = lib.grid(["a", "b"], [0, 370], ["direct", "pregrasp"], 2)
    assert len(g) == 16 and g[0].seed == 0 and g[-1].seed == 1 and g[1].theta_deg == 0.0
    assert {t.theta_deg for t in g} == {0.0, 10.0}
    assert g[0].plan_seed == g[1].plan_seed != g[2].plan_seed


def test_the_runner_validates_with_the_referees_tolerances() -> None:
    # The runner records its tolerances (VALIDATION, hashed); the tests call the referee with
    # its defaults: the two must be the same numbers.
    defaults = {k: p.default for k, p in inspect.signature(validate_fetch_plan).parameters.items()
                if p.kind is inspect.Parameter.KEYWORD_ONLY}
    assert lib.VALIDATION == defaults


@pytest.mark.parametrize("how", ["ctrl-c", "kill"])
def test_an_interrupted_run_leaves_a_valid_file(tmp_path: Path, how: str) -> None:
    """Ctrl-C (SIGINT to the process group) or `kill` (SIGTERM to the runner's Python
    process) while a trial runs (each takes ~10 s): exit 130, whole lines only. After the
    kill, the same command resumes: it plans what is missing, on a new Ray instance."""
    results = tmp_path / "r.jsonl"
    command = [str(REPO_ROOT / "scripts" / "experiments"), "--scenes", "kettle_counter",
               "--thetas-deg", "30", "60", "--methods", "direct", "--seeds", "1", "--jobs", "1",
               "--time-limit-s", "5", "--results", str(results)]
    proc = subprocess.Popen(command, cwd=REPO_ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and results.read_text().count("\n") >= 1:  # the header is written
            break
        time.sleep(0.2)
    time.sleep(1.0)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        runner = subprocess.run(["pgrep", "-g", str(proc.pid), "-f", "scripts/py/experiments.py"],
                                capture_output=True, text=True).stdout.split()
        assert len(runner) == 1, runner
        os.kill(int(runner[0]), signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    text = results.read_text()
    assert text.endswith("\n")
    records = [json.loads(ln) for ln in text.splitlines()]
    assert records[0]["type"] == "header"
    if how == "kill":
        interrupted = [r for r in records if r["type"] == "trial"]
        resumed = subprocess.run(command, cwd=REPO_ROOT, text=True, capture_output=True,
                                 timeout=RUN_TIMEOUT_S)
        assert resumed.returncode == 0, resumed.stderr[-2000:]
        assert f"{len(interrupted)} already in" in resumed.stderr
        records = _lines(results)
        trials = [r for r in records if r["type"] == "trial"]
        assert sorted(t["theta_deg"] for t in trials) == [30.0, 60.0]
        assert trials[:len(interrupted)] == interrupted   # kept as they were
        assert [r["type"] for r in records].count("header") == 2
