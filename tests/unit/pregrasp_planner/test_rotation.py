"""Caging rotation (randomized A*): success to the selected theta_t, independent validation,
determinism and typed failures."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_referee import path_validators as pv
from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import ErrorCode, PlanningCanceled, PlanningError
from pregrasp_planner.planners.rotation.config import RotationConfig
from pregrasp_planner.planners.rotation import planner as rotation_planner
from pregrasp_planner.planners.rotation.planner import RotationResult, plan_caging_rotation
from pregrasp_planner.planners.rotation.steps import RotationSteps, StartFeed, rotation_world
from pregrasp_planner.selection.transition import select_transition
from wam_description.models import GRASP_FRAME
from wam_description.scene import load_scene

#: A kettle presentation the caging set can reach (the scene's 15 deg, handle turned away, is
#: out of reach for caging and power grasps alike; see test_kettle_default_presentation).
KETTLE_CAGEABLE_THETA = math.radians(60.0)


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("PREGRASP_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "caging"))


@pytest.fixture(scope="module")
def ctxs() -> dict[str, PlanningContext]:
    return {name: PlanningContext.from_scene(name)
            for name in ("skillet_counter", "kettle_counter", "watering_can_plant")}


def _validate(ctx: PlanningContext, result: RotationResult, object_name: str, theta_i: float,
              theta_t: float) -> None:
    """Everything about a rotation path, with checkers that share nothing with the planner."""
    scene = load_scene(ctx.scene.name)  # fresh scene, fresh (coal) checkers
    path, th = result.path, result.object_thetas
    assert path.shape == (len(th), 7) and len(path) >= 2
    assert th[0] == theta_i
    assert abs(pv.wrap(th[-1] - theta_t)) < 1e-9
    assert np.all(np.diff(th) * np.sign(th[-1] - th[0]) >= 0.0)  # monotonic turn
    cfg = RotationConfig()
    nodes = path[result.waypoint_indices]
    assert result.waypoint_indices[0] == 0 and result.waypoint_indices[-1] == len(path) - 1
    assert np.max(np.abs(np.diff(nodes, axis=0))) <= cfg.max_joint_step_rad + 1e-12
    assert pv.check_limits(path, ctx.wam) == []
    assert pv.check_continuity(path, cfg.interpolation_step_rad + 1e-9) == []
    assert pv.check_rotation(path, th, ctx.wam, scene, object_name, theta_i, theta_t,
                             preshape=result.hand_preshape) == []
    # The hand can open at the end for the reach that follows, and the approach's hand is
    # free at the start (the referee's coal check, touching neither the world nor the object).
    assert pv.check_collision_free(path[-1:], ctx.wam, scene, preshape="open",
                                   object_name=object_name, object_thetas=th[-1:]) == []
    assert pv.check_collision_free(path[:1], ctx.wam, scene, preshape=result.approach_preshape,
                                   object_name=object_name, object_thetas=th[:1]) == []
    # Stricter than caging needs: the caging hand does not touch the object at all.
    assert pv.check_collision_free(path, ctx.wam, scene, preshape=result.hand_preshape,
                                   object_name=object_name, object_thetas=th,
                                   hand_may_touch_object=False) == []
    # At every search node the hand is exactly at its caging grasp on the turned object.
    obj = scene.objects[object_name]
    data = ctx.wam.model.createData()
    fid = ctx.wam.model.getFrameId(GRASP_FRAME)
    for i in result.waypoint_indices:
        pin.framesForwardKinematics(ctx.wam.model, data, path[i])
        expected = obj.T_world_object(th[i]) @ result.caging_set.T_object_grasp[
            result.grasp_indices[i]]
        np.testing.assert_allclose(data.oMf[fid].homogeneous, expected, atol=1e-6)
    assert any(np.array_equal(path[0], q) for q in result.start_configurations)
    np.testing.assert_array_equal(result.start_configurations[result.start_index], path[0])


def test_skillet_rotates_to_the_selected_orientation(ctxs) -> None:
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    theta_t = select_transition(ctx, "skillet", theta_i).theta_target_rad
    assert abs(pv.wrap(theta_t - theta_i)) > math.radians(20)  # a real turn
    result = plan_caging_rotation(ctx, "skillet", theta_i, theta_t, seed=0)
    _validate(ctx, result, "skillet", theta_i, theta_t)
    assert 1 <= result.expansions <= 200 and result.planning_time_s > 0
    assert ctx.checker.hand_preshape == "open"  # the shared checker was not touched


def test_kettle_rotates_from_the_scenes_presentation(ctxs) -> None:
    """The scene presents the kettle at a cageable orientation (60 deg; 15 deg is not, see
    test_not_cageable_at_the_target): the rotation to the selected target succeeds."""
    ctx = ctxs["kettle_counter"]
    theta_i = ctx.scene.objects["kettle"].theta_initial_rad
    assert theta_i == pytest.approx(KETTLE_CAGEABLE_THETA)
    theta_t = select_transition(ctx, "kettle", theta_i).theta_target_rad
    assert abs(pv.wrap(theta_t - theta_i)) > math.radians(20)  # a real turn
    result = plan_caging_rotation(ctx, "kettle", theta_i, theta_t, seed=0)
    _validate(ctx, result, "kettle", theta_i, theta_t)


def test_kettle_rotates_from_a_cageable_presentation(ctxs) -> None:
    ctx = ctxs["kettle_counter"]
    theta_t = select_transition(ctx, "kettle", KETTLE_CAGEABLE_THETA).theta_target_rad
    result = plan_caging_rotation(ctx, "kettle", KETTLE_CAGEABLE_THETA, theta_t, seed=1)
    _validate(ctx, result, "kettle", KETTLE_CAGEABLE_THETA, theta_t)


def test_deterministic_for_a_seed(ctxs) -> None:
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    a = plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 0.8, seed=3)
    b = plan_caging_rotation(PlanningContext.from_scene("skillet_counter"), "skillet", theta_i,
                             theta_i + 0.8, seed=3)
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.object_thetas, b.object_thetas)
    np.testing.assert_array_equal(a.grasp_indices, b.grasp_indices)
    assert a.expansions == b.expansions


def test_reference_configuration_picks_the_start(ctxs) -> None:
    ctx = ctxs["kettle_counter"]
    theta_i = math.radians(80.0)
    r = plan_caging_rotation(ctx, "kettle", theta_i, theta_i + 0.3, seed=0)
    far = r.start_configurations[-1]
    r2 = plan_caging_rotation(ctx, "kettle", theta_i, theta_i + 0.3, seed=0, q_reference=far)
    np.testing.assert_array_equal(r2.start_configurations[0], far)


def test_no_turn_is_a_single_caging_configuration(ctxs) -> None:
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    r = plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 2 * math.pi, seed=0)
    assert r.path.shape == (1, 7) and r.expansions == 0 and r.object_thetas[0] == theta_i


def test_not_cageable_when_the_object_is_out_of_reach() -> None:
    scene = load_scene("skillet_counter")
    obj = scene.objects["skillet"]
    far = dataclasses.replace(obj, pivot_xy_world=np.array([2.5, -0.05]))
    ctx = PlanningContext.from_scene(dataclasses.replace(scene, objects={"skillet": far}))
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "skillet", obj.theta_initial_rad, 0.5)
    assert info.value.code == ErrorCode.NOT_CAGEABLE and "theta_i" in info.value.reason


def test_not_cageable_at_the_target(ctxs) -> None:
    # Kettle handle pointing to the robot's right-rear (250 deg, in the 170-330 deg band no
    # caging grasp reaches, test_caging_reach): no caging configuration there.
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctxs["kettle_counter"], "kettle", KETTLE_CAGEABLE_THETA,
                             math.radians(250.0))
    assert info.value.code == ErrorCode.NOT_CAGEABLE and "theta_t" in info.value.reason


@pytest.mark.parametrize("direction", ["shortest", "both"])
def test_expansions_exhausted_for_a_large_turn(ctxs, direction: str) -> None:
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    cfg = RotationConfig(max_expansions=1, direction=direction)
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "skillet", theta_i, theta_i + math.radians(60), config=cfg)
    err = info.value
    assert err.code == ErrorCode.EXPANSIONS_EXHAUSTED and "best theta" in err.reason
    # One line per search: per preshape, and per direction with 'both' (the hook cage fails
    # first, then the spread cage is tried, and it fails the same way).
    searches = 2 if direction == "both" else 1
    assert [d.split(":")[0] for d in err.details] == ["cage"] * searches + ["spread_cage"] * searches
    assert all("turning" in d and "expansion budget spent" in d for d in err.details)


def test_a_turn_across_an_uncageable_gap_is_refused_and_the_search_agrees(ctxs,
                                                                          monkeypatch) -> None:
    """Measured in the grid (seed 0): the kettle at 230 deg, whose selection picks 110 deg,
    stopped at 203 deg after 58 of the 200 expansions. Between them (the handle toward the
    robot, 160-200 deg) no caging grasp of either preshape has a collision-free configuration,
    so no budget would do: the rotation is refused for that stretch without a search
    (:mod:`.cageable`), and the search, run anyway, says the reachable states ran out, not
    the budget."""
    from pregrasp_planner.planners.rotation.cageable import cageable_at
    from pregrasp_planner.planners.rotation.planner import _Search
    from pregrasp_planner.planners.rotation.steps import rotation_world

    ctx = ctxs["kettle_counter"]
    obj, cfg, world = ctx.scene.objects["kettle"], RotationConfig(), rotation_world(ctx)
    for preshape in cfg.hand_preshapes:
        search = _Search(ctx, obj, world.caging_set(ctx, obj, cfg.caging, None, preshape),
                         cfg, world)
        assert cageable_at(search, math.radians(180.0), ctx.wam.q_home, lambda: None) is None
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "kettle", math.radians(230.0), math.radians(110.0), seed=0)
    assert info.value.code == ErrorCode.NOT_CAGEABLE
    assert "not searched" in info.value.details[-1]
    monkeypatch.setattr(rotation_planner, "uncageable_stretch", lambda *args: None)
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "kettle", math.radians(230.0), math.radians(110.0), seed=0)
    err = info.value
    assert err.code == ErrorCode.EXPANSIONS_EXHAUSTED
    assert "no unexpanded caged state left" in err.details[-1]
    best = float(err.details[-1].split("best theta ")[1].split(" deg")[0])
    assert 180.0 < best < 230.0


def test_a_grazing_edge_is_dropped_and_the_search_goes_on(ctxs, monkeypatch) -> None:
    """The dense check is lazy: an edge that fails it kills its node (and every path through
    it), and the search finds another way. Here the first three edges out of a start that the
    search checks are declared grazing."""
    from pregrasp_planner.planners.rotation import steps as rotation_steps

    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    theta_t = theta_i + math.radians(40)
    free = plan_caging_rotation(ctx, "skillet", theta_i, theta_t, seed=1)
    rejected: list[np.ndarray] = []
    real = rotation_steps.RotationSteps.edge_verified

    def edge_verified(self, a, b) -> bool:
        if a.parent is None and len(rejected) < 3:
            rejected.append(b.q.copy())
            return False
        return real(self, a, b)

    monkeypatch.setattr(rotation_steps.RotationSteps, "edge_verified", edge_verified)
    result = plan_caging_rotation(ctx, "skillet", theta_i, theta_t, seed=1)
    _validate(ctx, result, "skillet", theta_i, theta_t)
    assert len(rejected) == 3
    assert any(np.array_equal(free.path[free.waypoint_indices[1]], q) for q in rejected)
    nodes = result.path[result.waypoint_indices]
    for q in rejected:
        assert not np.any(np.all(nodes == q, axis=1))


def test_every_edge_failing_the_dense_check_is_a_typed_failure(ctxs, monkeypatch) -> None:
    from pregrasp_planner.planners.rotation import steps as rotation_steps

    monkeypatch.setattr(rotation_steps.RotationSteps, "edge_verified", lambda self, a, b: False)
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "skillet", theta_i, theta_i + math.radians(40),
                             config=RotationConfig(max_expansions=20))
    assert info.value.code == ErrorCode.EXPANSIONS_EXHAUSTED
    assert "edges failed the dense check" in info.value.reason


@pytest.mark.parametrize("theta_i,theta_t", [(math.nan, 0.0), (0.0, math.inf), ("x", 0.0)])
def test_invalid_angles(ctxs, theta_i, theta_t) -> None:
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctxs["skillet_counter"], "skillet", theta_i, theta_t)
    assert info.value.code == ErrorCode.INVALID_GOAL


@pytest.mark.parametrize("bad", [dict(max_expansions=0), dict(theta_step_deg=math.nan),
                                 dict(theta_spread_deg=20.0), dict(max_joint_step_rad=-1.0),
                                 dict(direction="sideways"), dict(heuristic_weight=math.inf)])
def test_bad_config_is_a_typed_error(bad) -> None:
    with pytest.raises(PlanningError) as info:
        RotationConfig(**bad)
    assert info.value.code == ErrorCode.INVALID_GOAL


def test_unknown_object_and_bad_reference(ctxs) -> None:
    ctx = ctxs["skillet_counter"]
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "teapot", 0.0, 1.0)
    assert info.value.code == ErrorCode.UNKNOWN_OBJECT
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "skillet", 0.0, 1.0, q_reference=np.zeros(6))
    assert info.value.code == ErrorCode.INVALID_GOAL


def test_cancel_and_progress(ctxs) -> None:
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    with pytest.raises(PlanningCanceled):
        plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 1.0, should_stop=lambda: True)
    seen: list[float] = []
    plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 0.6,
                         progress=lambda f, text: seen.append(f))
    assert seen and all(0.0 <= f <= 1.0 for f in seen) and seen == sorted(seen)


def test_watering_can_turns_with_the_spread_cage() -> None:
    """190 -> 230 deg within the paper's 200 expansions. The hook cannot start it (its fingers
    cannot close from the approach's shape there); the spread cage can. Before issue 13 this
    test turned 190 -> 240 deg past the wrist singularity (q6 = 0); that turn now reaches
    240 deg but the hand cannot open to the flat open hand there, and this one stays 0.86 rad
    from q6 = 0, so the step halving near the singularity is not exercised here any more."""
    ctx = PlanningContext.from_scene("watering_can_plant")
    theta_i, theta_t = math.radians(190.0), math.radians(230.0)
    result = plan_caging_rotation(ctx, "watering_can", theta_i, theta_t, seed=0)
    assert result.expansions <= 200 and result.hand_preshape == "spread_cage"
    _validate(ctx, result, "watering_can", theta_i, theta_t)


def test_the_spread_cage_turns_the_watering_can_where_the_hook_cannot(ctxs) -> None:
    """The second caging preshape (F1/F2 spread to face each other across the bar, F3 open) is
    tried when the hook cage fails: with the watering can presented at 330 deg (found by a 30 deg
    sweep of every scene) none of its 104 hook-cage grasps has a collision-free configuration
    the hand can arrive at and close from, the spread cage's has, and that rotation passes the
    referee's caging test for the preshape it reports."""
    ctx = ctxs["watering_can_plant"]
    theta_i, theta_t = math.radians(330.0), math.radians(370.0)
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "watering_can", theta_i, theta_t,
                             config=RotationConfig(hand_preshapes=("cage",)))
    assert info.value.code == ErrorCode.NOT_CAGEABLE and "'cage'" in info.value.reason
    result = plan_caging_rotation(ctx, "watering_can", theta_i, theta_t, seed=0)
    assert result.hand_preshape == "spread_cage" == result.caging_set.preshape
    _validate(ctx, result, "watering_can", theta_i, theta_t)
    # The hook cage's referee test does not accept the spread cage's path: the preshape matters.
    scene = load_scene(ctx.scene.name)
    assert pv.check_rotation(result.path, result.object_thetas, ctx.wam, scene, "watering_can",
                             theta_i, theta_t, preshape="cage") != []


