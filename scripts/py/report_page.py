"""The results page (docs/results/README.md) of ``scripts/py/report.py``: tables, invariants and
our numbers beside the paper's (Chang, Srinivasa, Pollard 2010) and Chang, Zeglin, Pollard
2008, every number taken from the results."""
from __future__ import annotations

import datetime
import math
import statistics
import time
from pathlib import Path
from typing import Any, Sequence

import experiments_lib as lib
import report_compare
import report_lib as rl

#: The paper's Table I and text (Section V-B), for the side-by-side table.
PAPER_DIRECT_MEDIAN_S, PAPER_DIRECT_MAX_S = 41.0, 81.0
PAPER_TABLE_ONE = {"offline/reachable": (0.16, 0.44), "offline/unreachable": (0.29, 0.56),
                   "online/reachable": (2.14, 1.37), "online/unreachable": (1.53, 1.28)}
#: Chang, Zeglin, Pollard 2008: orientations with a plan, out of 24.
CZP_DIRECT, CZP_ROTATION, CZP_TOTAL = 4, 24, 24


def _f(x: Any, fmt: str = ".3g") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:+.0f}%"


def _points(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:+.0f}"


def _degs(thetas: Sequence[float]) -> str:
    return ", ".join(f"{t:g}" for t in thetas) if thetas else "none"


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(str(c) for c in r) + " |" for r in rows] + [""]


def _rel(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(lib.REPO_ROOT))
    except ValueError:
        return str(path)


def _banner(res: rl.Results) -> list[str]:
    full = len(lib.SCENES) * rl.FULL_THETAS * rl.FULL_SEEDS * len(lib.METHODS)
    if res.quick:
        return [f"> **QUICK RUN: a smoke test of the machinery, NOT the experiment.** "
                f"{len(res.trials)} trials with RRT time limits of {res.time_limit_s:g} s (the "
                f"paper: {rl.PAPER_TIME_LIMIT_S:g} s) on a few orientations and one seed. The "
                "figures and percentages below do not measure anything; run "
                "`scripts/experiments` (hours) and then `scripts/report` for real numbers.", ""]
    if not res.complete:
        return [f"> **Partial run:** {len(res.trials)} of the full grid's {full} trials; rerun "
                "`scripts/experiments` to complete it (it resumes).", ""]
    return []


def _stamp(text: str | None) -> datetime.datetime | None:
    try:
        return datetime.datetime.strptime(str(text), "%Y-%m-%dT%H:%M:%S%z")
    except ValueError:
        return None


def _duration(res: rl.Results) -> str:
    """How long the runs took: wall clock of each run (its header's start to its last
    trial), summed over resumed runs, and the trials' own summed wall time."""
    starts = [_stamp(h.get("started_at")) for h in res.headers]
    ends = [_stamp(t.get("finished_at")) for t in res.trials]
    ends = sorted(e for e in ends if e is not None)
    spans = []
    for i, start in enumerate(starts):
        if start is None:
            continue
        nxt = next((s for s in starts[i + 1:] if s is not None and s > start), None)
        mine = [e for e in ends if e >= start and (nxt is None or e < nxt)]
        if mine:
            spans.append((mine[-1] - start).total_seconds())
    trial_s = sum(float(t.get("wall_time_s") or 0.0) for t in res.trials)
    if not spans:
        return "- Duration: unknown (no timestamps in the results file)."
    wall = sum(spans)
    return (f"- Duration: {wall / 3600:.2f} h of wall clock over {len(spans)} run(s) for "
            f"{len(res.trials)} trials ({len(res.trials) / (wall / 3600):.0f} trials per "
            f"hour); the trials themselves took {trial_s / 3600:.2f} h summed over the worker "
            "processes.")


def _which(res: rl.Results, commit: str) -> str:
    """For a grid planned by more than one code version: which trials this commit planned,
    unless it planned most of them (', skillet_cabinet direct 65 (all failed)')."""
    mine = [t for t in res.trials if t.get("code_commit", "?") == commit]
    if len(res.commits) < 2 or 2 * len(mine) > len(res.trials):
        return ""
    groups: dict[tuple[str, str], list[bool]] = {}
    for t in mine:
        groups.setdefault((t["scene"], t["method"]), []).append(bool(t["success"]))
    return ": " + ", ".join(
        f"{scene} {method} {len(ok)}" + (" (all failed)" if not any(ok) else "")
        for (scene, method), ok in sorted(groups.items()))


