"""Analysis of an experiments results file for ``scripts/py/report.py``: which trials count,
success by orientation (Fig. 4), transport costs (Figs. 5, 6), planning-time increases
(Table I) and the invariants of the issue, as plain numbers (no plotting here)."""
from __future__ import annotations

import math
import statistics
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import experiments_lib as lib

FULL_THETAS, FULL_SEEDS = 36, 5
PAPER_TIME_LIMIT_S = 60.0


@dataclass
class Results:
    """The trials of one settings hash (last line per key wins), with their provenance.

    Attributes:
        trials: trial records (internal errors excluded; see ``internal_errors``).
        headers: the header records of this settings hash.
        quick / complete: a --quick run, or short time limits / the full grid present.
    """

    path: Path
    settings_hash: str
    trials: list[dict[str, Any]]
    headers: list[dict[str, Any]]
    other_hashes: dict[str, int]
    internal_errors: list[dict[str, Any]]
    quick: bool
    complete: bool
    time_limit_s: float
    commits: dict[str, int] = field(default_factory=dict)

    def of(self, scene: str | None = None, method: str | None = None,
           success: bool | None = None) -> list[dict[str, Any]]:
        return [t for t in self.trials if (scene is None or t["scene"] == scene)
                and (method is None or t["method"] == method)
                and (success is None or bool(t["success"]) == success)]

    @property
    def scenes(self) -> list[str]:
        present = {t["scene"] for t in self.trials}
        return [s for s in lib.SCENES if s in present] + sorted(present - set(lib.SCENES))


def load(path: Path, settings_hash: str | None = None) -> Results:
    """Trials of `settings_hash` (default: that of the last header in the file)."""
    headers, trials = lib.read_results(path)
    if not headers and not trials:
        raise SystemExit(f"report: no results in {path}")
    digest = settings_hash or (headers[-1]["settings_hash"] if headers
                               else trials[-1]["settings_hash"])
    by_key: dict[str, dict[str, Any]] = {}
    others: dict[str, int] = defaultdict(int)
    for t in trials:
        if t.get("settings_hash") == digest:
            by_key[lib.record_key(t)] = t
        else:
            others[t.get("settings_hash", "?")] += 1
    mine = [h for h in headers if h.get("settings_hash") == digest]
    kept = [t for t in by_key.values() if not t.get("internal_error")]
    internal = [t for t in by_key.values() if t.get("internal_error")]
    settings = mine[-1]["settings"] if mine else {}
    limit = float(settings.get("pipeline", {}).get("reach", {}).get("time_limit_s", math.nan))
    quick = any(h.get("experiment", {}).get("quick") for h in mine) or \
        any(t.get("quick") for t in kept) or limit != PAPER_TIME_LIMIT_S
    full = len(lib.SCENES) * FULL_THETAS * FULL_SEEDS * len(lib.METHODS)
    commits: dict[str, int] = defaultdict(int)
    for t in kept:
        commits[t.get("code_commit", "?")] += 1
    return Results(path, digest, kept, mine, dict(others), internal, quick,
                   len(kept) >= full, limit, dict(commits))


def median(xs: Iterable[float]) -> float:
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def quartiles(xs: Iterable[float]) -> tuple[float, float, float]:
    xs = sorted(x for x in xs if x is not None and math.isfinite(x))
    if not xs:
        return (math.nan,) * 3
    if len(xs) == 1:
        return (xs[0],) * 3
    q = statistics.quantiles(xs, n=4, method="inclusive")
    return q[0], q[1], q[2]


def wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


# --------------------------------------------------------------------------- Fig. 4

def handle_toward_robot_deg(scene_name: str) -> float:
    """The presented orientation [deg, 0..360) at which the handle points at the robot: at the
    arm's shoulder (the joint-1 axis, which the HERB mount puts off the robot base's origin).
    The object turns about its pivot; the handle's direction in the object frame is fixed."""
    import pinocchio as pin
    from wam_description.models import load_wam
    from wam_description.scene import load_scene

    scene = load_scene(scene_name)
    obj = scene.objects[scene.default_task.object]
    hx, hy = obj.handle_primitive.T_object_prim[:2, 3]
    wam = load_wam(scene.robot_base_pose)
    data = wam.model.createData()
    pin.forwardKinematics(wam.model, data, wam.q_home)
    shoulder = data.oMi[wam.model.getJointId(wam.arm_joint_names[0])].translation
    to_arm = math.atan2(shoulder[1] - obj.pivot_xy_world[1], shoulder[0] - obj.pivot_xy_world[0])
    return math.degrees(to_arm - math.atan2(hy, hx)) % 360.0


