"""Two sections of the results page (``scripts/py/report_page.py``) that put this grid in
context: the grid of an earlier world beside this one, and how the scenes were laid out.

Why: the world changed between grids (HERB's body as collision geometry, caging grasps from the
handle geometry, the scenes laid out by a rule, HERB's J1 range), so the old grid's numbers are
no longer the experiment; shown beside the new ones, a reader sees what the changes did. Where
each object stands decides which orientations are reachable at all, so the page states the
layout rule, its settings and the resulting distances, all read from the code and the scene
files (``pregrasp_planner.scene_layout``, ``wam_description.scene``), never typed in.

Every grid number comes from ``report_lib``'s analysis functions; nothing here plots or talks to
ROS (the planner and scene packages are imported as plain Python, offline).
"""
from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Sequence

import experiments_lib as lib
import report_lib as rl

#: A scene or method absent from a grid.
MISSING = "—"
#: Settings differences listed at most (the rest counted).
MAX_SETTINGS_LISTED = 12


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A markdown table (the format of report_page's tables) and a blank line."""
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(str(c) for c in r) + " |" for r in rows] + [""]


# --------------------------------------------------------------------------- before and after

def method_stats(res: rl.Results, scene: str, method: str) -> dict[str, Any] | None:
    """Success and cost of one scene and method, or None when the grid has no such trial.

    Keys: orientations_ok / orientations (with at least one successful seed / tried),
    successes / trials, median_cost [rad/N] of the successful plans (NaN without one) and
    cost_n (plans with a cost)."""
    table = rl.success_by_theta(res, scene, method)
    if not table:
        return None
    groups = rl.costs(res, scene)
    mine = [c for g in (rl.COST_GROUPS[:1] if method == "direct" else rl.COST_GROUPS[1:])
            for c in groups[g]]
    return {"orientations_ok": sum(1 for k, _ in table.values() if k > 0),
            "orientations": len(table), "successes": sum(k for k, _ in table.values()),
            "trials": sum(n for _, n in table.values()), "median_cost": rl.median(mine),
            "cost_n": len(mine)}


def _cells(s: dict[str, Any] | None) -> list[str]:
    """(orientations, success rate, median cost) cells of one grid."""
    if s is None:
        return [MISSING] * 3
    rate = f"{s['successes'] / s['trials']:.0%} ({s['successes']}/{s['trials']})"
    cost = (f"{s['median_cost']:.4f} (n = {s['cost_n']})" if math.isfinite(s["median_cost"])
            else "no plan")
    return [f"{s['orientations_ok']}/{s['orientations']}", rate, cost]


def _commits(res: rl.Results) -> str:
    return ", ".join(f"`{c[:10]}` ({n} trials)" for c, n in res.commits.items()) or "none"


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def settings_differences(current: rl.Results, baseline: rl.Results) -> list[str]:
    """'key: old → new' for the settings of the two grids' last header lines that differ;
    scene files (recorded by their hash) are named, not hashed."""
    old, new = ({} if not r.headers else _flat(r.headers[-1].get("settings", {}))
                for r in (baseline, current))
    out, scenes = [], []
    for key in sorted(set(old) | set(new)):
        if old.get(key) == new.get(key):
            continue
        if key.startswith("scene_files_sha256."):
            scenes.append(key.split(".", 1)[1])
        else:
            out.append(f"`{key}`: {old.get(key, MISSING)} → {new.get(key, MISSING)}")
    return ([f"scene file{'s' if len(scenes) > 1 else ''} {', '.join(scenes)}"] if scenes
            else []) + out