def _provenance(res: rl.Results) -> list[str]:
    from wam_description.scene import load_scene

    settings = res.headers[-1]["settings"]["pipeline"] if res.headers else {}
    exp = res.headers[-1].get("experiment", {}) if res.headers else {}
    dirty = any(h.get("code", {}).get("dirty") for h in res.headers)
    commits = ", ".join(f"`{c[:10]}` ({n} trials{_which(res, c)})"
                        for c, n in res.commits.items())
    seeds = sorted({t["seed"] for t in res.trials})
    thetas = sorted({t["theta_deg"] for t in res.trials})
    sel, rot = settings.get("selection", {}), settings.get("rotation", {})
    tol = []
    for scene in res.scenes:
        s = load_scene(scene)
        obj = s.objects[s.default_task.object]
        entry = f"{obj.name} ±{math.degrees(obj.upright_tolerance_rad):.0f}°"
        if entry not in tol:  # two scenes share the skillet
            tol.append(entry)
    loads = [t.get("loadavg_1m") for t in res.trials if t.get("loadavg_1m") is not None]
    lines = [
        "## Provenance", "",
        f"- Results: `{_rel(res.path)}`, settings hash `{res.settings_hash}`; code {commits}"
        f"{' — **working tree had uncommitted changes**' if dirty else ''}.",
        f"- Grid: {len(res.scenes)} scenes × {len(thetas)} initial orientations "
        f"({_degs(thetas[:4])}{', …' if len(thetas) > 4 else ''} deg) × {len(seeds)} seed(s) × "
        f"{len({t['method'] for t in res.trials})} methods = {len(res.trials)} trials.",
        f"- Settings: {round(360 / sel.get('theta_step_deg', 10))} target orientations, "
        f"{sel.get('grasps_per_region')} grasps per region, t = {sel.get('percentile'):g}, "
        f"{rot.get('max_expansions')} rotation expansions, RRT time limit "
        f"{settings.get('reach', {}).get('time_limit_s'):g} s (reach, approach) and "
        f"{settings.get('transport', {}).get('time_limit_s'):g} s (transport), upright "
        f"tolerance {', '.join(tol)}. Every setting is in the header lines of the results "
        "file.",
        f"- Runs: {', '.join(h.get('started_at', '?') for h in res.headers)} on "
        f"{', '.join(sorted({str(h.get('host')) for h in res.headers}))} "
        f"({res.headers[-1].get('environment', {}).get('cpu_count') if res.headers else '?'} "
        f"cores, {exp.get('jobs')} worker processes); median 1-min load average during the "
        f"trials {_f(statistics.median(loads) if loads else math.nan, '.1f')}.",
        _duration(res),
        f"- Regenerate: `scripts/report --results {_rel(res.path)}"
        + (f" --settings-hash {res.settings_hash}`" if res.other_hashes else "`")
        + (f"; the file also holds {sum(res.other_hashes.values())} trials of other settings "
           f"({', '.join(res.other_hashes)}), not shown" if res.other_hashes else "") + ".",
    ]
    if res.internal_errors:
        lines.append(f"- **{len(res.internal_errors)} trial(s) ended in an internal error** "
                     "(a bug; left out here, rerun by the runner).")
    return lines + [""]


def _success(res: rl.Results) -> list[str]:
    rows, fails = [], []
    for scene in res.scenes:
        o = rl.orientation_summary(res, scene)
        n = len(o["thetas"])
        rows.append([scene, f"{o['toward_deg']:.0f}°",
                     f"{_f(o['direct_rate'], '.0%')} ({len(o['direct_ok'])}/{n})",
                     f"{_f(o['pregrasp_rate'], '.0%')} ({len(o['pregrasp_ok'])}/{n})",
                     _degs(o["direct_ok"]),
                     _degs([round(x) for x in o["direct_offsets_deg"]])])
        for m in lib.METHODS:
            fails.append([scene, m, "; ".join(f"{k}: {v}" for k, v in
                                             rl.failures(res, scene, m).items()) or "none"])
    return (["## Success over initial orientations (Fig. 4)", "",
             "![Fig. 4 analogue](fig4_success.png)", "",
             "Success rate over all trials, and (in brackets) orientations with at least one "
             "successful seed. The angle is the object's presented yaw, which is the handle's "
             "direction; 'toward robot' is the yaw at which the handle points at the arm's "
             "shoulder (the joint-1 axis).", ""]
            + _table(["scene", "handle toward robot at", "direct", "pregrasp",
                      "direct succeeded at [deg]", "their offset from toward-robot [deg]"],
                     rows)
            + ["Failures by stage and code:", ""] + _table(["scene", "method", "failures"], fails)
            + ["Orientations at which every seed of a method failed, and how those trials "
               "failed (the evidence for each orientation a method misses). A pregrasp "
               "'rotation NOT_CAGEABLE' means that no caging grasp of either hand preshape has "
               "a collision-free configuration at theta_i that the approach hand can arrive at "
               "and close from, or none at theta_t; 'EXPANSIONS_EXHAUSTED' that the caged "
               "states reachable from the starts did not lead to theta_t; the pregrasp method "
               "then grasps directly, and the stage named first is where that failed.", ""]
            + _table(["scene", "method", "every seed failed at [deg]", "those trials' failures"],
                     [[scene, m, _degs(th) or "–",
                       "; ".join(f"{k}: {v}" for k, v in why.items()) or "–"]
                      for scene in res.scenes for m in lib.METHODS
                      for th, why in [rl.failed_everywhere(res, scene, m)]]))


