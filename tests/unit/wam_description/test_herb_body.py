"""HERB's body and resting left arm (wam_description.models.herb_body) against
shared/reference/herb.md.

Expected numbers are typed in from herb.md (§2 primitives in /herb_base, §3 the left arm's
computed relaxed_home positions), not read from the module, so a typo in either place fails.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import coal
import fcl
import numpy as np
import pinocchio as pin
import pytest

from wam_description.models import (BODY_COLLISION_PRIMITIVES, BODY_LINK, LEFT_ARM_LINK,
                                    CollisionPrimitive, build_urdf, load_wam)
from wam_description.models import wam_parameters as wp
from wam_description.models.collision_geometry import LINK_COLLISION_PRIMITIVES, transform
from wam_description.models.herb_body import (HERB_LEFT_MOUNT_XYZ_M, LEFT_ARM_Q_RAD,
                                              arm_link_poses)
from wam_description.scene import available_scenes, load_scene

# herb.md §1 row 2 and §3: the left mount and relaxed_home's computed positions in /herb_base.
LEFT_MOUNT = (-0.266700, 0.332276, 0.694588)
RELAXED_HOME_LEFT = (0.64, -1.76, 0.26, 1.96, 1.16, 0.87, 1.43)
ELBOW = np.array([0.019, 0.511, 0.468])
WRIST = np.array([0.312, 0.439, 0.437])
HAND_BASE = np.array([0.339, 0.373, 0.429])
APPROACH = np.array([0.38, -0.92, -0.11])
RAISE = 0.007  # herb.md §2: HERB 2.5's torso top and mast ~7 mm higher; wheels lifted as much


def _prim(name: str) -> CollisionPrimitive:
    return next(p for p in BODY_COLLISION_PRIMITIVES if p.name == name)


def _aabb(p: CollisionPrimitive) -> tuple[np.ndarray, np.ndarray]:
    """Exact axis-aligned bounds [m] in the link frame (= herb_base) of a box or cylinder."""
    R, c = p.T_link_shape[:3, :3], p.T_link_shape[:3, 3]
    if p.kind == "box":
        half = np.abs(R) @ (0.5 * np.asarray(p.dims))
    elif p.kind in ("cylinder", "capsule"):
        r, length = p.dims
        a = R[:, 2]
        half = np.abs(a) * 0.5 * length + r * np.sqrt(np.clip(1.0 - a**2, 0.0, 1.0))
        if p.kind == "capsule":
            half = np.abs(a) * 0.5 * length + r
    else:
        half = np.full(3, p.dims[0])
    return c - half, c + half


# ---- §2 primitives -------------------------------------------------------------------------


def test_chassis_torso_and_mast_extents_are_herb_md_section_2() -> None:
    lo, hi = _aabb(_prim("herb_body_segway_base"))  # box A
    np.testing.assert_allclose(lo, (-0.3924, -0.2512, 0.0542), atol=2e-4)
    np.testing.assert_allclose(hi, (0.2500, 0.2512, 0.5633), atol=2e-4)
    lo, hi = _aabb(_prim("herb_body_torso"))  # box B, top raised for HERB 2.5
    np.testing.assert_allclose(lo, (-0.3924, -0.3346, 0.5609), atol=2e-4)
    np.testing.assert_allclose(hi, (-0.0732, 0.3346, 1.0497 + RAISE), atol=2e-4)
    mast = _prim("herb_body_head_mast")  # r 0.0186 and L 0.0911 in the JSON: half values
    assert mast.kind == "cylinder" and mast.dims == pytest.approx((0.0372, 0.18222), abs=1e-5)
    lo, hi = _aabb(mast)
    np.testing.assert_allclose((lo[2], hi[2]), (1.0456 + RAISE, 1.2278 + RAISE), atol=2e-4)
    np.testing.assert_allclose(mast.T_link_shape[:3, 2], (0.0, 0.0, 1.0), atol=1e-12)


@pytest.mark.parametrize("side, y_range", [("left", (0.2306, 0.3260)),
                                           ("right", (-0.3260, -0.2306))])
def test_wheels_are_full_size_with_their_axis_along_y(side: str,
                                                      y_range: tuple[float, float]) -> None:
    """The JSON's wheel is r 0.11914, L 0.04771 along local +y (half values, OpenRAVE axis):
    in /herb_base it is r 0.238, 0.0954 wide along y, lifted off the floor."""
    wheel = _prim(f"herb_body_wheel_{side}")
    assert wheel.kind == "cylinder"
    assert wheel.dims == pytest.approx((0.23828, 0.09542), abs=1e-5)
    assert abs(wheel.T_link_shape[1, 2]) == pytest.approx(1.0, abs=1e-12)  # axis +-y
    lo, hi = _aabb(wheel)
    assert hi[1] - lo[1] == pytest.approx(0.0954, abs=1e-4)
    assert hi[0] - lo[0] == pytest.approx(2 * 0.2383, abs=2e-4)  # diameter along x and z
    assert hi[2] - lo[2] == pytest.approx(2 * 0.2383, abs=2e-4)
    np.testing.assert_allclose((lo[1], hi[1]), y_range, atol=2e-4)
    # herb.md: the fitted wheel reaches 6.7 mm below the floor; lifted 7 mm it just clears it.
    assert 0.0 < lo[2] < 1e-3


def test_head_boxes_are_herb_md_section_2() -> None:
    pan = _prim("herb_body_head_pan")  # /head/wam1, mesh box (preferred)
    lo, hi = _aabb(pan)
    np.testing.assert_allclose((lo[2], hi[2]), (1.2333, 1.3172), atol=2e-4)
    head = _prim("herb_body_head")  # /head/wam2, 2014 mesh box, tilted 0.3 rad down
    assert head.dims == pytest.approx((0.2559, 0.2141, 0.2691))
    # herb.md: R = Ry(0.3) Rx(pi/2); local +z = -y_base, local +x pitched down by 0.3 rad.
    np.testing.assert_allclose(head.T_link_shape[:3, :3], [[0.9553, 0.2955, 0.0],
                                                           [0.0, 0.0, -1.0],
                                                           [-0.2955, 0.9553, 0.0]], atol=1e-4)
    # herb.md's base AABB is the mesh's, (-0.290, -0.141, 1.231)..(-0.048, 0.128, 1.469): the
    # tilted box around the mesh covers it, along y (its local z) exactly.
    lo, hi = _aabb(head)
    assert np.all(lo <= np.array([-0.290, -0.141, 1.231]) + 1e-3)
    assert np.all(hi >= np.array([-0.048, 0.128, 1.469]) - 1e-3)
    np.testing.assert_allclose((lo[1], hi[1]), (-0.141, 0.128), atol=1e-3)


def test_nothing_of_the_body_is_below_the_floor() -> None:
    assert min(_aabb(p)[0][2] for p in BODY_COLLISION_PRIMITIVES) >= 0.0


# ---- §3 the left arm -----------------------------------------------------------------------


def test_left_arm_is_relaxed_home_from_the_left_mount() -> None:
    assert HERB_LEFT_MOUNT_XYZ_M == LEFT_MOUNT
    assert LEFT_ARM_Q_RAD == RELAXED_HOME_LEFT  # HERB's angles are ours (module docstring)
    assert all(lo <= q <= hi for q, lo, hi in zip(LEFT_ARM_Q_RAD, wp.Q_LOWER_RAD,
                                                  wp.Q_UPPER_RAD))


def test_left_arm_shapes_are_where_herb_md_computes_the_arm() -> None:
    """Elbow (wam4 origin), wrist (wam6) and hand_base of herb.md §3, within 2 mm: the elbow
    and wrist spheres are centred on them; the hand base from the same chain."""
    np.testing.assert_allclose(_prim("left_wam_link3_elbow").T_link_shape[:3, 3], ELBOW,
                               atol=2e-3)
    np.testing.assert_allclose(_prim("left_wam_link5_wrist").T_link_shape[:3, 3], WRIST,
                               atol=2e-3)
    poses = arm_link_poses(transform(LEFT_MOUNT, wp.HERB_MOUNT_RPY_RAD), RELAXED_HOME_LEFT, {})
    np.testing.assert_allclose(poses["wam_link4"][:3, 3], ELBOW, atol=2e-3)
    np.testing.assert_allclose(poses["wam_link6"][:3, 3], WRIST, atol=2e-3)
    np.testing.assert_allclose(poses["bh_base"][:3, 3], HAND_BASE, atol=2e-3)
    np.testing.assert_allclose(poses["bh_base"][:3, 2], APPROACH, atol=1e-2)
    # The palm shape rides on that hand base (its offset in bh_base is the arm's own).
    palm = next(p for p in LINK_COLLISION_PRIMITIVES if p.name == "bh_base_palm")
    T_hand = _prim("left_bh_base_palm").T_link_shape @ np.linalg.inv(palm.T_link_shape)
    np.testing.assert_allclose(T_hand[:3, 3], HAND_BASE, atol=2e-3)


def test_arm_link_poses_is_the_urdf_chain() -> None:
    """The left arm's forward kinematics equals pinocchio's on the right arm's URDF chain."""
    w = load_wam()
    data = w.full_model.createData()
    T_mount = transform(wp.herb_mount_xyz_m(), wp.HERB_MOUNT_RPY_RAD)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(wp.Q_LOWER_RAD, wp.Q_UPPER_RAD)
        hand = dict(wp.HAND_PRESHAPES["cage"])
        poses = arm_link_poses(T_mount, tuple(q), hand)
        pin.framesForwardKinematics(w.full_model, data, w.arm_q_to_full_q(q, hand))
        for link, T in poses.items():
            np.testing.assert_allclose(
                T, data.oMf[w.full_model.getFrameId(link)].homogeneous, atol=1e-12)