def test_every_preshape_failing_is_reported_per_preshape(ctxs) -> None:
    ctx = ctxs["kettle_counter"]
    theta = math.radians(180.0)  # handle toward the robot: neither preshape cages
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "kettle", theta, theta + math.radians(20.0))
    err = info.value
    assert err.code == ErrorCode.NOT_CAGEABLE
    assert "cage: no collision-free 'cage'" in err.reason
    assert "spread_cage: no collision-free 'spread_cage'" in err.reason


@pytest.mark.parametrize("bad", [(), ("cage", "cage"), ("fist",), ["cage"]])
def test_bad_hand_preshapes_are_a_typed_error(bad) -> None:
    with pytest.raises(PlanningError) as info:
        RotationConfig(hand_preshapes=bad)
    assert info.value.code == ErrorCode.INVALID_GOAL and "hand_preshapes" in info.value.reason
    assert "spread_cage" in info.value.reason  # names the valid ones


def test_the_turn_ends_where_the_hand_can_open() -> None:
    """The grid's first run turned the skillet in the cabinet scene from 130 to 70 deg (that
    trial's seed) and ended with F3 curled under the handle: opening the hand put its distal
    link into the table top, and the reach refused the start. A goal node where the open hand
    collides is not a goal."""
    import zlib

    ctx = PlanningContext.from_scene("skillet_cabinet")
    seed = zlib.crc32(b"skillet_cabinet|130.000|0")  # experiments_lib.Trial.plan_seed
    theta_i, theta_t = math.radians(130.0), math.radians(70.0)
    result = plan_caging_rotation(ctx, "skillet", theta_i, theta_t, seed=seed)
    scene = load_scene(ctx.scene.name)
    assert pv.check_collision_free(result.path[-1:], ctx.wam, scene, preshape="open",
                                   object_name="skillet",
                                   object_thetas=result.object_thetas[-1:]) == []


