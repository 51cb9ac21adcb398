"""Caging grasp sets: non-empty per scene object, independently re-checked, disk cache."""
from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.planners.rotation import caging, caging_cache
from pregrasp_planner.planners.rotation.caging_cache import load_or_compute_caging_set
from pregrasp_planner.planners.rotation.config import CagingConfig
from pregrasp_planner.errors import ErrorCode, PlanningError
from wam_description.models import GRASP_FRAME, load_wam
from wam_description.models import wam_parameters as wp
from wam_description.scene import available_scenes, load_scene

OBJECTS = [(s, name) for s in available_scenes() for name in load_scene(s).objects]


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Every test gets an empty cache directory: nothing leaks into the repo's .cache/."""
    monkeypatch.setenv("PREGRASP_CACHE_DIR", str(tmp_path / "caging"))
    return tmp_path / "caging"


@pytest.fixture(scope="module")
def sets() -> dict[tuple[str, str], caging.CagingSet]:
    wam = load_wam()
    return {(s, n): caging.compute_caging_set(wam, load_scene(s).objects[n]) for s, n in OBJECTS}


# ------------------------------------------------------------ independent re-check (coal)
def _geom(kind: str, dims: tuple[float, ...]) -> coal.CollisionGeometry:
    return {"box": lambda: coal.Box(*dims), "cylinder": lambda: coal.Cylinder(*dims),
            "capsule": lambda: coal.Capsule(*dims), "sphere": lambda: coal.Sphere(*dims)}[kind]()