def _costs(res: rl.Results) -> list[str]:
    rows = []
    for scene in res.scenes:
        for g, xs in rl.costs(res, scene).items():
            q1, q2, q3 = rl.quartiles(xs)
            rows.append([scene, g, len(xs), _f(q2, ".4f"), f"{_f(q1, '.4f')} – {_f(q3, '.4f')}"])
    factors = []
    for scene in res.scenes:
        for m in lib.METHODS:
            f = rl.cost_factors(res, scene, m)
            if f is not None:
                factors.append([scene, m, f["n"], _f(f["length_rad"], ".2f"),
                                _f(f["cost_per_rad"], ".4f"), _f(f["min_payload_n"], ".1f")])
    fig6 = []
    for scene in res.scenes:
        for m in lib.METHODS:
            t = rl.median_trial(res, scene, m)
            if t is not None:
                tr = t["transport"]
                fig6.append([scene, m, f"{t['theta_deg']:g}", t["seed"], _f(tr["cost"], ".4f"),
                             _f(tr["length_rad"], ".2f"), _f(tr["min_payload_n"], ".1f")])
    return (["## Transport path cost (Fig. 5)", "", "![Fig. 5 analogue](fig5_transport_cost.png)",
             "", "Cost = sum of c(q) = 1/p(q) over the re-sampled transport path weighted by "
             "the joint-space step (Section V-A) [rad/N]. 'Selected direct grasp': the pregrasp "
             "method grasped at the presented orientation with its selected configurations "
             "q_t (the rotation failed and fell back, or theta_t = theta_i).", ""]
            + _table(["scene", "group", "n", "median", "quartiles"], rows)
            + ["What the costs are made of (medians over the successful plans): a path's cost "
               "is its length times its mean cost per radian, and the cost per radian is low "
               "where the payload margin along the path is high. Selection (Section IV) scores "
               "the grasp configurations' payload margin at theta_t, not the length of the "
               "carry that follows, so where the pregrasp method's median cost is above direct "
               "grasping's, these columns say which of the two made it so.", ""]
            + _table(["scene", "method", "n", "length [rad]", "cost per rad [1/N]",
                      "min payload [N]"], factors)
            + ["## Cost along the path (Fig. 6)", "", "![Fig. 6 analogue](fig6_cost_along_path.png)",
               "", "The successful trial with the median transport cost, per method:", ""]
            + _table(["scene", "method", "theta_i [deg]", "seed", "cost [rad/N]",
                      "length [rad]", "min payload [N]"], fig6))