def _caging_steps(ctx: PlanningContext, name: str, preshape: str) -> RotationSteps:
    """The rotation's states and steps for ``name`` in caging ``preshape``, default config."""
    cfg = RotationConfig()
    world = rotation_world(ctx)
    obj = ctx.object(name)
    return RotationSteps(ctx, obj, world.caging_set(ctx, obj, cfg.caging, None, preshape),
                         cfg, world)


def test_children_are_those_of_one_ik_call_per_step(ctxs) -> None:
    """The successors' IK is one batch per round; a second implementation with one IK call per
    (theta, grasp) step, as the search did before, gives the same children in the same order."""
    from pregrasp_planner.planners.rotation.steps import Node

    ctx = ctxs["skillet_counter"]
    steps = _caging_steps(ctx, "skillet", "cage")
    obj, cfg, world = steps.obj, steps.cfg, steps.w
    theta = obj.theta_initial_rad
    result = plan_caging_rotation(ctx, "skillet", theta, theta + 0.6, seed=1)
    rng = np.random.default_rng(0)
    compared = 0
    for row in result.waypoint_indices[:-1]:
        q, th, k = result.path[row], result.object_thetas[row], int(result.grasp_indices[row])
        node = Node(q, float(th), k, 0.0, None)
        trials = [(float(th) + d, int(kk)) for d in (0.13, 0.05, 0.0)
                  for kk in [k] + list(rng.choice(steps.cs.neighbours(k), 2, replace=False))]
        expected = []
        for t, kk in trials:
            T = steps.pose(t, kk)
            if world.checker.hand_collides(T, ignore_objects=("skillet",)):
                continue
            for s in ctx.ik.solve(T, q_seed=q, free_step_rad=cfg.ik_free_step_rad,
                                  max_solutions=cfg.ik_solutions):
                if np.max(np.abs(s - q)) <= cfg.max_joint_step_rad and \
                        steps.motion_valid(q, float(th), s, t):
                    expected.append((t, kk, s))
                    break
        got = steps.children(node, trials)
        assert [(c.theta, c.k) for c in got] == [(t, kk) for t, kk, _ in expected]
        for c, (_, _, s) in zip(got, expected):
            np.testing.assert_array_equal(c.q, s)
        compared += len(got)
    assert compared > 0


