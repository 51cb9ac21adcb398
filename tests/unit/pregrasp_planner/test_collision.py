"""Collision checker: home posture, furniture hits, group coverage, held objects."""
from __future__ import annotations

import dataclasses
from itertools import combinations

import fcl
import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.collision.checker import (CONTACT_MARGIN_M, HELD_CLEARANCE_M,
                                                HELD_OBJECT_VS_ARM, NEAR_FURNITURE_M,
                                                SELF_GROUPS, SELF_QUERIES, SUPPORT_CLEARANCE_M,
                                                CollisionChecker, HeldObject, make_geometry)
from wam_description.models import is_collision_allowed, load_wam
from wam_description.scene import available_scenes, load_scene
from wam_description.scene.model import Box


def _checker(scene_name: str = "kettle_counter") -> CollisionChecker:
    scene = load_scene(scene_name)
    return CollisionChecker(load_wam(scene.robot_base_pose), scene)


@pytest.mark.parametrize("scene_name", available_scenes())
def test_home_is_collision_free_in_every_scene(scene_name: str) -> None:
    checker = _checker(scene_name)
    assert checker.is_valid(checker.wam.q_home)
    assert checker.first_collision(checker.wam.q_home) is None
    assert checker.clearance(checker.wam.q_home) > 0.05


def _grasp_position(checker: CollisionChecker, q: np.ndarray) -> np.ndarray:
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    return data.oMf[checker.model.getFrameId("bh_grasp")].translation.copy()


def test_a_box_around_the_hand_is_reported() -> None:
    scene = load_scene("kettle_counter")
    wam = load_wam(scene.robot_base_pose)
    q = wam.q_home
    probe = CollisionChecker(wam, scene)
    p = _grasp_position(probe, q)
    T = np.eye(4)
    T[:3, 3] = p
    crate = Box(name="crate", size_xyz_m=np.array([0.05, 0.05, 0.05]), T_world_box=T)
    cluttered = dataclasses.replace(scene, furniture=scene.furniture + (crate,))
    checker = CollisionChecker(wam, cluttered)
    assert not checker.is_valid(q)
    a, b = checker.first_collision(q)
    assert "furniture/crate" in (a, b)
    assert any(n.startswith("robot/bh_") for n in (a, b))
    # The hand-only pre-check sees the same box from the grasp pose alone.
    data = wam.model.createData()
    pin.framesForwardKinematics(wam.model, data, q)
    assert checker.hand_collides(data.oMf[wam.model.getFrameId("bh_grasp")].homogeneous)
    assert not probe.hand_collides(data.oMf[wam.model.getFrameId("bh_grasp")].homogeneous)


def test_self_collision_is_found_for_a_folded_arm() -> None:
    checker = _checker()
    # Upper arm pointing down, elbow fully folded: the hand comes back onto the shoulder housing.
    q = np.array([0.0, -1.5, 0.0, 3.1, 0.0, 0.0, 0.0])
    assert not checker.is_valid(q)
    a, b = checker.first_collision(q)
    assert a.startswith("robot/") and b.startswith("robot/")
    assert checker.is_valid(q, check_self=False), "the folded arm touches nothing but itself"


def test_group_queries_cover_every_pair_except_documented_ones() -> None:
    """Every primitive pair that may not touch is checked by some self query, except pairs the
    joint limits keep apart; those are checked empirically here against fcl pair by pair."""
    wam = load_wam()
    prims = wam.collision_primitives
    group_of = {}
    for p in prims:
        group_of[p.name] = next((g for g, links in SELF_GROUPS.items() if p.link in links),
                                "wrist_hand")
    queried = {frozenset((a, b)) for a, others in SELF_QUERIES for b in others}
    uncovered = []
    for a, b in combinations(prims, 2):
        if is_collision_allowed(a, b):
            assert frozenset((group_of[a.name], group_of[b.name])) not in queried or \
                group_of[a.name] == group_of[b.name], f"allowed pair {a.name}/{b.name} is queried"
            continue
        if group_of[a.name] == group_of[b.name] or \
                frozenset((group_of[a.name], group_of[b.name])) not in queried:
            uncovered.append((a, b))
    assert uncovered, "expected some pairs left to the joint limits"
    import fcl
    from pregrasp_planner.collision.checker import make_geometry
    model, data = wam.model, wam.model.createData()
    rng = np.random.default_rng(7)
    for q in rng.uniform(wam.q_lower, wam.q_upper, size=(3000, 7)):
        pin.framesForwardKinematics(model, data, q)
        for a, b in uncovered:
            Ta = data.oMf[model.getFrameId(a.parent)].homogeneous @ a.T_link_shape
            Tb = data.oMf[model.getFrameId(b.parent)].homogeneous @ b.T_link_shape
            oa = fcl.CollisionObject(make_geometry(a.kind, a.dims), fcl.Transform(Ta[:3, :3], Ta[:3, 3]))
            ob = fcl.CollisionObject(make_geometry(b.kind, b.dims), fcl.Transform(Tb[:3, :3], Tb[:3, 3]))
            assert fcl.collide(oa, ob, fcl.CollisionRequest(), fcl.CollisionResult()) == 0, \
                f"unchecked pair {a.name}/{b.name} collides at q={np.round(q, 3)}"