def _timing(res: rl.Results) -> tuple[list[str], dict[str, Any]]:
    t1 = rl.table_one(res)
    rows = []
    for key, (pm, px) in PAPER_TABLE_ONE.items():
        r = t1["rows"][key]
        mode, group = key.split("/")
        rows.append([mode, f"poses {group} by direct grasping", r["n"],
                     f"{_pct(r['median_increase'])} ({_f(r['median_s'], '.1f')} s)",
                     f"{_pct(r['max_increase'])} ({_f(r['max_s'], '.1f')} s)",
                     f"{_pct(pm)} / {_pct(px)}"])
    stage_rows = []
    for scene in res.scenes:
        for m in lib.METHODS:
            st = rl.stage_times(res, scene, m)
            stage_rows.append([scene, m] + [_f(st[k], ".2f") for k in
                                            ("selection", "approach", "rotation", "reach",
                                             "transport", "total", "all_trials_wall")])
    lines = (["## Planning time (Table I)", "",
              f"Direct grasping, successful plans: median **{_f(t1['direct_median_s'], '.1f')} "
              f"s**, max **{_f(t1['direct_max_s'], '.1f')} s** over {t1['direct_n']} plans "
              f"(paper: {PAPER_DIRECT_MEDIAN_S:g} s / {PAPER_DIRECT_MAX_S:g} s).", "",
              "Increase of successful pre-grasp *rotation* plans over that baseline (statistic "
              "of the row ÷ the same statistic of all successful direct plans − 1). 'Offline': "
              "the transition sampling (selection) is precomputed and not counted; 'online': "
              "it is. 'Reachable': direct grasping found a plan at the same scene and "
              "orientation for at least one seed.", ""]
             + _table(["sampling", "poses", "n", "median increase (median)",
                       "max increase (max)", "paper median / max"], rows)
             + ["Median planning time per stage over the successful plans [s] (last column: "
                "wall time of every trial, validation included):", ""]
             + _table(["scene", "method", "selection", "approach", "rotation", "reach",
                       "transport", "total", "trial wall"], stage_rows))
    return lines, t1


def _invariants(res: rl.Results) -> list[str]:
    inv = rl.invariants(res)
    lines = ["## Invariants", ""]
    ok1 = not inv["broken"]
    lines.append(f"- Direct success ⇒ pregrasp success (same scene, orientation and seed; a "
                 f"pregrasp time-out is allowed): **{'holds' if ok1 else 'VIOLATED'}** on "
                 f"{inv['pairs']} direct successes"
                 + (f"; {len(inv['timeouts'])} pregrasp time-out(s) allowed: "
                    + "; ".join(f"{t['scene']} {t['theta_deg']:g}° seed {t['seed']} "
                                f"({t['failure']['stage']})" for t in inv["timeouts"])
                    if inv["timeouts"] else "")
                 + (". Violations: " + "; ".join(
                     f"{t['scene']} {t['theta_deg']:g}° seed {t['seed']}: "
                     f"{t['failure']['stage']} {t['failure']['code_name']}: "
                     f"{t['failure']['reason'][:160]}" for t in inv["broken"])
                    if inv["broken"] else "") + ".")
    for scene, c in inv["cost"].items():
        lines.append(f"- {scene}: median pregrasp transport cost ≤ direct's: " + (
            "not checked (a method has no success)" if c is None else
            f"**{'holds' if c['ok'] else 'VIOLATED'}** ({c['pregrasp']:.4f} vs "
            f"{c['direct']:.4f} rad/N)"))
    lines.append(f"- Independent validators (pregrasp_referee): "
                 f"{inv['successes'] - len(inv['invalid'])} of {inv['successes']} successful "
                 "plans pass" + ("." if not inv["invalid"] else "; failing: " + "; ".join(
                     f"{t['scene']} {t['theta_deg']:g}° {t['method']} seed {t['seed']}: "
                     f"{(t.get('violations') or ['?'])[0][:160]}" for t in inv["invalid"][:10])))
    return lines + [""]