def baseline_section(current: rl.Results, baseline: rl.Results) -> list[str]:
    """The section "Before and after": per scene and method, orientations with a success,
    success rate and median transport cost of `baseline` (the old world's grid) beside
    `current`, Table I's counts of both, and where the baseline comes from."""
    scenes = list(dict.fromkeys(current.scenes + baseline.scenes))
    scenes = [s for s in lib.SCENES if s in scenes] + [s for s in scenes if s not in lib.SCENES]
    rows = []
    for scene in scenes:
        for m in lib.METHODS:
            old, new = (_cells(method_stats(r, scene, m)) for r in (baseline, current))
            rows.append([scene, m] + [x for pair in zip(old, new) for x in pair])
    t_old, t_new = rl.table_one(baseline), rl.table_one(current)
    counts = [["successful direct plans (the baseline of the increases)", t_old["direct_n"],
               t_new["direct_n"]]]
    for group in ("reachable", "unreachable"):
        counts.append([f"successful rotation plans, poses {group} by direct grasping",
                       t_old["rows"][f"offline/{group}"]["n"],
                       t_new["rows"][f"offline/{group}"]["n"]])
    diffs = settings_differences(current, baseline)
    same = baseline.settings_hash == current.settings_hash
    old_c, new_c = (r.headers[-1].get("code", {}).get("commit", "") if r.headers else ""
                    for r in (baseline, current))
    log = (f" The code changes between their last runs: `git log {old_c[:10]}..{new_c[:10]}`."
           if old_c and new_c and old_c != new_c and "unknown" not in (old_c, new_c) else "")
    return (["## Before and after: the old world's grid beside this one", "",
             f"Old: settings hash `{baseline.settings_hash}`, {len(baseline.trials)} trials"
             f"{' (quick run)' if baseline.quick else ''}"
             f"{'' if baseline.complete else ' (not the full grid)'}, code "
             f"{_commits(baseline)}. New: this page's grid, settings hash "
             f"`{current.settings_hash}`, {len(current.trials)} trials, code "
             f"{_commits(current)}."
             + (" **Both are the same grid** (a self-comparison)." if same else "") + log
             + f" This section: `scripts/report --baseline-settings-hash "
             f"{baseline.settings_hash}`.", ""]
            + ([f"Settings that differ (header lines): {'; '.join(diffs[:MAX_SETTINGS_LISTED])}"
                + (f"; and {len(diffs) - MAX_SETTINGS_LISTED} more" if
                   len(diffs) > MAX_SETTINGS_LISTED else "") + ".", ""] if diffs else [])
            + [f"Orientations with at least one successful seed, success rate over all trials "
               f"and the median transport cost of the successful plans [rad/N] (pregrasp: "
               f"both of its cost groups). {MISSING}: the grid has no trial of that scene and "
               f"method.", ""]
            + _table(["scene", "method", "orientations old", "new", "success old", "new",
                      "median cost old", "new"], rows)
            + ["Table I's counts (all scenes):", ""]
            + _table(["plans", "old", "new"], counts))


# --------------------------------------------------------------------------- layout

def _config_lines(config: Any) -> list[str]:
    """'- `field` = value unit: description' for each field of a dataclass config, the
    description and unit read from its docstring's Attributes section."""
    doc = (type(config).__doc__ or "").split("Attributes:", 1)[-1]
    described: dict[str, str] = {}
    name = None
    for line in doc.splitlines():
        m = re.match(r"^\s*(\w+): (.*)$", line)
        if m:
            name = m.group(1)
            described[name] = m.group(2).strip()
        elif name and line.strip():
            described[name] += " " + line.strip()
    out = []
    for f in dataclasses.fields(config):
        text = described.get(f.name, "").rstrip(".")
        unit = re.search(r"\s*\[([^\]]+)\]", text)
        if unit:
            text = (text[:unit.start()] + text[unit.end():]).strip()
        value = getattr(config, f.name)
        shown = f"{value:g}" if isinstance(value, (int, float)) else str(value)
        out.append(f"- `{f.name}` = {shown}{' ' + unit.group(1) if unit else ''}"
                   + (f": {text}." if text else "."))
    return out