def test_held_object_is_checked_against_the_world() -> None:
    checker = _checker()
    q = checker.wam.q_home
    p = _grasp_position(checker, q)
    table = checker.scene.box(checker.scene.objects["kettle"].support)
    # A 0.1 m cube held at the grasp point: free where it is (in front of the chest, behind
    # the table's near edge), colliding once moved into the counter.
    T_grasp_object = np.eye(4)
    cube = (("box", (0.1, 0.1, 0.1), np.eye(4)),)
    held = HeldObject("kettle", cube, T_grasp_object, support_top_z_m=table.top_z)
    assert checker.is_valid(q, held=held)
    T_into_table = np.eye(4)
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    T_world_grasp = data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous
    # Put the cube at the centre of the other furniture box ("counter") expressed in the grasp frame.
    counter = checker.scene.box("counter")
    T_into_table = np.linalg.inv(T_world_grasp) @ counter.T_world_box
    held_in_counter = HeldObject("kettle", cube, T_into_table, support_top_z_m=table.top_z)
    assert not checker.is_valid(q, held=held_in_counter)
    # sanity: home keeps the cube behind the table's near edge (the hand can no longer hang
    # below the table top: HERB's Segway base fills that space)
    assert p[0] + 0.05 < table.T_world_box[0, 3] - 0.5 * table.size_xyz_m[0]


def test_object_collides_with_other_furniture_but_not_its_support() -> None:
    checker = _checker()
    kettle = checker.scene.objects["kettle"]
    assert not checker.object_collides("kettle", kettle.T_world_object(kettle.theta_initial_rad))
    T = kettle.T_world_object(kettle.theta_initial_rad).copy()
    T[:3, 3] = checker.scene.box("counter").T_world_box[:3, 3]
    assert checker.object_collides("kettle", T)


def test_object_collides_answers_as_a_fresh_checker_while_objects_move() -> None:
    """The checker remembers object_collides' answer until an object moves: with two kettles
    moved at random (often into each other or the counter's neighbours), every answer equals
    that of a checker built for the poses of that moment (second implementation: no memory)."""
    base = load_scene("kettle_counter")
    kettle = base.objects["kettle"]
    twin = dataclasses.replace(kettle, name="twin")
    scene = dataclasses.replace(base, objects={"kettle": kettle, "twin": twin})
    wam = load_wam(scene.robot_base_pose)
    checker = CollisionChecker(wam, scene)
    rng = np.random.default_rng(4)
    poses = {name: obj.T_world_object(obj.theta_initial_rad) for name, obj in scene.objects.items()}
    answers = set()
    for _ in range(40):
        name = str(rng.choice(["kettle", "twin"]))
        if rng.uniform() < 0.7:  # else ask again at the same poses
            T = scene.objects[name].T_world_object(rng.uniform(-np.pi, np.pi)).copy()
            T[:2, 3] += rng.uniform(-0.25, 0.25, 2)
            poses[name] = T
        fresh = CollisionChecker(wam, scene)
        for other, T_other in poses.items():
            fresh.set_object_pose(other, T_other)
        for ignore_support in (True, False):
            got = checker.object_collides(name, poses[name], ignore_support)
            assert got == fresh.object_collides(name, poses[name], ignore_support)
            answers.add(got)
    assert answers == {True, False}  # both kinds of answer were exercised