def _comparison(res: rl.Results, t1: dict[str, Any]) -> list[str]:
    summ = {s: rl.orientation_summary(res, s) for s in res.scenes}
    n_th = {s: len(o["thetas"]) for s, o in summ.items()}
    d_ok = sum(len(o["direct_ok"]) for o in summ.values())
    p_ok = sum(len(o["pregrasp_ok"]) for o in summ.values())
    total = sum(n_th.values())
    offsets = [x for o in summ.values() for x in o["direct_offsets_deg"]]
    facing = sum(abs(x) <= 90.0 for x in offsets)
    off = t1["rows"]
    implied_sampling = (PAPER_TABLE_ONE["online/reachable"][0]
                        - PAPER_TABLE_ONE["offline/reachable"][0]) * PAPER_DIRECT_MEDIAN_S
    sel_share = t1["selection_median_s"] / t1["direct_median_s"] \
        if t1["direct_median_s"] and math.isfinite(t1["direct_median_s"]) else math.nan
    rows = [
        ["direct grasping, median / max planning time",
         f"{PAPER_DIRECT_MEDIAN_S:g} s / {PAPER_DIRECT_MAX_S:g} s",
         f"{_f(t1['direct_median_s'], '.1f')} s / {_f(t1['direct_max_s'], '.1f')} s"],
        ["pregrasp, median increase offline (reachable / unreachable)", "+16% / +29%",
         f"{_pct(off['offline/reachable']['median_increase'])} / "
         f"{_pct(off['offline/unreachable']['median_increase'])}"],
        ["pregrasp, median increase online (reachable / unreachable)", "+214% / +153%",
         f"{_pct(off['online/reachable']['median_increase'])} / "
         f"{_pct(off['online/unreachable']['median_increase'])}"],
        ["transition sampling (selection), median", f"≈{implied_sampling:.0f} s (implied by "
         "214% − 16% of 41 s)", f"{_f(t1['selection_median_s'], '.2f')} s "
         f"({_pct(sel_share)} of a direct plan)"],
        ["direct grasping succeeds", "only with the handle toward the robot",
         f"{d_ok}/{total} orientations, {facing} of them with the handle within ±90° of "
         "toward the robot" if offsets else "never"],
        ["pre-grasp rotation succeeds", "a wider range on all four tasks",
         f"{p_ok}/{total} orientations"],
    ]
    czp = [["grasping alone", f"{CZP_DIRECT}/{CZP_TOTAL} ({CZP_DIRECT / CZP_TOTAL:.0%})",
            f"{d_ok}/{total} ({_f(d_ok / total if total else math.nan, '.0%')})"],
           ["with pre-rotation", f"{CZP_ROTATION}/{CZP_TOTAL} ({CZP_ROTATION / CZP_TOTAL:.0%})",
            f"{p_ok}/{total} ({_f(p_ok / total if total else math.nan, '.0%')})"]]
    caveat = (["**These are quick-run numbers: they check that the pipeline runs end to end, "
               "not how it performs.**", ""] if res.quick else [])
    return (["## Our numbers beside the paper's", ""] + caveat
            + _table(["quantity", "Chang, Srinivasa, Pollard 2010", "ours"], rows)
            + ["### Chang, Zeglin, Pollard 2008", "",
               "Their earlier study (preparatory object rotation as a human-inspired grasping "
               "strategy) planned grasps of a handled object over 24 orientations: grasping "
               "alone found a solution for 4 of them, grasping after a pre-rotation for all "
               "24. Orientations with at least one successful seed, all scenes pooled:", ""]
            + _table(["", "Chang, Zeglin, Pollard 2008", "ours"], czp)
            + _differences(res, t1))


def _differences(res: rl.Results, t1: dict[str, Any]) -> list[str]:
    """The "Why the numbers differ" section, with this run's counts filled in."""
    rows = t1["rows"]
    extra = [rows[f"online/{g}"]["median_increase"] - rows[f"offline/{g}"]["median_increase"]
             for g in ("reachable", "unreachable")]
    closed = sum(1 for t in res.of(method="direct", success=False)
                 if (t.get("failure") or {}).get("stage") == "transport"
                 and (t.get("failure") or {}).get("code_name") == "START_IN_COLLISION")
    n_direct = len(res.of(method="direct"))
    timeouts = sum(1 for t in res.trials if t.get("timed_out"))
    widened = sum(1 for t in res.of(method="pregrasp") if t.get("reach_widened"))
    pipeline = res.headers[-1]["settings"]["pipeline"] if res.headers else {}
    cap = f"{pipeline.get('target_reach_time_limit_s', 60.0):g}"
    return (["### Why the numbers differ", ""]
            + _setup_differences(timeouts, len(res.trials), t1["selection_median_s"], extra,
                                 closed, n_direct)
            + _pipeline_differences(cap, widened) + [""])