def _tf(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _rz(a: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


class Recheck:
    """Hand (URDF collision geometry of the full, fingered model at the 'cage' preshape)
    against the object in its frame, with coal: no planner code involved."""

    def __init__(self) -> None:
        wam = load_wam()
        model = wam.full_model
        data = model.createData()
        gm = pin.buildGeomFromUrdfString(model, wam.urdf, pin.COLLISION)
        gd = pin.GeometryData(gm)
        pin.forwardKinematics(model, data, wam.arm_q_to_full_q(np.zeros(7), "cage"))
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, gm, gd)
        T_grasp_world = np.linalg.inv(data.oMf[model.getFrameId(GRASP_FRAME)].homogeneous)
        hand_links = {"bh_base"} | {j.child for j in wp.HAND_JOINTS}
        self.hand = [(go.geometry, T_grasp_world @ gd.oMg[i].homogeneous)
                     for i, go in enumerate(gm.geometryObjects)
                     if model.frames[go.parentFrame].name in hand_links]
        assert len(self.hand) >= 7  # palm + 3 x (proximal, distal) at least

    def touches(self, obj, T_object_grasp: np.ndarray, delta: float) -> bool:
        req, T_obj = coal.CollisionRequest(), _rz(delta)
        for prim in obj.geometry:
            g = _geom(prim.kind, prim.dims)
            Tp = _tf(T_obj @ prim.T_object_prim)
            for hg, T_gs in self.hand:
                if coal.collide(hg, _tf(T_object_grasp @ T_gs), g, Tp, req,
                                coal.CollisionResult()):
                    return True
        return False


def _between_palm_and_fingers(p: np.ndarray) -> bool:
    """Handle point (grasp frame) above the palm face, below the fingertips' 0.17 m height
    above the hand base, and inside the knuckles (|y| < F3 knuckle offset 0.05 m)."""
    z_palm = wp.PALM_FACE_FROM_HAND_BASE_M - wp.GRASP_POINT_FROM_HAND_BASE_M
    z_tips = 0.17 - wp.GRASP_POINT_FROM_HAND_BASE_M
    return bool(z_palm < p[2] < z_tips + 0.01 and abs(p[1]) < wp.F3_KNUCKLE_Y_M
                and abs(p[0]) < 0.06)


@pytest.fixture(scope="module")
def recheck() -> Recheck:
    return Recheck()


@pytest.mark.parametrize("scene_name,object_name", OBJECTS)
def test_caging_set_is_non_empty_and_every_grasp_rechecks(sets, recheck, scene_name,
                                                          object_name) -> None:
    cs = sets[(scene_name, object_name)]
    obj = load_scene(scene_name).objects[object_name]
    assert len(cs) >= 5, f"{object_name}: only {len(cs)} of {cs.num_candidates} cage"
    assert cs.T_object_grasp.shape == (len(cs), 4, 4) and cs.grid_index.shape == (len(cs), 6)
    assert np.all(obj.caging_region.contains(cs.T_object_grasp))
    handle = obj.handle_primitive
    axis, c = handle.T_object_prim[:3, 2], handle.T_object_prim[:3, 3]
    # Re-check a spread of grasps (all of small sets) to keep the test fast.
    rows = np.unique(np.linspace(0, len(cs) - 1, min(len(cs), 25)).round().astype(int))
    for i in rows:
        T = cs.T_object_grasp[i]
        assert not recheck.touches(obj, T, 0.0), f"grasp {i} penetrates {object_name} at rest"
        g = T[:3, 3]
        p_obj = c + axis * np.clip(axis @ (g - c), -handle.dims[1] / 2, handle.dims[1] / 2)
        for sign in (-1.0, 1.0):
            for deg in np.arange(0.5, 5.01, 0.5):
                delta = sign * math.radians(deg)
                if recheck.touches(obj, T, delta):
                    break  # blocked: the hand pushes the object from here on
                p = np.linalg.inv(T) @ _rz(delta) @ np.append(p_obj, 1.0)
                assert _between_palm_and_fingers(p[:3]), \
                    f"grasp {i}: handle escapes at {math.degrees(delta):.1f} deg ({p[:3]})"
        lo, hi = cs.contact_angles_rad[i]
        assert lo <= 0.0 <= hi
        assert recheck.touches(obj, T, lo) and recheck.touches(obj, T, hi)


def test_contact_angles_are_where_the_object_first_touches(sets, recheck) -> None:
    cs = sets[("skillet_counter", "skillet")]
    obj = load_scene("skillet_counter").objects["skillet"]
    step = math.radians(CagingConfig().sweep_step_deg)
    for i in range(0, len(cs), 37):
        for angle in cs.contact_angles_rad[i]:
            before = angle - math.copysign(step, angle)
            if abs(angle) >= step:
                assert not recheck.touches(obj, cs.T_object_grasp[i], before)


def test_non_caging_hand_poses_are_rejected() -> None:
    wam = load_wam()
    obj = load_scene("kettle_counter").objects["kettle"]
    tester = caging.CagingTester(wam, obj, CagingConfig())
    region = obj.caging_region
    T_ok = region.pose([0.0, 0.0, -0.01, 0.0, 0.0, 0.0])  # a kept kettle grasp (2 cm back)
    assert tester.test(T_ok) is not None
    assert tester.test(region.pose([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])) is None  # into the body
    assert tester.test(region.pose([0.0, 0.0, -0.09, 0.0, 0.0, 0.0])) is None  # handle at the tips
    far = region.pose([0.0, 0.0, -0.3, 0.0, 0.0, 0.0])  # nowhere near the handle
    assert not tester.collides(far) and tester.test(far) is None


def test_cage_volume_matches_the_preshape_note() -> None:
    vol = caging.cage_volume(caging.hand_shapes_in_grasp_frame(load_wam()))
    assert vol.lo[2] == pytest.approx(-0.035, abs=1e-6)  # palm face, 0.085 m above the base
    assert 0.045 < vol.hi[2] < 0.07  # fingertips ~0.17-0.18 m above the hand base
    assert 0.025 < vol.hi[1] < 0.04 and vol.lo[1] == -vol.hi[1]
    assert vol.contains(np.zeros(3)) and not vol.contains(np.array([0.0, 0.05, 0.0]))


def test_cache_hit_returns_the_identical_set(_cache_dir: Path) -> None:
    wam = load_wam()
    obj = load_scene("watering_can_plant").objects["watering_can"]
    first = load_or_compute_caging_set(wam, obj)
    files = list(_cache_dir.glob("*.npz"))
    assert [f.stem for f in files] == [first.key] and not list(_cache_dir.glob("*.tmp"))
    second = load_or_compute_caging_set(wam, obj)
    for field in ("T_object_grasp", "grid_index", "contact_angles_rad"):
        np.testing.assert_array_equal(getattr(first, field), getattr(second, field))
    assert second.cage_volume == first.cage_volume
    assert second.num_candidates == first.num_candidates


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "wrong_key"])
def test_a_corrupt_cache_file_is_recomputed(_cache_dir: Path, caplog, damage: str) -> None:
    wam = load_wam()
    obj = load_scene("watering_can_plant").objects["watering_can"]
    good = load_or_compute_caging_set(wam, obj)
    path = _cache_dir / f"{good.key}.npz"
    raw = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not a cache file")
    elif damage == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "empty":
        path.write_bytes(b"")
    else:  # a valid file written for different inputs
        other = dataclasses.replace(obj, handle="handle_top")
        load_or_compute_caging_set(wam, other)
        other_key = caging.caging_cache_key(wam, other, CagingConfig())
        path.write_bytes((_cache_dir / f"{other_key}.npz").read_bytes())
    with caplog.at_level(logging.WARNING, logger="pregrasp_planner.planners.rotation.caging_cache"):
        again = load_or_compute_caging_set(wam, obj)
    assert any("recomputing" in r.getMessage() for r in caplog.records)
    np.testing.assert_array_equal(again.T_object_grasp, good.T_object_grasp)
    # ... and the recomputed set was written back, readable again.
    np.testing.assert_array_equal(caging_cache._load(path, good.key, obj.name).T_object_grasp,
                                  good.T_object_grasp)