def test_motion_checks_all_points_of_an_edge_as_one_state_at_a_time(ctxs) -> None:
    """motion_valid tests an edge's interpolation points' caging at once; a second
    implementation, one state at a time (hand cell, handle in the cage volume, collisions) at
    every point, gives the same answer on edges of a plan and on perturbed ones (caged or not,
    colliding or not)."""
    from pregrasp_planner.planners.rotation.caging_tester import handle_point
    from wam_description.scene.geometry import invert_pose

    ctx = ctxs["skillet_counter"]
    steps = _caging_steps(ctx, "skillet", "cage")
    obj, world = steps.obj, steps.w
    theta = obj.theta_initial_rad
    result = plan_caging_rotation(ctx, "skillet", theta, theta + 0.6, seed=1)

    def one_state(q: np.ndarray, th: float) -> bool:
        T_og = invert_pose(obj.T_world_object(th)) @ world.grasp_fk.T_world_grasp(q)
        p = invert_pose(T_og) @ np.append(handle_point(obj, T_og), 1.0)
        return bool(steps.cells.contains(T_og)) and bool(steps.volume.contains(p[:3])) \
            and steps.collision_free(q, th)

    rng = np.random.default_rng(4)
    answers, caged_points = [], []
    rows = result.waypoint_indices
    for a, b in zip(rows[:-1], rows[1:]):
        for noise in (0.0, 0.02, 0.1, 0.3):
            q0, th0 = result.path[a], float(result.object_thetas[a])
            q1 = result.path[b] + rng.normal(0.0, noise, 7)
            th1 = float(result.object_thetas[b]) + rng.normal(0.0, noise)
            n = steps.segments(q0, th0, q1, th1)
            expected = all(one_state(q0 + (i / n) * (q1 - q0), th0 + (i / n) * (th1 - th0))
                           for i in range(1, n + 1))
            assert steps.motion_valid(q0, th0, q1, th1) == expected
            s_ = np.arange(1, n + 1) / n
            Q, th = q0 + s_[:, None] * (q1 - q0), th0 + s_ * (th1 - th0)
            np.testing.assert_array_equal(steps.caged(Q, th), [
                bool(steps.cells.contains(T)) and bool(steps.volume.contains(
                    (invert_pose(T) @ np.append(handle_point(obj, T), 1.0))[:3]))
                for T in (invert_pose(obj.T_world_object(t)) @ world.grasp_fk.T_world_grasp(q)
                          for q, t in zip(Q, th))])
            caged_points.append(steps.caged(Q, th))
            assert steps.state_valid(q1, th1) == one_state(q1, th1)
            answers.append(expected)
    assert any(answers) and not all(answers)
    caged_points = np.concatenate(caged_points)
    assert caged_points.any() and not caged_points.all()


