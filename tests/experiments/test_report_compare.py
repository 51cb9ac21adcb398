"""The results page's comparison sections (scripts/py/report_compare.py), without planning.

Two small synthetic grids in one results file, with successes and transport costs chosen here,
so the "Before and after" table must show exactly the counts, rates and medians worked out by
hand below (and "—" for the scene the new grid lacks); the layout section must name every
packaged scene with its object's distance in front of the robot base, computed here from the
scene file with numpy alone.
"""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from wam_description.scene import available_scenes, load_scene

REPO_ROOT = Path(__file__).resolve().parents[2]


def _load_script_module(name: str) -> ModuleType:
    """A module of scripts/py loaded from its file (as in test_experiments_quick.py): the
    scripts' folder is not a package on the path."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "scripts" / "py" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses, and the modules importing it, look it up here
    spec.loader.exec_module(module)
    return module


lib = _load_script_module("experiments_lib")
rl = _load_script_module("report_lib")
rc = _load_script_module("report_compare")

OLD, NEW = "0123456789ab", "ba9876543210"
OLD_COMMIT, NEW_COMMIT = "a" * 40, "b" * 40
THETAS, SEEDS = (0.0, 10.0, 20.0), (0, 1)

#: (scene, method, theta, seed) -> (transport cost, rotation used) of the successful trials;
#: every other trial of the grid's scenes fails.
OLD_SUCCESSES = {
    ("kettle_counter", "direct", 0.0, 0): (0.5, False),
    ("kettle_counter", "direct", 0.0, 1): (0.7, False),
    ("kettle_counter", "direct", 10.0, 0): (0.9, False),
    ("kettle_counter", "pregrasp", 0.0, 0): (0.1, False),
    ("kettle_counter", "pregrasp", 0.0, 1): (0.2, False),
    ("kettle_counter", "pregrasp", 10.0, 0): (0.3, True),
    ("kettle_counter", "pregrasp", 10.0, 1): (0.4, True),
    ("kettle_counter", "pregrasp", 20.0, 0): (0.5, True),
    ("kettle_counter", "pregrasp", 20.0, 1): (0.6, True),
    ("skillet_counter", "pregrasp", 20.0, 1): (0.2, True),
}
NEW_SUCCESSES = {
    ("kettle_counter", "direct", 0.0, 0): (0.4, False),
    ("kettle_counter", "pregrasp", 0.0, 0): (0.2, False),
    ("kettle_counter", "pregrasp", 0.0, 1): (0.3, False),
    ("kettle_counter", "pregrasp", 10.0, 1): (0.8, True),
}


def _header(digest: str, commit: str, range_rad: float, kettle_sha: str) -> dict[str, Any]:
    return {"type": "header", "settings_hash": digest, "code": {"commit": commit},
            "settings": {"pipeline": {"reach": {"time_limit_s": 60.0, "range_rad": range_rad}},
                         "scene_files_sha256": {"kettle_counter": kettle_sha,
                                                "skillet_counter": "same"}}}


def _trials(digest: str, commit: str, scenes: tuple[str, ...],
            successes: dict[tuple[str, str, float, int], tuple[float, bool]]
            ) -> list[dict[str, Any]]:
    out = []
    for scene in scenes:
        for theta in THETAS:
            for seed in SEEDS:
                for method in lib.METHODS:
                    ok = successes.get((scene, method, theta, seed))
                    out.append({
                        "type": "trial", "scene": scene, "theta_deg": theta, "method": method,
                        "seed": seed, "success": ok is not None, "settings_hash": digest,
                        "code_commit": commit, "quick": False,
                        "transport": {"cost": ok[0]} if ok else None,
                        "rotation_used": bool(ok and ok[1]), "planning_time_s": 10.0,
                        "time_offline_s": 9.0, "selection_time_s": 1.0,
                        "failure": None if ok else {"stage": "reach", "code_name": "TIMEOUT"}})
    return out


def _section(tmp_path: Path) -> list[str]:
    path = tmp_path / "results.jsonl"
    records = ([_header(OLD, OLD_COMMIT, 1.0, "old-kettle")]
               + _trials(OLD, OLD_COMMIT, ("kettle_counter", "skillet_counter"), OLD_SUCCESSES)
               + [_header(NEW, NEW_COMMIT, 0.3, "new-kettle")]
               + _trials(NEW, NEW_COMMIT, ("kettle_counter",), NEW_SUCCESSES))
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return rc.baseline_section(rl.load(path, NEW), rl.load(path, OLD))


def _row(lines: list[str], *first: str) -> list[str]:
    """The cells of the table row whose first cells are `first`."""
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines
            if ln.startswith("| ")]
    hits = [r for r in rows if tuple(r[:len(first)]) == first]
    assert len(hits) == 1, (first, lines)
    return hits[0]


def test_before_and_after_shows_the_numbers_of_both_grids(tmp_path: Path) -> None:
    lines = _section(tmp_path)
    assert lines[0] == "## Before and after: the old world's grid beside this one"
    # Cells: orientations old, new; success old, new; median cost old, new.
    # Old kettle direct: seeds succeed at 0 (twice) and 10: 2 of 3 orientations, 3 of 6
    # trials, costs 0.5, 0.7, 0.9. New: one success at 0 with cost 0.4.
    assert _row(lines, "kettle_counter", "direct")[2:] == [
        "2/3", "1/3", "50% (3/6)", "17% (1/6)", "0.7000 (n = 3)", "0.4000 (n = 1)"]
    # Old kettle pregrasp: all six, costs 0.1 .. 0.6 (median 0.35, both cost groups pooled).
    # New: 0 (twice) and 10, costs 0.2, 0.3, 0.8.
    assert _row(lines, "kettle_counter", "pregrasp")[2:] == [
        "3/3", "2/3", "100% (6/6)", "50% (3/6)", "0.3500 (n = 6)", "0.3000 (n = 3)"]
    # The skillet is in the old grid only: its new cells are the missing mark.
    assert _row(lines, "skillet_counter", "direct")[2:] == [
        "0/3", "—", "0% (0/6)", "—", "no plan", "—"]
    assert _row(lines, "skillet_counter", "pregrasp")[2:] == [
        "1/3", "—", "17% (1/6)", "—", "0.2000 (n = 1)", "—"]
    # Table I: direct successes 3 / 1. Rotation successes: old kettle 10 (twice; direct
    # reached 10) reachable, old kettle 20 (twice) and skillet 20 unreachable; new kettle 10
    # unreachable (the new direct success is at 0 only).
    assert _row(lines, "successful direct plans (the baseline of the increases)")[1:] == [
        "3", "1"]
    assert _row(lines, "successful rotation plans, poses reachable by direct grasping")[1:] \
        == ["2", "0"]
    assert _row(lines, "successful rotation plans, poses unreachable by direct grasping")[1:] \
        == ["3", "1"]
    text = "\n".join(lines)
    assert f"settings hash `{OLD}`, 24 trials" in text
    assert f"`{OLD_COMMIT[:10]}` (24 trials)" in text
    assert f"`{NEW_COMMIT[:10]}` (12 trials)" in text
    assert f"git log {OLD_COMMIT[:10]}..{NEW_COMMIT[:10]}" in text
    assert "scene file kettle_counter;" in text
    assert "`pipeline.reach.range_rad`: 1.0 → 0.3" in text


def test_layout_section_names_every_scene_with_its_distance_from_the_file() -> None:
    from pregrasp_planner.scene_layout import LayoutConfig

    lines = rc.layout_section()
    text = "\n".join(lines)
    for name in available_scenes():
        scene = load_scene(name)
        obj = scene.objects[scene.default_task.object]
        pivot_base = np.linalg.inv(np.asarray(scene.robot_base_pose)) @ np.array(
            [obj.pivot_xy_world[0], obj.pivot_xy_world[1], 0.0, 1.0])
        row = _row(lines, name)
        assert row[1] == obj.name
        assert row[3] == f"{pivot_base[0]:.3f}", (name, row)
    config = LayoutConfig()
    assert f"`edge_margin_m` = {config.edge_margin_m:g} m" in text
    assert f"`step_m` = {config.step_m:g} m" in text
    for named in ("scripts/layout_scenes", "--write",
                  "tests/unit/pregrasp_planner/test_scene_layout.py"):
        assert named in text


def test_cost_factors_and_failure_labels_follow_the_trials(tmp_path: Path) -> None:
    """Medians worked out by hand: lengths 2, 4, 8 rad with costs 0.2, 0.2, 0.4 rad/N give a
    median length of 4 rad and a median cost per radian of 0.05 (0.1, 0.05, 0.05); a failure
    after a rotation that fell back names both codes."""
    def trial(cost: float | None, length: float, fell_back: bool = False) -> dict[str, Any]:
        return {"type": "trial", "scene": "kettle_counter",
                "theta_deg": 0.0 if cost is not None or fell_back else 10.0,
                "method": "direct", "seed": int(length), "success": cost is not None,
                "settings_hash": NEW, "code_commit": NEW_COMMIT, "quick": False,
                "transport": None if cost is None else {
                    "cost": cost, "length_rad": length, "min_payload_n": 10.0 * length},
                "rotation_fell_back": fell_back,
                "rotation_failure": {"code_name": "NOT_CAGEABLE"} if fell_back else None,
                "failure": None if cost is not None else {"stage": "reach",
                                                          "code_name": "GOAL_IN_COLLISION"}}
    path = tmp_path / "results.jsonl"
    records = [_header(NEW, NEW_COMMIT, 1.0, "k"), trial(0.2, 2.0), trial(0.2, 4.0),
               trial(0.4, 8.0), trial(None, 16.0, fell_back=True), trial(None, 32.0)]
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    res = rl.load(path, NEW)
    f = rl.cost_factors(res, "kettle_counter", "direct")
    assert f["n"] == 3 and f["length_rad"] == 4.0 and f["min_payload_n"] == 40.0
    assert abs(f["cost_per_rad"] - 0.05) < 1e-12
    assert rl.cost_factors(res, "kettle_counter", "pregrasp") is None
    assert rl.failures(res, "kettle_counter", "direct") == {
        "reach GOAL_IN_COLLISION after rotation NOT_CAGEABLE": 1, "reach GOAL_IN_COLLISION": 1}
    # 0 deg has successes; at 10 deg its one trial failed
    assert rl.failed_everywhere(res, "kettle_counter", "direct") == (
        [10.0], {"reach GOAL_IN_COLLISION": 1})