def layout_distances() -> list[dict[str, Any]]:
    """Per packaged scene: its default task's object, support, the pivot's distance in front of
    herb_base and lateral offset [m] as the scene file has them, and the nearest placement at
    which the object stands (where the layout's search starts) [m]."""
    from pregrasp_planner.scene_layout import (LayoutConfig, nearest_standing_distance_m,
                                               pivot_in_base)
    from wam_description.scene import available_scenes, load_scene

    config = LayoutConfig()
    out = []
    for name in available_scenes():
        scene = load_scene(name)
        obj = scene.default_task.object
        distance_m, lateral_m = pivot_in_base(scene, obj)
        out.append({"scene": name, "object": obj, "support": scene.objects[obj].support,
                    "distance_m": distance_m, "lateral_m": lateral_m,
                    "nearest_m": nearest_standing_distance_m(scene, obj, lateral_m,
                                                             config.step_m,
                                                             config.edge_margin_m)})
    return out


def changed_scene_files(res: rl.Results) -> list[str]:
    """Scenes whose file today differs from the one `res`'s grid ran in (the scene file hashes
    of its last header line); none known without a header."""
    recorded = res.headers[-1].get("settings", {}).get("scene_files_sha256", {}) \
        if res.headers else {}
    today = lib.settings_of(None)["scene_files_sha256"] if recorded else {}
    return [s for s in res.scenes if s in recorded and recorded[s] != today.get(s)]


def layout_section(res: rl.Results | None = None) -> list[str]:
    """The section "Where the objects stand": the layout rule of
    ``pregrasp_planner.scene_layout``, its settings, how it is computed and checked, and each
    scene's object distance in front of the robot from the scene files (with a warning when
    `res`, the page's grid, ran in other scene files)."""
    from pregrasp_planner.scene_layout import LayoutConfig

    config = LayoutConfig()
    changed = changed_scene_files(res) if res is not None else []
    rows = [[d["scene"], d["object"], d["support"], f"{d['distance_m']:.3f}",
             f"{d['lateral_m']:+.3f}", f"{d['nearest_m']:.3f}",
             round((d["distance_m"] - d["nearest_m"]) / config.step_m)]
            for d in layout_distances()]
    return (["## Where the objects stand: the layout procedure", "",
             "The paper gives no distances, but its results are evidence of the layout: direct "
             "grasping succeeded only with the handle toward the robot (Sec. V-B), so with the "
             "handle turned away the grasp was out of reach. One number per scene reproduces "
             "that, the distance of the object's pivot in front of the robot (along herb_base "
             "+x; its lateral offset, the furniture and the robot stay where the scene file "
             "puts them). The rule, fixed before any pre-grasp result was looked at "
             "(`pregrasp_planner/scene_layout.py`):", "",
             f"> The **nearest** placement, on a grid of {config.step_m:g} m outward from the "
             f"first point where the object's resting footprint (at any yaw) stands "
             f"{config.edge_margin_m:g} m inside its support's top edges and is free of the "
             "rest of the world, at which **no** direct grasp with the handle pointing straight "
             "away from the robot (object +x = herb_base +x) has a collision-free IK solution.",
             "",
             "'A direct grasp has a collision-free IK solution' is the transition selector's "
             "own test at one orientation (grasps sampled from every grasp region, every IK "
             "solution, arm and hand checked against the world, HERB's body included), sampled "
             "more densely than a fetch does. Settings (`LayoutConfig`):", ""]
            + _config_lines(config)
            + ["", "`scripts/layout_scenes` computes the rule for every scene and prints it "
               "beside the scene files' distances; `scripts/layout_scenes --write` rewrites the "
               "differing files' `pivot_xy_world`. "
               "`tests/unit/pregrasp_planner/test_scene_layout.py` re-checks that the committed "
               "files are the rule's answer, by a second route (grasp poses, IK and the arm "
               "check called directly, not through the selector). Rerun the script after "
               "changing anything the rule depends on (the robot's body, the grasp regions, "
               "the furniture, the IK or the collision checks).", "",
               "The objects as the scene files place them (pivot in herb_base; the search "
               "starts at the nearest standing placement):", ""]
            + ([f"**This page's grid ran in other scene files for {', '.join(changed)}** (their "
                "hashes in its header lines differ from today's files): the table gives "
                "today's layout, not that grid's.", ""] if changed else [])
            + _table(["scene", "object", "support", "in front of herb_base [m]",
                      "to its left [m]", "nearest standing placement [m]",
                      "grid steps beyond it"], rows))