def test_a_held_object_moved_in_the_hand_answers_as_a_freshly_built_geometry() -> None:
    """The checker moves a held object to a new place in the hand instead of rebuilding its
    geometry. Second implementation: a checker built for each query (geometry made with that
    pose). Kettle grasps at its resting pose and wrist turns away from them, the kettle resting
    and carried, with the near-obstacle query after each; both answers occur."""
    from pregrasp_planner.collision.held import held_object
    from pregrasp_planner.context import PlanningContext

    ctx = PlanningContext.from_scene("kettle_counter")
    kettle = ctx.scene.objects["kettle"]
    T_wo = kettle.T_world_object(kettle.theta_initial_rad)
    grasps = [q for T in kettle.grasp_regions_world(kettle.theta_initial_rad)[0].sample(
        np.random.default_rng(2), 12) for q in ctx.ik.solve(T, free_step_rad=0.4)[:2]]
    assert len(grasps) >= 6
    checker = CollisionChecker(ctx.wam, ctx.scene, "closed")
    rng = np.random.default_rng(3)
    seen = set()
    for q_grasp in grasps:
        held = held_object(ctx.wam, ctx.scene, kettle, q_grasp, T_wo)
        for q in (q_grasp, q_grasp + rng.normal(0.0, 0.15, 7)):
            for carried in (False, True):
                fresh = CollisionChecker(ctx.wam, ctx.scene, "closed")
                got = checker.is_valid(q, held=held, carried=carried)
                assert got == fresh.is_valid(q, held=held, carried=carried)
                assert checker.near_obstacle() == fresh.near_obstacle()
                seen.add(got)
    assert seen == {True, False}


def test_held_object_may_rest_on_its_support_but_not_dip_into_it() -> None:
    checker = _checker()
    q = checker.wam.q_home
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    T_world_grasp = data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous
    support = checker.scene.box(checker.scene.objects["kettle"].support)
    cube = (("box", (0.1, 0.1, 0.1), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])).homogeneous),)

    def held_at(T_world_object: np.ndarray) -> HeldObject:
        return HeldObject("kettle", cube, np.linalg.inv(T_world_grasp) @ T_world_object,
                          support_top_z_m=support.top_z)

    resting = np.eye(4)
    resting[:3, 3] = [support.T_world_box[0, 3], support.T_world_box[1, 3], support.top_z]
    assert checker.is_valid(q, held=held_at(resting))
    tilted = resting.copy()
    tilted[:3, :3] = pin.utils.rpyToMatrix(0.35, 0.0, 0.0)  # 20 deg: an edge sinks ~1.7 cm
    assert not checker.is_valid(q, held=held_at(tilted))
    lifted = tilted.copy()
    lifted[2, 3] += 0.05
    assert checker.is_valid(q, held=held_at(lifted))


def test_a_carried_object_keeps_the_held_clearance_from_every_surface() -> None:
    """A 0.1 m cube held over the middle of a furniture top, its base placed analytically:
    carried (after the lift), 4 mm above the top is a collision and 6 mm is free, over its own
    support and over other furniture alike, for coal and python-fcl; resting (the lift rule),
    4 mm over its support is free. near_obstacle flags the carried cube within the clearance +
    NEAR_FURNITURE_M (7 mm) and not beyond it (9 mm)."""
    assert HELD_CLEARANCE_M == 0.005
    checker = CollisionChecker(load_wam(load_scene("kettle_counter").robot_base_pose),
                               load_scene("kettle_counter"), "closed")
    q = checker.wam.q_home
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    T_world_grasp = data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous
    support = checker.scene.objects["kettle"].support
    cube = (("box", (0.1, 0.1, 0.1), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])).homogeneous),)

    def held_over(box: Box, gap_m: float) -> HeldObject:
        T = np.eye(4)
        T[:3, 3] = [box.T_world_box[0, 3], box.T_world_box[1, 3], box.top_z + gap_m]
        return HeldObject("kettle", cube, np.linalg.inv(T_world_grasp) @ T,
                          support_top_z_m=checker.scene.box(support).top_z)

    for name in (support, "counter"):
        box = checker.scene.box(name)
        for gap, free in ((0.004, False), (0.006, True)):
            held = held_over(box, gap)
            assert checker.is_valid(q, held=held, carried=True) == free, (name, gap)
            assert checker.is_valid_fcl(q, held=held, carried=True) == free, (name, gap)
            assert (checker.first_collision(q, held=held, carried=True) is None) == free
            assert checker.fcl.held_clearance(q, held) == pytest.approx(gap, abs=1e-6)
        assert checker.is_valid(q, held=held_over(box, 0.0069), carried=True)
        assert checker.near_obstacle(), name
        assert checker.is_valid(q, held=held_over(box, 0.0091), carried=True)
        assert not checker.near_obstacle(), name
    resting = held_over(checker.scene.box(support), 0.004)
    assert checker.is_valid(q, held=resting) and checker.is_valid_fcl(q, held=resting)
    assert checker.is_valid(q, held=held_over(checker.scene.box(support), 0.0))
    assert not checker.is_valid(q, held=held_over(checker.scene.box(support), 0.0), carried=True)
    assert HELD_CLEARANCE_M + NEAR_FURNITURE_M < 0.0091