def test_unwritable_cache_directory_still_returns_a_set(tmp_path: Path, monkeypatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv("PREGRASP_CACHE_DIR", str(blocker / "caging"))
    cs = load_or_compute_caging_set(load_wam(), load_scene("kettle_counter").objects["kettle"])
    assert len(cs) > 0


def test_cache_key_follows_geometry_not_placement() -> None:
    wam = load_wam()
    obj = load_scene("kettle_counter").objects["kettle"]
    key = caging.caging_cache_key(wam, obj, CagingConfig())
    moved = dataclasses.replace(obj, pivot_xy_world=np.array([3.0, 1.0]), theta_initial_rad=1.0)
    assert caging.caging_cache_key(wam, moved, CagingConfig()) == key
    fat = dataclasses.replace(obj, geometry=tuple(
        dataclasses.replace(p, dims=(0.02, p.dims[1])) if p.name == "handle" else p
        for p in obj.geometry))
    assert caging.caging_cache_key(wam, fat, CagingConfig()) != key
    assert caging.caging_cache_key(wam, obj, CagingConfig(hand_offset_m=0.004)) != key
    assert caging.caging_cache_key(wam, obj, CagingConfig(), preshape="closed") != key


def test_cache_dir_defaults_to_the_repository(monkeypatch) -> None:
    monkeypatch.delenv("PREGRASP_CACHE_DIR")
    monkeypatch.setenv("PREGRASP_ROOT", "/some/repo")
    assert caging_cache.cache_dir() == Path("/some/repo/.cache/caging")
    monkeypatch.delenv("PREGRASP_ROOT")
    repo = Path(__file__).resolve().parents[3]  # tests/unit/pregrasp_planner/ -> the checkout
    assert caging_cache.cache_dir() == repo / ".cache" / "caging"


@pytest.mark.parametrize("bad", [dict(grid_counts=(0, 1, 1, 1, 1, 1)), dict(hand_offset_m=-1.0),
                                 dict(sweep_step_deg=0.0), dict(sweep_limit_deg=1.0),
                                 dict(pivot_perturbations_deg=(math.nan,))])
def test_bad_config_is_a_typed_error(bad) -> None:
    with pytest.raises(PlanningError) as info:
        CagingConfig(**bad)
    assert info.value.code == ErrorCode.INVALID_GOAL