def test_the_right_arm_relaxed_home_mirrors_herb_md() -> None:
    """herb.md §3: the right arm's relaxed_home elbow at (0.019, -0.504, 0.466), with HERB's
    J1 5.65 taken modulo 2 pi into our range: the J1 zero is the same."""
    q = (5.65 - 2 * math.pi, -1.76, -0.26, 1.96, -1.15, 0.87, -1.43)
    poses = arm_link_poses(transform(wp.herb_mount_xyz_m(), wp.HERB_MOUNT_RPY_RAD), q, {})
    np.testing.assert_allclose(poses["wam_link4"][:3, 3], (0.019, -0.504, 0.466), atol=2e-3)


# ---- URDF and scenes -----------------------------------------------------------------------


def test_urdf_carries_the_body_and_pinocchio_parses_it() -> None:
    urdf = build_urdf()
    root = ET.fromstring(urdf)
    links = {ln.get("name"): ln for ln in root.iter("link")}
    fixed = {j.find("child").get("link"): (j.find("parent").get("link"), j.get("type"))
             for j in root.iter("joint")}
    for link in (BODY_LINK, LEFT_ARM_LINK):
        assert fixed[link] == ("herb_base", "fixed")
    names = {c.get("name") for link in (BODY_LINK, LEFT_ARM_LINK)
             for c in links[link].findall("collision")}
    assert {p.name for p in BODY_COLLISION_PRIMITIVES} <= names
    w = load_wam()
    gm = pin.buildGeomFromUrdfString(w.full_model, w.urdf, pin.COLLISION)
    gd = pin.GeometryData(gm)
    pin.updateGeometryPlacements(w.full_model, w.full_model.createData(), gm, gd,
                                 pin.neutral(w.full_model))
    wheels = [gd.oMg[i] for i, go in enumerate(gm.geometryObjects)
              if w.full_model.frames[go.parentFrame].name == BODY_LINK
              and isinstance(go.geometry, coal.Cylinder)
              and abs(go.geometry.radius - 0.23828) < 1e-9]
    assert len(wheels) == 2
    for M in wheels:  # the parsed cylinder's axis is herb_base y, its centre 0.278 m out
        assert abs(M.rotation[1, 2]) == pytest.approx(1.0, abs=1e-9)
        assert abs(M.translation[1]) == pytest.approx(0.27832, abs=1e-5)