def success_by_theta(res: Results, scene: str, method: str) -> dict[float, tuple[int, int]]:
    """theta [deg] -> (successes, trials)."""
    out: dict[float, list[int]] = defaultdict(lambda: [0, 0])
    for t in res.of(scene, method):
        out[t["theta_deg"]][0] += int(bool(t["success"]))
        out[t["theta_deg"]][1] += 1
    return {k: (v[0], v[1]) for k, v in sorted(out.items())}


def orientation_summary(res: Results, scene: str) -> dict[str, Any]:
    """Orientations with at least one success per method, and the signed offsets [deg] of the
    direct successes from 'handle toward the robot'."""
    toward = handle_toward_robot_deg(scene)
    d = success_by_theta(res, scene, "direct")
    p = success_by_theta(res, scene, "pregrasp")
    d_ok = [th for th, (k, _) in d.items() if k > 0]
    p_ok = [th for th, (k, _) in p.items() if k > 0]
    return {"toward_deg": toward, "thetas": sorted(set(d) | set(p)), "direct_ok": d_ok,
            "pregrasp_ok": p_ok, "direct_offsets_deg": [wrap_deg(th - toward) for th in d_ok],
            "direct_rate": _rate(d), "pregrasp_rate": _rate(p)}


def _rate(table: dict[float, tuple[int, int]]) -> float:
    n = sum(v[1] for v in table.values())
    return sum(v[0] for v in table.values()) / n if n else math.nan


# --------------------------------------------------------------------------- Figs. 5, 6

COST_GROUPS = ("direct", "pregrasp: rotation", "pregrasp: selected direct grasp")


def cost_group(t: dict[str, Any]) -> str:
    if t["method"] == "direct":
        return COST_GROUPS[0]
    return COST_GROUPS[1] if t.get("rotation_used") else COST_GROUPS[2]


def costs(res: Results, scene: str) -> dict[str, list[float]]:
    """Transport path cost [rad/N] of the successful plans, per Fig. 5 column."""
    out: dict[str, list[float]] = {g: [] for g in COST_GROUPS}
    for t in res.of(scene, success=True):
        c = (t.get("transport") or {}).get("cost")
        if c is not None:
            out[cost_group(t)].append(c)
    return out


def cost_factors(res: Results, scene: str, method: str) -> dict[str, float] | None:
    """Medians over the successful plans of what a transport cost is made of: the path's
    length [rad], its cost per radian [1/N] (cost / length: the payload margin along it) and
    its least payload [N]; None without a success."""
    tr = [t["transport"] for t in res.of(scene, method, True)
          if (t.get("transport") or {}).get("cost") is not None
          and (t["transport"].get("length_rad") or 0.0) > 0.0]
    if not tr:
        return None
    return {"n": len(tr), "length_rad": median(x["length_rad"] for x in tr),
            "cost_per_rad": median(x["cost"] / x["length_rad"] for x in tr),
            "min_payload_n": median(x.get("min_payload_n") for x in tr)}