def _reference_is_valid(checker: CollisionChecker, q: np.ndarray,
                        held: HeldObject | None = None, carried: bool = False) -> bool:
    """The same question answered without culling: every shape placed and fcl's broadphase
    managers for the arm (what first_collision uses); the held object by brute force over
    every pair (resting: its support lowered by SUPPORT_CLEARANCE_M; carried: every world
    shape at least HELD_CLEARANCE_M away by fcl's signed distance; the arm groups away from the
    hand)."""
    if checker.first_collision(q, ignore_objects=(held.name,) if held else ()) is not None:
        return False  # (a held object's scene copy is not in the world)
    if held is None:
        return True
    checker.fcl._place_arm(q)  # all arm shapes placed, FK in checker.fcl.data
    T_world_grasp = checker.fcl.data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous
    T_wo = T_world_grasp @ held.T_grasp_object
    held_objs = [fcl.CollisionObject(make_geometry(k, d), fcl.Transform(
        (T_wo @ T)[:3, :3], (T_wo @ T)[:3, 3])) for k, d, T in held.primitives]
    others = []
    for box in checker.scene.furniture:
        T = np.array(box.T_world_box)
        if box.name == checker.scene.objects[held.name].support and not carried:
            T[2, 3] -= SUPPORT_CLEARANCE_M
        others.append(fcl.CollisionObject(fcl.Box(*box.size_xyz_m), fcl.Transform(T[:3, :3],
                                                                                  T[:3, 3])))
    others += [o for name, shapes in checker.fcl._world_objects.items() if name != held.name
               for o, _ in shapes]
    arm = [o for g in HELD_OBJECT_VS_ARM for o in checker.fcl._groups[g].objects]
    if carried:
        signed = fcl.DistanceRequest(enable_signed_distance=True)
        if any(fcl.distance(a, b, signed, fcl.DistanceResult()) < HELD_CLEARANCE_M
               for a in held_objs for b in others):
            return False
        others = []
    return not any(fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
                   for a in held_objs for b in others + arm)


def _edge_of_contact(checker: CollisionChecker, rng: np.random.Generator,
                     n: int = 400) -> list[np.ndarray]:
    """Random configurations, plus pairs bisected toward contact (12 steps) between a free
    and a colliding one: where a check's details matter."""
    wam = checker.wam
    Q = list(rng.uniform(wam.q_lower, wam.q_upper, (n, 7)))
    free = [q for q in Q if _reference_is_valid(checker, q)]
    hit = [q for q in Q if not _reference_is_valid(checker, q)]
    assert len(free) > 20 and len(hit) > 20
    for a, b in zip(free[:40], hit[:40]):
        for _ in range(12):
            m = 0.5 * (a + b)
            a, b = (m, b) if _reference_is_valid(checker, m) else (a, m)
        Q += [a, b]
    return Q


def _held_test_object(checker: CollisionChecker) -> HeldObject:
    """The scene's object's own shapes, held 0.1 m out from the palm."""
    obj = next(iter(checker.scene.objects.values()))
    return HeldObject(obj.name, tuple((p.kind, tuple(p.dims), p.T_object_prim)
                                      for p in obj.geometry),
                      np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.1], [0, 0, 0, 1.0]]),
                      support_top_z_m=checker.scene.box(obj.support).top_z)


