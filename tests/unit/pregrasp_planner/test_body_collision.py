"""HERB's body (chassis, wheels, torso, head, resting left arm) in the collision checks.

Both planner backends (C++ pinocchio/coal and python-fcl) and the referee's collision world
(built from the URDF text alone) must block an arm that reaches through the body and pass one
beside it; a held object must not pass through the body either. The shoulder group is not
checked against the body (collision/model.py); the sweeps here are the evidence.
"""
from __future__ import annotations

import fcl
import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.collision.checker import (SELF_QUERIES, CollisionChecker, HeldObject,
                                                make_geometry)
from pregrasp_referee.collision_world import CollisionWorld, collision_free_at
from wam_description.models import (BODY_COLLISION_PRIMITIVES, CollisionPrimitive,
                                    LINK_COLLISION_PRIMITIVES, is_collision_allowed, load_wam)
from wam_description.scene import load_scene

SCENE = "kettle_counter"

# (what, q that reaches into the body, q beside it, body shapes hit). Found by sampling: every
# colliding pair of the first is arm vs those shapes (nothing in the world, nothing of the arm).
CASES = [
    # The hand reaches back across the body into the torso's rear left (grasp point at
    # (-0.38, 0.32, 1.05)); J1 0.12 rad further and it passes beside it (~1 cm clear).
    ("hand_through_torso", [-0.83, 1.61, -0.33, 1.64, -0.85, 0.66, -1.67],
     [-0.71, 1.61, -0.33, 1.64, -0.85, 0.66, -1.67], ("herb_body_torso",)),
    # A reach to the floor in front of the robot (grasp point 0.18 m up, 0.76 m ahead) drives
    # the upper arm through the Segway base; J2 0.15 rad higher it clears it by ~3 cm.
    ("upper_arm_through_segway_base", [-0.12, -1.03, -0.73, 0.27, 0.89, 0.65, -0.78],
     [-0.12, -0.88, -0.73, 0.27, 0.89, 0.65, -0.78], ("herb_body_segway_base",)),
    # The home posture used before the body existed: the hand 0.37 m up inside the Segway base,
    # the elbow in the right wheel.
    ("old_home_inside_segway_base", [-0.19, -1.70, -1.24, 2.20, -0.19, -0.80, -0.20],
     None, ("herb_body_segway_base", "herb_body_wheel_right")),
]


@pytest.fixture(scope="module")
def checker() -> CollisionChecker:
    scene = load_scene(SCENE)
    return CollisionChecker(load_wam(scene.robot_base_pose), scene)


@pytest.fixture(scope="module")
def referee(checker: CollisionChecker) -> CollisionWorld:
    return CollisionWorld(checker.wam, checker.scene, "open")


@pytest.mark.parametrize("what, q_hit, q_free, shapes", CASES, ids=[c[0] for c in CASES])
def test_reaching_through_the_body_is_invalid_and_beside_it_valid(
        checker: CollisionChecker, referee: CollisionWorld, what: str, q_hit: list[float],
        q_free: list[float] | None, shapes: tuple[str, ...]) -> None:
    body = {f"robot/{s}" for s in shapes}
    q_hit_a = np.array(q_hit)
    assert not checker.is_valid(q_hit_a)
    assert not checker.is_valid_fcl(q_hit_a)
    # Only the body blocks it: the world and the arm itself let it through.
    assert checker.is_valid(q_hit_a, check_self=False)
    assert checker.clearance(q_hit_a) > 0.0
    assert body & set(checker.first_collision(q_hit_a))
    assert not collision_free_at(referee, q_hit_a)
    pairs = referee.colliding_pairs()
    assert pairs and all(body & set(pair) for pair in pairs), pairs
    assert body <= {n for pair in pairs for n in pair}
    if q_free is not None:
        q_free_a = np.array(q_free)
        assert checker.is_valid(q_free_a) and checker.is_valid_fcl(q_free_a)
        assert collision_free_at(referee, q_free_a)


def _T_world_grasp(checker: CollisionChecker, q: np.ndarray) -> np.ndarray:
    data = checker.model.createData()
    pin.framesForwardKinematics(checker.model, data, q)
    return data.oMf[checker.model.getFrameId("bh_grasp")].homogeneous


def test_a_held_object_may_not_pass_through_the_body(checker: CollisionChecker) -> None:
    """The kettle held at home, moved (in the grasp frame) into the torso: invalid for both
    backends and the referee; a cube held at the grasp point is free."""
    q = checker.wam.q_home
    kettle = checker.scene.objects["kettle"]
    prims = tuple((p.kind, tuple(p.dims), p.T_object_prim) for p in kettle.geometry)
    torso = next(p for p in BODY_COLLISION_PRIMITIVES if p.name == "herb_body_torso")
    T_world_torso = checker.scene.T_world_base @ torso.T_link_shape
    T_grasp_object = np.linalg.inv(_T_world_grasp(checker, q)) @ T_world_torso
    support = checker.scene.box(kettle.support).top_z
    inside = HeldObject("kettle", prims, T_grasp_object, support)
    assert not checker.is_valid(q, held=inside)
    assert not checker.is_valid_fcl(q, held=inside)
    world = CollisionWorld(checker.wam, checker.scene, "open", "kettle", moving_object=True)
    world.place(q, T_grasp_object=T_grasp_object)
    assert any("robot/herb_body_torso" in pair and any(n.startswith("kettle/") for n in pair)
               for pair in world.colliding_pairs())
    # A 0.1 m cube held at the grasp point at home: free.
    cube = HeldObject("kettle", (("box", (0.1, 0.1, 0.1), np.eye(4)),), np.eye(4), support)
    assert checker.is_valid(q, held=cube) and checker.is_valid_fcl(q, held=cube)