def _setup_differences(timeouts: int, n_trials: int, selection_median_s: Any,
                       extra: list[float], closed: int, n_direct: int) -> list[str]:
    """Bullets on planners, selection time (s), the models and the direct baseline."""
    return [
        "- **Planners and hardware.** The paper planned with OpenRAVE's RRTs on 2010 "
        "hardware; we use OMPL 2 RRT-Connect (reach), a Python CBiRRT with a greedy upright "
        "carry (transport) and pinocchio/coal collision checking on a shared 2-core machine. "
        "Absolute times are not comparable. Time limits are wall-clock, so a busy machine (see "
        f"the load average above) also turns slow successes into time-outs: {timeouts} of "
        f"{n_trials} trials here ended in one.",
        "- **Transition sampling is cheap here.** Our selection (36 orientations × grasps × "
        "every IK solution of an analytic many-solution IK, batched cost evaluation) takes a "
        f"median {_f(selection_median_s, '.2f')} s, so counting it online adds "
        f"{_points(extra[0])} / {_points(extra[1])} percentage points (reachable / unreachable) "
        "to the median increase instead of the paper's ~200 (its sampling took about two "
        "direct plans' worth of time). The offline rows compare the planning itself: the "
        "rotation adds an approach RRT query and the A* search.",
        "- **Robot and scenes are reconstructions.** The WAM and BarrettHand model comes from "
        "the published reference numbers and the four scenes from the paper's Fig. 3 "
        "description; base placement, furniture and handle sizes differ, so the orientation "
        "ranges of Fig. 4 shift, widen or narrow accordingly.",
        "- **Direct grasping baseline.** As in the paper it targets the whole grasp region "
        "(sampled poses, every IK solution, no cost filter) and plans the transport from the "
        "configuration the RRT reached. One filter is ours: a region goal counts only if the "
        "hand can close there holding the object (an earlier run without it failed a third of "
        "the direct trials at the start of transport, closed fingers in the table top); "
        f"{closed} of {n_direct} direct trials here failed that way."]


def _pipeline_differences(cap: str, widened: int) -> list[str]:
    """Bullets on our pipeline additions (cap: the reach time limit [s] as text), checks,
    seeds and the validators."""
    return [
        "- **Three additions to the pre-grasp pipeline** (ours, not the paper's): "
        "selection does not count a grasp configuration whose base joint must swing more "
        "than 1 rad further than the orientation's best to reach the destination (the WAM's "
        "shoulder twin of a grasp has the same payload cost but needs ~4 rad of J1 with the "
        "object upright; the transport timed out from those); a reach to q_t that fails "
        f"(given {cap} s when that retry can follow) is retried once to the whole grasp region "
        f"at that orientation (the baseline's goals): {widened} pregrasp trials here used that "
        "retry; and a rotation that fails where the selection's few grasps have no "
        "configuration at theta_i falls back to the whole grasp region there (the baseline's "
        "reach) instead of giving up. The direct baseline has none of them, so part of the "
        "difference in transport success and time comes from them.",
        "- **Denser final path checks than the paper describes.** Every reach, rotation and "
        "transport path is re-checked at fine steps, four times finer again where the arm "
        "passes within 3 mm of furniture, and the rotation search drops an edge that fails; "
        "without that an earlier run had 5 of 212 plans graze a surface between samples.",
        "- **Time-outs and seeds.** The paper does not say how many trials it ran per "
        "orientation; we run several seeds and report rates. A pregrasp failure where direct "
        "grasping succeeded is listed under Invariants, with whether it was a time-out. Such a "
        "failure that is not a time-out comes from the grasp the reach happened to reach: the "
        "reach goes to any of the selected grasps' configurations, which differ by seed. Up to "
        "d9a6347 selection counted a grasp's destination IK solutions whether or not the held "
        "object fitted there, so a seed could end at a grasp with no collision-free "
        "destination configuration (transport GOAL_IN_COLLISION, watering_can_plant 180 deg "
        "seed 3); since f256243 only solutions where it fits count.",
        "- **Validators' verdicts come from the code of each trial.** A failing plan listed "
        "under Invariants was planned by the code version recorded with its trial; a fix made "
        "after the run is in the commit history, not in these numbers."]


def write_page(res: rl.Results, path: Path, figures: Sequence[str],
               baseline: rl.Results | None = None) -> Path:
    """Write README.md for `res` next to `figures`, with `baseline` (another grid) beside it
    when given; returns the path."""
    timing, t1 = _timing(res)
    lines = (["# Simulation experiments: Figs. 4–6 and Table I of Chang, Srinivasa, Pollard "
              "(ICRA 2010)", ""] + _banner(res)
             + [f"Generated by `scripts/report` on {time.strftime('%Y-%m-%d %H:%M %Z')} from "
                f"the results file; do not edit by hand. Figures: "
                + ", ".join(f"[{f}]({f})" for f in figures) + ".", ""]
             + _provenance(res) + _invariants(res) + _success(res)
             + (report_compare.baseline_section(res, baseline) if baseline is not None else [])
             + report_compare.layout_section(res) + _costs(res) + timing
             + _comparison(res, t1))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