def _query_kinds(held: HeldObject) -> list[dict]:
    name = held.name
    return [{}, dict(hand_may_touch=(name,)), dict(ignore_objects=(name,)),
            dict(check_self=False), dict(held=held), dict(held=held, carried=True)]


@pytest.mark.parametrize("scene_name", available_scenes())
def test_the_cpp_check_agrees_with_python_fcl(scene_name: str, monkeypatch) -> None:
    """Without its contact margin, is_valid (pinocchio + coal broadphase) gives python-fcl's
    verdict for every query kind: plain, an object only the hand may touch, an ignored
    object, no self-collision, and an object in the hand, resting or carried (also against a
    brute-force pairwise check)."""
    import pregrasp_planner.collision.checker as collision

    monkeypatch.setattr(collision, "CONTACT_MARGIN_M", 0.0)
    checker = _checker(scene_name)
    Q = _edge_of_contact(checker, np.random.default_rng(7))
    held = _held_test_object(checker)
    for kwargs in _query_kinds(held):
        disagree = [q for q in Q if checker.is_valid(q, **kwargs)
                    != checker.is_valid_fcl(q, **kwargs)]
        assert disagree == [], kwargs
    assert [q for q in Q if checker.is_valid(q, held=held)
            != _reference_is_valid(checker, q, held)] == []
    assert [q for q in Q if checker.is_valid(q, held=held, carried=True)
            != _reference_is_valid(checker, q, held, carried=True)] == []


@pytest.mark.parametrize("scene_name", available_scenes())
def test_the_contact_margin_only_errs_on_the_safe_side(scene_name: str) -> None:
    """With CONTACT_MARGIN_M, a configuration python-fcl finds colliding is colliding here
    too; the verdicts differ only near the margin from the world (arm-world queries, checked
    against fcl's distance) or from the arm and held object."""
    checker = _checker(scene_name)
    Q = _edge_of_contact(checker, np.random.default_rng(11))
    held = _held_test_object(checker)
    for kwargs in _query_kinds(held):
        ours = [checker.is_valid(q, **kwargs) for q in Q]
        fcl_ = [checker.is_valid_fcl(q, **kwargs) for q in Q]
        assert not any(a and not b for a, b in zip(ours, fcl_)), kwargs  # never less safe
        if kwargs.get("check_self") is False:  # arm vs world only: fcl's distance decides
            for q, a, b in zip(Q, ours, fcl_):
                if a != b:  # (coal's margin test and fcl's distance differ by ~0.05 mm)
                    assert checker.clearance(q) < 2.0 * CONTACT_MARGIN_M
    # A configuration 0.05 mm from the world (bisected along a line out of contact): free
    # for fcl, inside the margin here.
    rng = np.random.default_rng(5)
    q_hit = next(q for q in rng.uniform(checker.wam.q_lower, checker.wam.q_upper, (2000, 7))
                 if checker.clearance(q) <= 0.0)
    lo, hi = 0.0, 1.0  # clearance(line(lo)) <= target < clearance(line(hi)) (home is clear)
    line = lambda t: q_hit + t * (checker.wam.q_home - q_hit)  # noqa: E731
    target = 0.5 * CONTACT_MARGIN_M
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if checker.clearance(line(mid)) <= target else (lo, mid)
    q = line(hi)
    assert 0.0 < checker.clearance(q) < CONTACT_MARGIN_M
    assert checker.is_valid_fcl(q, check_self=False)
    assert not checker.is_valid(q, check_self=False)


@pytest.mark.parametrize("scene_name", available_scenes())
def test_a_turn_proven_clear_collides_at_no_yaw(scene_name: str) -> None:
    """object_turn_clear (a swept bounding cylinder) holds in every scene, and the exact
    per-yaw check (python-fcl) agrees: the object hits nothing at any of 360 yaws."""
    checker = _checker(scene_name)
    obj = checker.scene.objects[checker.scene.default_task.object]
    assert checker.object_turn_clear(obj.name)
    assert not any(checker.object_collides(obj.name, obj.T_world_object(th))
                   for th in np.radians(np.arange(0.0, 360.0, 1.0)))