def test_the_body_is_queried_against_the_moving_arm_only() -> None:
    """Planner: the body against the upper arm, the forearm and wrist-and-hand; never the
    world. Referee: every moving robot shape that is not allowed to touch it, against every
    body shape, and no body shape against furniture."""
    queried = {(a, b) for a, others in SELF_QUERIES for b in others}
    assert {("upper_arm", "body"), ("forearm", "body"), ("wrist_hand", "body")} <= queried
    assert not any("body" == a for a, _ in SELF_QUERIES)
    scene = load_scene(SCENE)
    wam = load_wam(scene.robot_base_pose)
    world = CollisionWorld(wam, scene, "open")
    body = {g for g in world.robot_ids if world.link_of[g] in ("herb_body", "herb_left_arm")}
    assert len(body) >= len(BODY_COLLISION_PRIMITIVES)  # capsules arrive as 3 shapes
    assert body <= world.static_ids
    pairs = set(world.pairs)
    moving = [g for g in world.robot_ids if g not in world.static_ids]
    for b in body:
        for r in moving:
            expected = world.link_of[r] != "wam_link1"  # allowed: see collision_geometry
            assert ((min(b, r), max(b, r)) in pairs) == expected, (world.names[b],
                                                                   world.names[r])
        assert not any(world.names[o].startswith("furniture/") for p in pairs if b in p
                       for o in p)


def _fcl(p: CollisionPrimitive, T_world_link: np.ndarray) -> fcl.CollisionObject:
    T = T_world_link @ p.T_link_shape
    return fcl.CollisionObject(make_geometry(p.kind, p.dims), fcl.Transform(T[:3, :3], T[:3, 3]))


def _distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    return fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult())


def test_the_shoulder_needs_no_body_check() -> None:
    """The shoulder group (links 1 and 2, which move with J1 and J2 only) is not checked against
    the body. Over a J1 x J2 grid: the J1 housing always reaches into the torso (an allowed
    pair: it sits on the torso) and stays >= 4 cm from every other body shape except the left
    mount's and J1 housing's boxes (allowed too: their square corners meet between the
    shoulders); the J2 housing stays >= 4 mm from every body shape."""
    wam = load_wam()
    model, data = wam.model, wam.model.createData()
    body = [(p, _fcl(p, np.eye(4))) for p in BODY_COLLISION_PRIMITIVES]
    link1 = [p for p in LINK_COLLISION_PRIMITIVES if p.link == "wam_link1"]
    link2 = [p for p in LINK_COLLISION_PRIMITIVES if p.link == "wam_link2"]
    corners = {"herb_body_torso", "left_wam_base_housing", "left_wam_link1_shoulder"}
    for q1 in np.linspace(wam.q_lower[0], wam.q_upper[0], 53):
        for q2 in np.linspace(wam.q_lower[1], wam.q_upper[1], 21):
            q = np.zeros(7)
            q[:2] = q1, q2
            pin.framesForwardKinematics(model, data, q)
            for p in link1 + link2:
                o = _fcl(p, data.oMf[model.getFrameId(p.parent)].homogeneous)
                for b, ob in body:
                    assert is_collision_allowed(p, b) == (p.link == "wam_link1")
                    d = _distance(o, ob)
                    if p.link == "wam_link2":
                        assert d >= 0.004, (p.name, b.name, q1, q2)
                    elif b.name == "herb_body_torso":
                        assert d < 0.0, (q1, "the J1 housing sits in the torso")
                    elif b.name not in corners:
                        assert d >= 0.04, (p.name, b.name, q1)


def test_skimming_the_body_asks_the_path_check_to_look_closer(checker: CollisionChecker) -> None:
    """near_obstacle (where dense path checks refine) sees HERB's body as it sees furniture:
    bisected to the edge of the torso the hand is free but near; 1 cm off it is not near.
    The same while holding an object."""
    _, q_hit, q_free, _ = CASES[0]
    a, b = np.array(q_free), np.array(q_hit)  # free, colliding
    for _ in range(30):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if checker.is_valid(mid) else (a, mid)
    skim = a
    cube = HeldObject("kettle", (("box", (0.02, 0.02, 0.02), np.eye(4)),), np.eye(4),
                      checker.scene.box("table_top").top_z)
    for held in (None, cube):
        assert checker.is_valid(np.array(q_free), held=held)
        assert not checker.near_obstacle()
        assert checker.is_valid(skim, held=held)
        assert checker.near_obstacle()