def _fcl_object(p: CollisionPrimitive, T_world_link: np.ndarray) -> fcl.CollisionObject:
    shape = {"box": fcl.Box, "cylinder": fcl.Cylinder, "capsule": fcl.Capsule,
             "sphere": fcl.Sphere}[p.kind](*p.dims)
    T = T_world_link @ p.T_link_shape
    return fcl.CollisionObject(shape, fcl.Transform(T[:3, :3], T[:3, 3]))


def _static_hits(scene_name: str, link: str) -> list[str]:
    """Shapes of static ``link`` ('herb_body', 'herb_left_arm' or 'wam_base') that intersect
    the furniture of a scene, as 'shape / furniture'."""
    scene = load_scene(scene_name)
    w = load_wam()
    T_base_wam_base = w.full_model.frames[w.full_model.getFrameId("wam_base")] \
        .placement.homogeneous
    shapes = [p for p in BODY_COLLISION_PRIMITIVES + LINK_COLLISION_PRIMITIVES if p.link == link]
    T_link = scene.T_world_base @ (T_base_wam_base if link == "wam_base" else np.eye(4))
    hits = []
    for p in shapes:
        robot = _fcl_object(p, T_link)
        for box in scene.furniture:
            world = fcl.CollisionObject(fcl.Box(*box.size_xyz_m),
                                        fcl.Transform(box.T_world_box[:3, :3],
                                                      box.T_world_box[:3, 3]))
            if fcl.collide(robot, world, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits.append(f"{p.name} / {box.name}")
    return hits


@pytest.mark.parametrize("scene_name", available_scenes())
@pytest.mark.parametrize("link", [BODY_LINK, "wam_base", LEFT_ARM_LINK])
def test_static_robot_clears_every_scene(scene_name: str, link: str) -> None:
    """The body, the left arm and the right wam_base never move, so nothing checks them against
    the world while planning: every scene must leave them free (the floor included)."""
    assert _static_hits(scene_name, link) == []