def test_start_batches_are_each_grasps_configurations_in_grasp_order(ctxs) -> None:
    """The lazy start search's batches (batched IK) hold what a per-grasp query finds, grasp
    by grasp in grasp_order, up to start_grasps grasps: laziness changes when starts are made,
    not which."""
    ctx = ctxs["skillet_counter"]
    cfg = RotationConfig(start_grasps=12)
    world = rotation_world(ctx)
    obj = ctx.object("skillet")
    steps = RotationSteps(ctx, obj, world.caging_set(ctx, obj, cfg.caging), cfg, world)
    theta = obj.theta_initial_rad
    batches = list(steps.start_batches(theta, ctx.wam.q_home, cfg.start_solutions_per_grasp,
                                       max_grasps=cfg.start_grasps))
    expected, found = [], 0
    for k in steps.grasp_order(theta, ctx.wam.q_home).tolist():
        qs = steps.configurations(theta, k, ctx.wam.q_home, cfg.start_solutions_per_grasp,
                                  arrive_open=True)
        expected += [(k, q) for q in qs]
        found += len(qs) > 0
        if found == cfg.start_grasps:
            break
    made = [(k, q) for batch in batches for q, k in batch]
    assert sorted(k for k, _ in made) == sorted(k for k, _ in expected)
    for k, q in expected:
        assert any(kk == k and np.allclose(qq, q, atol=1e-12) for kk, qq in made)
    assert len({k for k, _ in made}) == cfg.start_grasps
    for batch in batches:  # nearest the reference first within a batch
        d = [np.linalg.norm(q - ctx.wam.q_home) for q, _ in batch]
        assert d == sorted(d)


