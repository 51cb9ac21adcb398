"""Caging grasp sets generated from the handle's geometry: non-empty per scene object,
independently re-checked (nominal and perturbed hands, coal on the URDF's hand), approach
directions beyond the grasp regions', the state check's caged cells, the summary, disk cache."""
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
from pregrasp_planner.planners.rotation.caging_candidates import (bar_coordinates, bar_frame,
                                                                  caging_candidates)
from pregrasp_planner.planners.rotation.config import MAX_CAGING_CANDIDATES, CagingConfig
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
    """Every scene object's caging set, computed (not cached) once per geometry (the two
    skillet scenes share one)."""
    wam = load_wam()
    by_key: dict[str, caging.CagingSet] = {}
    out = {}
    for s, n in OBJECTS:
        obj = load_scene(s).objects[n]
        key = caging.caging_cache_key(wam, obj, CagingConfig())
        if key not in by_key:
            by_key[key] = caging.compute_caging_set(wam, obj)
        out[(s, n)] = by_key[key]
    return out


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
    """Hand (URDF collision geometry of the full, fingered model at a caging preshape)
    against the object in its frame, with coal: no planner code involved."""

    def __init__(self, preshape: str = "cage") -> None:
        wam = load_wam()
        model = wam.full_model
        data = model.createData()
        gm = pin.buildGeomFromUrdfString(model, wam.urdf, pin.COLLISION)
        gd = pin.GeometryData(gm)
        pin.forwardKinematics(model, data, wam.arm_q_to_full_q(np.zeros(7), preshape))
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, gm, gd)
        T_grasp_world = np.linalg.inv(data.oMf[model.getFrameId(GRASP_FRAME)].homogeneous)
        hand_links = {"bh_base"} | {j.child for j in wp.HAND_JOINTS}
        self.hand = [(go.geometry, T_grasp_world @ gd.oMg[i].homogeneous)
                     for i, go in enumerate(gm.geometryObjects)
                     if model.frames[go.parentFrame].name in hand_links]
        assert len(self.hand) >= 7  # palm + 3 x (proximal, distal) at least

    def touches(self, obj, T_object_grasp: np.ndarray, delta: float,
                margin_m: float = 0.0) -> bool:
        """Hand and object in contact (closer than ``margin_m``; negative: penetrating by
        more than -margin_m) with the object turned by delta [rad]."""
        req, T_obj = coal.CollisionRequest(), _rz(delta)
        req.security_margin = margin_m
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


def _handle_point(obj, T: np.ndarray) -> np.ndarray:
    handle = obj.handle_primitive
    axis, c = handle.T_object_prim[:3, 2], handle.T_object_prim[:3, 3]
    return c + axis * np.clip(axis @ (T[:3, 3] - c), -handle.dims[1] / 2, handle.dims[1] / 2)


def _between_palm_and_spread_fingers(p: np.ndarray) -> bool:
    """The same for 'spread_cage': F1 and F2 face each other across x from knuckles at
    +-(spread pivot 0.025 + spread link 0.05) m, F3 lies open, so the region is bounded in x
    by the knuckles and in z as above; along y (the bar) by the palm's half length 0.055 m."""
    z_palm = wp.PALM_FACE_FROM_HAND_BASE_M - wp.GRASP_POINT_FROM_HAND_BASE_M
    z_tips = 0.17 - wp.GRASP_POINT_FROM_HAND_BASE_M
    return bool(z_palm < p[2] < z_tips + 0.01 and abs(p[0]) < wp.SPREAD_PIVOT_X_M + 0.05
                and abs(p[1]) < 0.055)