def median_trial(res: Results, scene: str, method: str) -> dict[str, Any] | None:
    """The successful trial with the median transport cost (the lower one of an even count)."""
    ok = sorted((t for t in res.of(scene, method, True)
                 if (t.get("transport") or {}).get("cost") is not None),
                key=lambda t: t["transport"]["cost"])
    return ok[(len(ok) - 1) // 2] if ok else None


# --------------------------------------------------------------------------- Table I

def reachable_poses(res: Results) -> set[tuple[str, float]]:
    """(scene, theta) where direct grasping found a plan for at least one seed."""
    return {(t["scene"], t["theta_deg"]) for t in res.of(method="direct", success=True)}


def table_one(res: Results) -> dict[str, Any]:
    """Increase of pregrasp-rotation planning time over direct grasping (the paper's Table I).

    Baseline: every successful direct plan, all scenes (the paper's 41 s median, 81 s max).
    Rows: successful pregrasp plans that rotated the object, split by whether direct grasping
    reached the same (scene, theta); 'offline' leaves out the transition selection (the
    sampling precomputed), 'online' counts it. Increase = statistic(row) / statistic(baseline)
    - 1, for the median and for the maximum."""
    direct = [t["planning_time_s"] for t in res.of(method="direct", success=True)]
    reach = reachable_poses(res)
    rot = [t for t in res.of(method="pregrasp", success=True) if t.get("rotation_used")]
    rows: dict[str, dict[str, Any]] = {}
    for mode, key in (("offline", "time_offline_s"), ("online", "planning_time_s")):
        for group, members in (
                ("reachable", [t for t in rot if (t["scene"], t["theta_deg"]) in reach]),
                ("unreachable", [t for t in rot if (t["scene"], t["theta_deg"]) not in reach])):
            xs = [t[key] for t in members]
            rows[f"{mode}/{group}"] = {
                "n": len(xs), "median_s": median(xs), "max_s": max(xs, default=math.nan),
                "median_increase": _increase(median(xs), median(direct)),
                "max_increase": _increase(max(xs, default=math.nan),
                                          max(direct, default=math.nan))}
    selection = [t["selection_time_s"] for t in res.of(method="pregrasp")]
    return {"direct_n": len(direct), "direct_median_s": median(direct),
            "direct_max_s": max(direct, default=math.nan), "rows": rows,
            "selection_median_s": median(selection),
            "selection_max_s": max(selection, default=math.nan)}


def _increase(x: float, base: float) -> float:
    return x / base - 1.0 if base and math.isfinite(base) and math.isfinite(x) else math.nan


def stage_times(res: Results, scene: str, method: str) -> dict[str, float]:
    """Median planning time [s] per stage over the successful plans, plus the total."""
    ok = res.of(scene, method, True)
    names = ("selection", "approach", "rotation", "reach", "transport")
    out = {n: median(t["times_s"].get(n) for t in ok if n in t["times_s"]) for n in names}
    out["total"] = median(t["planning_time_s"] for t in ok)
    out["all_trials_wall"] = median(t.get("wall_time_s") for t in res.of(scene, method))
    return out


# --------------------------------------------------------------------------- invariants

def invariants(res: Results) -> dict[str, Any]:
    """The issue's invariants on these results.

    direct => pregrasp: for every (scene, theta, seed) where direct grasping succeeded, the
    pregrasp trial succeeded too, or failed by a time-out (allowed, listed).
    skillet cost: on the skillet scenes, median pregrasp transport cost <= direct's (checked
    where both have a success).
    valid: every successful plan passed the independent validators."""
    by = {(t["scene"], t["theta_deg"], t["seed"], t["method"]): t for t in res.trials}
    broken, timeouts = [], []
    for (scene, theta, seed, method), t in sorted(by.items()):
        if method != "direct" or not t["success"]:
            continue
        p = by.get((scene, theta, seed, "pregrasp"))
        if p is None or p["success"]:
            continue
        (timeouts if p.get("timed_out") else broken).append(p)
    cost_checks = {}
    for scene in res.scenes:
        if not scene.startswith("skillet"):
            continue
        c = costs(res, scene)
        d, p = c[COST_GROUPS[0]], c[COST_GROUPS[1]] + c[COST_GROUPS[2]]
        cost_checks[scene] = (None if not d or not p else
                              {"direct": median(d), "pregrasp": median(p),
                               "ok": median(p) <= median(d)})
    invalid = [t for t in res.trials if t["success"] and t.get("valid") is not True]
    return {"pairs": sum(1 for k, t in by.items() if k[3] == "direct" and t["success"]),
            "broken": broken, "timeouts": timeouts, "cost": cost_checks, "invalid": invalid,
            "successes": len([t for t in res.trials if t["success"]])}


def failed_everywhere(res: Results, scene: str, method: str
                      ) -> tuple[list[float], dict[str, int]]:
    """(orientations [deg] at which every trial of the method failed, 'stage CODE' -> count
    of those trials' failures, labelled as :func:`failures` labels them)."""
    by_theta: dict[float, list[dict[str, Any]]] = defaultdict(list)
    for t in res.of(scene, method):
        by_theta[t["theta_deg"]].append(t)
    thetas = sorted(th for th, ts in by_theta.items() if not any(t["success"] for t in ts))
    out: dict[str, int] = defaultdict(int)
    for th in thetas:
        for t in by_theta[th]:
            out[failure_label(t)] += 1
    return thetas, dict(sorted(out.items(), key=lambda kv: -kv[1]))


def failure_label(t: dict[str, Any]) -> str:
    """'stage CODE' of a failed trial, time-outs marked, and after a rotation that fell back
    to the direct grasp the rotation's code too."""
    f = t.get("failure") or {}
    r = t.get("rotation_failure") if t.get("rotation_fell_back") else None
    after = f" after rotation {r.get('code_name')}" if r else ""
    return (f"{f.get('stage')} {f.get('code_name')}{' (time-out)' if t.get('timed_out') else ''}"
            f"{after}")


def failures(res: Results, scene: str, method: str) -> dict[str, int]:
    """'stage CODE' -> count of the failed trials (time-outs marked; after a rotation that
    fell back to the direct grasp, the rotation's code too)."""
    out: dict[str, int] = defaultdict(int)
    for t in res.of(scene, method, False):
        out[failure_label(t)] += 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))