def test_a_search_whose_starts_lead_nowhere_makes_every_start(ctxs, monkeypatch) -> None:
    """Lazy starts lose nothing: when no start can take a step (a joint step limit no IK
    solution meets), the search makes and expands every start before it gives up, as an
    eager start search would; a search that succeeds makes fewer."""
    made: list[int] = []

    class CountingFeed(StartFeed):
        def more(self):
            batch = super().more()
            made.append(len(batch))
            return batch

    monkeypatch.setattr(rotation_planner, "StartFeed", CountingFeed)
    ctx = ctxs["skillet_counter"]
    theta_i = ctx.scene.objects["skillet"].theta_initial_rad
    stuck = RotationConfig(max_joint_step_rad=0.01, start_grasps=10, hand_preshapes=("cage",))
    with pytest.raises(PlanningError) as info:
        plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 0.8, config=stuck, seed=0)
    assert info.value.code == ErrorCode.EXPANSIONS_EXHAUSTED
    assert "no unexpanded caged state left" in info.value.reason
    world = rotation_world(ctx)
    obj = ctx.object("skillet")
    steps = RotationSteps(ctx, obj, world.caging_set(ctx, obj, stuck.caging), stuck, world)
    eager = sum(len(b) for b in steps.start_batches(
        theta_i, ctx.wam.q_home, stuck.start_solutions_per_grasp, max_grasps=stuck.start_grasps))
    assert made[-1] == 0 and len(made) > 2  # batch after batch, until none was left
    assert sum(made) == eager

    made.clear()
    result = plan_caging_rotation(ctx, "skillet", theta_i, theta_i + 0.8, seed=0)
    assert len(result.start_configurations) == sum(made) < eager