def _blocked_both_ways(recheck: Recheck, obj, T: np.ndarray, p_obj: np.ndarray,
                       inside=_between_palm_and_fingers) -> str | None:
    """None if turning the object either way (0.5 deg steps, up to 30 deg) touches the hand
    before the handle point leaves the palm/finger region (``inside``); else what went
    wrong."""
    for sign in (-1.0, 1.0):
        for deg in np.arange(0.5, 30.01, 0.5):
            delta = sign * math.radians(deg)
            if recheck.touches(obj, T, delta):
                break  # blocked: the hand pushes the object from here on
            p = np.linalg.inv(T) @ _rz(delta) @ np.append(p_obj, 1.0)
            if not inside(p[:3]):
                return f"handle escapes at {math.degrees(delta):.1f} deg ({p[:3]})"
        else:
            return f"not blocked within 30 deg turning {sign:+.0f}"
    return None


def _perturbations(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """n random hand offsets within the tested tolerance (2 mm, 2 deg), grasp frame."""
    out = []
    for _ in range(n):
        d = np.concatenate([rng.uniform(-0.002, 0.002, 3), np.radians(rng.uniform(-2, 2, 3))])
        T = np.eye(4)
        T[:3, :3] = pin.exp3(d[3:])
        T[:3, 3] = d[:3]
        out.append(T)
    return out


@pytest.mark.parametrize("scene_name,object_name", OBJECTS)
def test_caging_set_is_non_empty_and_every_grasp_rechecks(sets, recheck, scene_name,
                                                          object_name) -> None:
    cs = sets[(scene_name, object_name)]
    obj = load_scene(scene_name).objects[object_name]
    assert len(cs) >= 50, f"{object_name}: only {len(cs)} of {cs.num_candidates} cage"
    assert cs.T_object_grasp.shape == (len(cs), 4, 4) and cs.grid_index.shape == (len(cs), 4)
    # Every grasp holds the bar along the hand's spread axis, its axis straight ahead of the
    # grasp origin (in the hand's x-z plane) at a configured standoff (independent geometry).
    handle = obj.handle_primitive
    axis, c = handle.T_object_prim[:3, 2], handle.T_object_prim[:3, 3]
    for T in cs.T_object_grasp:
        assert abs(abs(T[:3, 0] @ axis) - 1.0) < 1e-9
        p = np.linalg.inv(T) @ np.append(_handle_point(obj, T), 1.0)
        assert abs(p[0]) < 1e-9 and abs(p[1]) < 1e-9
        assert min(abs(p[2] - s) for s in CagingConfig().standoffs_m) < 1e-9
        assert abs(axis @ (T[:3, 3] - c)) <= handle.dims[1] / 2 - 0.041 + 1e-9  # on the bar
    # Re-check a spread of grasps (all of small sets) to keep the test fast, nominal and with
    # the hand perturbed within the tested tolerance.
    rows = np.unique(np.linspace(0, len(cs) - 1, min(len(cs), 25)).round().astype(int))
    rng = np.random.default_rng(7)
    for i in rows:
        T = cs.T_object_grasp[i]
        assert not recheck.touches(obj, T, 0.0), f"grasp {i} penetrates {object_name} at rest"
        p_obj = _handle_point(obj, T)
        assert _blocked_both_ways(recheck, obj, T, p_obj) is None, f"grasp {i}"
        for D in _perturbations(rng, 2):
            why = _blocked_both_ways(recheck, obj, T @ D, p_obj)
            assert why is None, f"grasp {i} perturbed by {D[:3, 3]} m: {why}"
        lo, hi = cs.contact_angles_rad[i]
        assert lo <= 0.0 <= hi
        assert recheck.touches(obj, T, lo) and recheck.touches(obj, T, hi)


@pytest.fixture(scope="module")
def spread_sets() -> dict[str, caging.CagingSet]:
    """Each object's 'spread_cage' caging set (the second preshape), by object name."""
    wam = load_wam()
    out = {}
    for s, n in OBJECTS:
        if n not in out:
            out[n] = caging.compute_caging_set(wam, load_scene(s).objects[n],
                                               preshape="spread_cage")
    return out


@pytest.mark.parametrize("object_name", sorted({n for _, n in OBJECTS}))
def test_the_spread_cage_holds_the_bar_across_the_other_hand_axis(spread_sets,
                                                                  object_name) -> None:
    """The second preshape: F1/F2 spread to face each other, F3 open. Its grasps hold the bar
    along the hand's y axis (the 'cage' grasps: along x), and every re-checked one (coal, the
    URDF's hand at 'spread_cage') is free at rest and blocks the turning object both ways
    before the handle leaves the region between the palm and F1/F2."""
    cs = spread_sets[object_name]
    scene_name = next(s for s, n in OBJECTS if n == object_name)
    obj = load_scene(scene_name).objects[object_name]
    assert cs.preshape == "spread_cage" and len(cs) >= 50, (object_name, len(cs))
    handle = obj.handle_primitive
    axis = handle.T_object_prim[:3, 2]
    for T in cs.T_object_grasp:
        assert abs(abs(T[:3, 1] @ axis) - 1.0) < 1e-9
        p = np.linalg.inv(T) @ np.append(_handle_point(obj, T), 1.0)
        assert abs(p[0]) < 1e-9 and abs(p[1]) < 1e-9
        assert min(abs(p[2] - s) for s in CagingConfig().standoffs_m) < 1e-9
    # The cage is F1/F2's: along the bar it is one finger wide, not F3's open length.
    assert cs.cage_volume.hi[1] < 0.02 < cs.cage_volume.hi[0]
    recheck = Recheck("spread_cage")
    rows = np.unique(np.linspace(0, len(cs) - 1, min(len(cs), 12)).round().astype(int))
    for i in rows:
        T = cs.T_object_grasp[i]
        assert not recheck.touches(obj, T, 0.0), f"grasp {i} penetrates {object_name} at rest"
        why = _blocked_both_ways(recheck, obj, T, _handle_point(obj, T),
                                 _between_palm_and_spread_fingers)
        assert why is None, f"grasp {i}: {why}"


def test_contact_angles_are_where_the_object_first_touches(sets, recheck) -> None:
    cs = sets[("skillet_counter", "skillet")]
    obj = load_scene("skillet_counter").objects["skillet"]
    step = math.radians(CagingConfig().sweep_step_deg)
    for i in range(0, len(cs), 37):
        for angle in cs.contact_angles_rad[i]:
            before = angle - math.copysign(step, angle)
            if abs(angle) >= step:  # a graze of 1e-7 m (fcl) is a contact for coal
                assert not recheck.touches(obj, cs.T_object_grasp[i], before, -1e-5)


def _kettle_pose(u: float, roll_deg: float, standoff: float, side: int = 0) -> np.ndarray:
    """A kettle hand pose by hand: the bar frame is the power grasp's region frame (x up the
    bar, z toward the pivot), the hand u up the bar, rolled about it, the bar ``standoff`` in
    front of the grasp origin."""
    obj = load_scene("kettle_counter").objects["kettle"]
    T = obj.grasp_regions[0].T0_w @ np.array([[1, 0, 0, u], [0, 1, 0, 0], [0, 0, 1, 0],
                                              [0, 0, 0, 1.0]])
    R = np.eye(4)
    R[:3, :3] = pin.exp3(np.array([math.radians(roll_deg), 0.0, 0.0]))
    F = _rz(math.pi * side)
    B = np.eye(4)
    B[2, 3] = -standoff
    return T @ R @ F @ B


def test_non_caging_hand_poses_are_rejected(recheck) -> None:
    wam = load_wam()
    obj = load_scene("kettle_counter").objects["kettle"]
    tester = caging.CagingTester(wam, obj, CagingConfig())
    assert tester.test(_kettle_pose(0.0, 0.0, 0.02)) is not None  # a kept kettle grasp
    assert tester.test(_kettle_pose(0.0, 0.0, -0.02)) is None  # bar behind the grasp point
    assert tester.test(_kettle_pose(0.0, 0.0, 0.07)) is None  # handle at the fingertips
    far = _kettle_pose(0.0, 0.0, 0.3)  # nowhere near the handle
    assert not tester.collides(far) and tester.test(far) is None


def test_a_candidate_through_the_body_is_refused(sets, recheck) -> None:
    """The kettle approached from the body side (roll 180 deg: the palm faces away from the
    pivot, the fingers reach into the body) is a candidate and is refused; coal agrees that
    the hand is inside the body."""
    cs = sets[("kettle_counter", "kettle")]
    obj = load_scene("kettle_counter").objects["kettle"]
    g = cs.grid
    i_roll = int(np.argmin(np.abs(np.abs(g.rolls_rad) - math.pi)))
    for side in (0, 1):
        for i_s in range(len(g.standoffs_m)):
            T = g.poses(np.array([[1, i_roll, i_s, side]]))[0]
            assert not np.any(np.all(cs.grid_index == [1, i_roll, i_s, side], axis=1))
            assert caging.CagingTester(load_wam(), obj, CagingConfig()).test(T) is None
            assert recheck.touches(obj, T, 0.0)
    np.testing.assert_allclose(_kettle_pose(g.positions_m[1], 180.0, g.standoffs_m[0]),
                               g.poses(np.array([[1, i_roll, 0, 0]]))[0], atol=1e-12)


def _roll_in(region, T: np.ndarray) -> float | None:
    """The roll [rad] about the bar of hand pose T in a grasp region's family (T0_w Rx(roll)
    Tw_e up to a translation), or None if T's hand x is not along the region's."""
    D = np.linalg.inv(region.T0_w) @ T @ np.linalg.inv(region.Tw_e)
    if D[0, 0] < 0.99:
        return None
    return math.atan2(D[2, 1], D[1, 1])


#: Objects whose caging grasps reach approach directions their grasp regions do not have. The
#: watering can's body, 3.3 cm behind its bar, lets the cage roll +-35 deg (fine grid); on the
#: 10 deg grid that is +-30 deg, its grasp regions' range: no new direction, wider than the
#: +-20 deg the scene's caging region had.
NEW_APPROACHES = {"kettle": True, "skillet": True, "watering_can": False}


@pytest.mark.parametrize("scene_name,object_name", OBJECTS)
def test_caging_grasps_approach_where_the_grasp_regions_do_not(sets, scene_name,
                                                                object_name) -> None:
    cs = sets[(scene_name, object_name)]
    obj = load_scene(scene_name).objects[object_name]
    outside, rolls = 0, []
    for T in cs.T_object_grasp:
        inside_any = False
        for region in obj.grasp_regions:
            r = _roll_in(region, T)
            if r is None:
                continue
            rolls.append(r)
            lo, hi = region.bounds[3]
            inside_any |= lo - 1e-9 <= r <= hi + 1e-9
        outside += not inside_any
    assert len(rolls) == len(cs)  # every grasp is in the family of exactly one power region
    assert (outside > 0) == NEW_APPROACHES[object_name], (object_name, outside)
    assert max(np.degrees(np.abs(rolls))) >= 30.0 - 1e-6  # beyond the old +-20 deg


def test_bar_frame_is_the_grasp_regions_frame() -> None:
    for s, n in OBJECTS:
        obj = load_scene(s).objects[n]
        R_bar, R_region = bar_frame(obj)[:3, :3], obj.grasp_regions[0].T0_w[:3, :3]
        np.testing.assert_allclose(R_bar, R_region, atol=1e-12)


def test_kept_cells_are_the_state_checks_caged_region(sets) -> None:
    cs = sets[("kettle_counter", "kettle")]
    cfg = CagingConfig()
    cells = cs.cells(cfg.hand_offset_m, math.radians(cfg.hand_tilt_deg))
    assert all(cells.contains(T) for T in cs.T_object_grasp)
    T = cs.T_object_grasp[0]
    assert cells.contains(T @ _trans_rot(0.002, 0.0, 0.0, 0.0))  # within the tolerance
    assert not cells.contains(T @ _trans_rot(0.0, 0.005, 0.0, 0.0))  # bar off the x-z plane
    assert not cells.contains(T @ _trans_rot(0.0, 0.0, 0.0, math.radians(5.0)))  # tilted
    # A candidate refused by the test (roll 180: through the body) is outside every cell;
    # halfway between two kept neighbours along the bar is inside.
    g = cs.grid
    assert not cells.contains(g.poses(np.array([[1, 18, 1, 0]]))[0])
    for row in ([1, 0, 1, 0], [2, 0, 1, 0]):
        assert np.any(np.all(cs.grid_index == row, axis=1))
    mid = g.poses(np.array([[1, 0, 1, 0]]))[0].copy()
    mid[:3, 3] += 0.5 * (g.positions_m[2] - g.positions_m[1]) * g.T_object_bar[:3, 0]
    assert cells.contains(mid)


def test_kept_cells_answer_a_batch_as_one_pose_at_a_time(sets) -> None:
    # The rotation asks for an edge's interpolation points at once: the same answers as
    # one query per pose, over poses in, near and out of the cells (both hand sides).
    cs = sets[("kettle_counter", "kettle")]
    cfg = CagingConfig()
    cells = cs.cells(cfg.hand_offset_m, math.radians(cfg.hand_tilt_deg))
    rng = np.random.default_rng(7)
    T = cs.T_object_grasp[rng.integers(0, len(cs), 400)] @ np.array(
        [_trans_rot(*rng.normal(0.0, [0.004, 0.003, 0.004, 0.04])) for _ in range(400)])
    one_by_one = np.array([cells.contains(t) for t in T])
    assert 50 < one_by_one.sum() < 350  # both answers well represented
    np.testing.assert_array_equal(cells.contains(T), one_by_one)
    assert cells.contains(T[:0]).shape == (0,)


@pytest.mark.parametrize("scene_name,object_name", OBJECTS)
def test_an_ik_solution_of_a_kept_grasp_is_caged(sets, spread_sets, scene_name,
                                                 object_name) -> None:
    """The premise of RotationSteps.configurations checking only collisions: the hand where
    the IK puts it for a kept grasp (any solution, forward kinematics of the URDF) is in that
    grasp's cell and holds the handle point inside the cage volume, for both preshapes."""
    from pregrasp_planner.context import PlanningContext
    from pregrasp_planner.kinematics.forward import GraspFrameFK
    from wam_description.scene import geometry as geo

    ctx = PlanningContext.from_scene(scene_name)
    obj = ctx.scene.objects[object_name]
    fk = GraspFrameFK(ctx.wam.model)
    cfg = CagingConfig()
    T_wo = obj.T_world_object(obj.theta_initial_rad)
    solved = 0
    for cs in (sets[(scene_name, object_name)], spread_sets[object_name]):
        cells = cs.cells(cfg.hand_offset_m + 1e-9, math.radians(cfg.hand_tilt_deg) + 1e-9)
        for k in np.linspace(0, len(cs) - 1, 25).round().astype(int):
            for q in ctx.ik.solve(T_wo @ cs.T_object_grasp[k], free_step_rad=0.3)[:4]:
                T_og = geo.invert_pose(T_wo) @ fk.T_world_grasp(q)
                assert cells.contains(T_og), (cs.preshape, k)
                p = geo.invert_pose(T_og) @ np.append(caging.handle_point(obj, T_og), 1.0)
                assert cs.cage_volume.contains(p[:3]), (cs.preshape, k)
                solved += 1
    assert solved >= 20  # the object stands in reach: most grasps have solutions


def _trans_rot(x: float, y: float, z: float, tilt_about_y: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.array([0.0, tilt_about_y, 0.0]))
    T[:3, 3] = (x, y, z)
    return T


def test_neighbours_are_adjacent_on_the_grid_and_the_same_side(sets) -> None:
    cs = sets[("skillet_counter", "skillet")]
    n_roll = cs.grid.shape[1]
    for i in range(0, len(cs), 97):
        nb = cs.neighbours(i)
        assert len(nb) > 0 and i not in nb
        d = np.abs(cs.grid_index[nb] - cs.grid_index[i])
        d[:, 1] = np.minimum(d[:, 1], n_roll - d[:, 1])
        assert np.all(d[:, 3] == 0) and np.all(d[:, :3].max(axis=1) == 1)
        c = bar_coordinates(cs.grid.T_object_bar, cs.T_object_grasp[nb])
        c0 = bar_coordinates(cs.grid.T_object_bar, cs.T_object_grasp[i])
        assert np.all(np.abs(c[:, 0] - c0[0]) <= 0.01 + 1e-9)  # one bar step
        assert np.all(np.abs((c[:, 1] - c0[1] + math.pi) % (2 * math.pi) - math.pi)
                      <= math.radians(10.0) + 1e-9)  # one roll step, across -180/180 too
    # Roll wraps: the grasp at roll -180 has neighbours at roll +170.
    i = int(np.flatnonzero(cs.grid_index[:, 1] == n_roll // 2)[0])
    assert np.any(cs.grid_index[cs.neighbours(i), 1] == n_roll // 2 - 1)


def test_summary_says_where_on_the_handle(sets) -> None:
    kettle = sets[("kettle_counter", "kettle")].summary()
    assert kettle.tested == 1152 and kettle.kept == len(sets[("kettle_counter", "kettle")])
    assert [s.side for s in kettle.sides] == [0, 1]
    for s in kettle.sides:
        assert s.roll_arcs_deg == ((-50.0, 50.0),)  # the body blocks the rest
        assert s.positions_m == pytest.approx((-0.015, 0.015))
    skillet = sets[("skillet_counter", "skillet")].summary()
    assert all(s.roll_arcs_deg == ((-180.0, 170.0),) for s in skillet.sides)  # all round
    text = skillet.text()
    assert text.startswith("skillet: ") and "side 1" in text and "roll -180..170 deg" in text


def test_too_many_candidates_are_refused_before_any_work() -> None:
    obj = load_scene("skillet_counter").objects["skillet"]
    config = CagingConfig(bar_step_m=0.001, roll_step_deg=1.0)
    with pytest.raises(PlanningError) as info:
        caging_candidates(obj, config, 0.041, (-0.035, 0.062))
    assert info.value.code == ErrorCode.INVALID_GOAL
    assert str(MAX_CAGING_CANDIDATES) in info.value.reason
    with pytest.raises(PlanningError):
        caging.compute_caging_set(load_wam(), obj, config)


def test_cage_volume_matches_the_preshape_note() -> None:
    vol, in_cage_frame = caging.cage_volume(caging.hand_shapes_in_grasp_frame(load_wam()))
    assert in_cage_frame == vol  # 'cage' holds the bar along the grasp frame's x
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
        other = dataclasses.replace(obj, geometry=tuple(  # a thicker handle
            dataclasses.replace(p, dims=(0.013, p.dims[1])) if p.name == "handle" else p
            for p in obj.geometry))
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


@pytest.mark.parametrize("bad", [dict(bar_step_m=0.0), dict(roll_step_deg=7.0),
                                 dict(standoffs_m=()), dict(standoffs_m=(0.02, 0.02)),
                                 dict(hand_offset_m=-1.0), dict(sweep_step_deg=0.0),
                                 dict(sweep_limit_deg=1.0),
                                 dict(pivot_perturbations_deg=(math.nan,))])
def test_bad_config_is_a_typed_error(bad) -> None:
    with pytest.raises(PlanningError) as info:
        CagingConfig(**bad)
    assert info.value.code == ErrorCode.INVALID_GOAL