def test_a_box_in_the_turns_way_makes_it_unproven() -> None:
    """A crate beside the kettle, clear of it as presented but within reach of its turn:
    the turn is not proven clear, and the per-yaw check finds the yaws that hit it; the same
    crate 0.5 m from the pivot (the kettle reaches 0.18 m) keeps the proof."""
    base = load_scene("kettle_counter")
    kettle = base.objects["kettle"]
    wam = load_wam(base.robot_base_pose)
    T_presented = kettle.T_world_object(kettle.theta_initial_rad)
    away = T_presented[:3, :3] @ np.array([-1.0, 0.0, 0.0])  # from the pivot, away from the handle
    yaws = np.radians(np.arange(0.0, 360.0, 1.0))

    def with_crate(distance_m: float) -> CollisionChecker:
        T = np.eye(4)
        T[:3, 3] = np.r_[kettle.pivot_xy_world, kettle.pivot_z_world + 0.1] + distance_m * away
        crate = Box(name="crate", size_xyz_m=np.full(3, 0.04), T_world_box=T)
        return CollisionChecker(wam, dataclasses.replace(base, furniture=base.furniture + (crate,)))

    # The nearest crate (1 cm steps) that the kettle as presented does not touch.
    near = next(chk for chk in map(with_crate, np.arange(0.0, 0.5, 0.01))
                if not chk.object_collides("kettle", T_presented))
    assert not near.object_turn_clear("kettle")
    assert sum(near.object_collides("kettle", kettle.T_world_object(th)) for th in yaws) > 0
    far = with_crate(0.5)
    assert far.object_turn_clear("kettle")
    assert not any(far.object_collides("kettle", kettle.T_world_object(th)) for th in yaws)


def test_arm_checks_answer_as_a_fresh_checker_while_objects_move_lazily() -> None:
    """Object moves reach the C++ geometries and the fcl world only when they are next asked
    (CollisionChecker._placed, .fcl). Second implementation: a checker built at the poses of
    that moment. Two kettles moved at random (most moves not followed by any query of some
    geometry), hand preshapes switched in between so that geometries built earlier are asked
    again, arm configurations among grasps of the kettle (where it matters where it is):
    is_valid, near_obstacle and first_collision agree, and both answers occur."""
    from pregrasp_planner.context import PlanningContext

    ctx = PlanningContext.from_scene("kettle_counter")
    kettle = ctx.scene.objects["kettle"]
    twin = dataclasses.replace(kettle, name="twin")
    scene = dataclasses.replace(ctx.scene, objects={"kettle": kettle, "twin": twin})
    grasps = [q for T in kettle.grasp_regions_world(kettle.theta_initial_rad)[0].sample(
        np.random.default_rng(5), 10) for q in ctx.ik.solve(T, free_step_rad=0.4)[:2]]
    assert len(grasps) >= 6
    checker = CollisionChecker(ctx.wam, scene, "open")
    checker.set_hand_preshape("closed")  # a second geometry set, built before the moves
    rng = np.random.default_rng(6)
    poses = {name: obj.T_world_object(obj.theta_initial_rad) for name, obj in scene.objects.items()}
    answers = set()
    for step in range(60):
        name = str(rng.choice(["kettle", "twin"]))
        T = scene.objects[name].T_world_object(rng.uniform(-np.pi, np.pi)).copy()
        T[:2, 3] += rng.uniform(-0.05, 0.05, 2)
        poses[name] = T
        checker.set_object_pose(name, T)
        if step % 3:  # moved again before anything is asked
            continue
        preshape = str(rng.choice(["open", "closed"]))
        if checker.hand_preshape != preshape:
            checker.set_hand_preshape(preshape)
        fresh = CollisionChecker(ctx.wam, scene, preshape)
        for other, T_other in poses.items():
            fresh.set_object_pose(other, T_other)
        q = grasps[int(rng.integers(len(grasps)))]
        got = checker.is_valid(q)
        assert got == fresh.is_valid(q)
        assert checker.near_obstacle() == fresh.near_obstacle()
        assert (checker.first_collision(q) is None) == (fresh.first_collision(q) is None)
        answers.add(got)
    assert answers == {True, False}