def test_a_turn_proven_clear_plans_as_one_checked_at_every_state(ctxs, monkeypatch) -> None:
    """Skipping the object's per-state check where its turn is proven clear
    (CollisionChecker.object_turn_clear) changes nothing: the same rotation as with the check
    at every state."""
    ctx = ctxs["kettle_counter"]
    theta_t = select_transition(ctx, "kettle", KETTLE_CAGEABLE_THETA).theta_target_rad
    proven = plan_caging_rotation(ctx, "kettle", KETTLE_CAGEABLE_THETA, theta_t, seed=1)
    monkeypatch.setattr(CollisionChecker, "object_turn_clear", lambda self, name: False)
    checked = plan_caging_rotation(ctx, "kettle", KETTLE_CAGEABLE_THETA, theta_t, seed=1)
    np.testing.assert_array_equal(proven.path, checked.path)
    np.testing.assert_array_equal(proven.object_thetas, checked.object_thetas)
    np.testing.assert_array_equal(proven.grasp_indices, checked.grasp_indices)


# ------------------------------------------------------------- stretches no step can cross

def test_a_turn_across_an_uncageable_stretch_is_refused_without_a_search(ctxs,
                                                                       monkeypatch) -> None:
    """The watering can from 230 to 330 deg passes orientations where no spread_cage grasp
    has a configuration: the stretch is wider than a step (10 deg), every sampled orientation
    in it has none, and the rotation is refused (NOT_CAGEABLE) without a search, where the
    search, run anyway, spends its budget short of the stretch."""
    from pregrasp_planner.planners.rotation.cageable import uncageable_stretch

    ctx = ctxs["watering_can_plant"]
    steps = _caging_steps(ctx, "watering_can", "spread_cage")
    theta_i, theta_t = math.radians(230.0), math.radians(330.0)
    a, b = uncageable_stretch(steps, theta_i, theta_t, ctx.wam.q_home, lambda: None)
    assert theta_i < a < b < theta_t and b - a >= math.radians(10.0) - 1e-9
    for deg in np.arange(round(math.degrees(a)), round(math.degrees(b)) + 1):
        th = math.radians(float(deg))
        assert all(len(steps.configurations(th, k, ctx.wam.q_home, 1)) == 0
                   for k in range(len(steps.cs)))
    # The grasps' configurations just before the stretch: it starts where they end.
    assert any(len(steps.configurations(a - math.radians(1.0), k, ctx.wam.q_home, 1))
               for k in range(len(steps.cs)))

    runs: list[float] = []
    original_run = rotation_planner._Search.run

    def counted_run(self, *args, **kwargs):
        runs.append(1.0)
        return original_run(self, *args, **kwargs)

    monkeypatch.setattr(rotation_planner._Search, "run", counted_run)
    config = RotationConfig(hand_preshapes=("spread_cage",))
    with pytest.raises(PlanningError) as err:
        plan_caging_rotation(ctx, "watering_can", theta_i, theta_t, config=config)
    assert err.value.code == ErrorCode.NOT_CAGEABLE and "not searched" in err.value.reason
    assert runs == []

    monkeypatch.setattr(rotation_planner, "uncageable_stretch", lambda *args: None)
    with pytest.raises(PlanningError) as err:
        plan_caging_rotation(ctx, "watering_can", theta_i, theta_t, config=config)
    assert err.value.code == ErrorCode.EXPANSIONS_EXHAUSTED and runs == [1.0]
    best = float(err.value.reason.split("best theta ")[1].split(" deg")[0])
    assert best < math.degrees(a)


@pytest.mark.parametrize("scene_name,object_name", [("skillet_counter", "skillet"),
                                                    ("watering_can_plant", "watering_can")])
def test_turns_the_search_makes_have_no_uncageable_stretch(ctxs, monkeypatch, scene_name,
                                                           object_name) -> None:
    """The stretch check never refuses a turn the search makes: with the check off, every
    rotation found has a clear way by the check."""
    from pregrasp_planner.planners.rotation.cageable import uncageable_stretch

    monkeypatch.setattr(rotation_planner, "uncageable_stretch", lambda *args: None)
    ctx = ctxs[scene_name]
    found = 0
    for deg_i, deg_t in ((0.0, 160.0), (60.0, 160.0), (300.0, 330.0), (0.0, -30.0),
                         (200.0, 100.0)):
        try:
            result = plan_caging_rotation(ctx, object_name, math.radians(deg_i),
                                          math.radians(deg_t))
        except PlanningError:
            continue
        found += 1
        steps = _caging_steps(ctx, object_name, result.hand_preshape)
        assert uncageable_stretch(steps, result.object_thetas[0], result.object_thetas[-1],
                                  ctx.wam.q_home, lambda: None) is None
    assert found >= 2


def test_warm_up_builds_the_sweeps_once_and_changes_no_rotation() -> None:
    """warm_rotation makes the caging sets and the coarse hand-sweep shapes a rotation asks
    for (a second call builds none); a rotation on the warmed context equals one on a cold
    context."""
    from pregrasp_planner.planners.rotation.planner import warm_rotation

    cold, warm = (PlanningContext.from_scene("skillet_counter") for _ in range(2))
    assert warm_rotation(warm, "skillet") > 0
    assert warm_rotation(warm, "skillet") == 0
    with pytest.raises(PlanningError) as err:
        warm_rotation(warm, "teapot")
    assert err.value.code == ErrorCode.UNKNOWN_OBJECT and "skillet" in err.value.reason
    theta_i = cold.scene.objects["skillet"].theta_initial_rad
    a, b = (plan_caging_rotation(ctx, "skillet", theta_i, theta_i + math.radians(60.0), seed=2)
            for ctx in (cold, warm))
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(a.object_thetas, b.object_thetas)
