"""Scene files, loader validation and TSR arithmetic (wam_description.scene)."""
from __future__ import annotations

import copy
import dataclasses
import math
import pickle
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml

from wam_description.scene import (MAX_SCENE_BYTES, SCENES_DIR, SceneError, TaskSpaceRegion,
                                   available_scenes, default_scene_name, geometry as geo,
                                   load_scene)

# HERB's right shoulder (J1/J2 intersection) in herb_base, reference/wam.md section 6.
SHOULDER_IN_BASE = np.array([0.079, -0.189, 0.915, 1.0])
FOUR_SCENES = ("kettle_counter", "skillet_cabinet", "skillet_counter", "watering_can_plant")
SHRINK = 1e-3   # contact at the support surface is not a collision


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def _primitive_points(kind: str, dims: tuple[float, ...], n: int = 9) -> np.ndarray:
    """Points on the surface of a primitive in its own frame (for checking extents)."""
    u = np.linspace(0.0, 1.0, n)
    ang = np.linspace(0.0, 2 * math.pi, 4 * n, endpoint=False)
    if kind == "box":
        g = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3) - 0.5
        return g * np.asarray(dims)
    if kind == "sphere":
        el = np.linspace(-math.pi / 2, math.pi / 2, n)
        a, e = np.meshgrid(ang, el)
        return dims[0] * np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)],
                                  -1).reshape(-1, 3)
    r, length = dims
    a, z = np.meshgrid(ang, (u - 0.5) * length)
    pts = [np.stack([r * np.cos(a), r * np.sin(a), z], -1).reshape(-1, 3)]
    if kind == "capsule":
        for sign in (-1.0, 1.0):
            pts.append(_primitive_points("sphere", (r,), n) + [0, 0, sign * length / 2])
    return np.concatenate(pts)


def _overlap(lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray, hi2: np.ndarray) -> bool:
    return bool(np.all(lo1 < hi2 - SHRINK) and np.all(lo2 < hi1 - SHRINK))


def _collisions(scene: Any, obj: Any, T_world_object: np.ndarray) -> list[str]:
    """Conservative: a primitive's world AABB overlapping a (level) furniture box's AABB."""
    hits = []
    for prim in obj.geometry:
        lo, hi = prim.aabb(T_world_object)
        for box in scene.furniture:
            if _overlap(lo, hi, *box.aabb()):
                hits.append(f"{prim.name}/{box.name}")
    return hits


def _shoulder(scene: Any) -> np.ndarray:
    return (scene.T_world_base @ SHOULDER_IN_BASE)[:3]


# --------------------------------------------------------------------------- packaged scenes

def test_packaged_scenes_and_default() -> None:
    assert available_scenes() == FOUR_SCENES
    assert default_scene_name() == "kettle_counter"
    assert load_scene().name == "kettle_counter"
    assert load_scene("default").name == "kettle_counter"
    path = SCENES_DIR / "skillet_cabinet.yaml"
    assert load_scene(path).name == "skillet_cabinet"
    assert load_scene(str(path)).source_path == path


@pytest.mark.parametrize("name", FOUR_SCENES)
def test_scene_loads_with_consistent_contents(name: str) -> None:
    scene = load_scene(name)
    assert scene.name == name and scene.source_path.name == f"{name}.yaml"
    assert scene.default_task.object in scene.objects
    assert scene.default_task.destination in scene.destinations
    assert np.allclose(scene.T_world_base[:3, :3].T @ scene.T_world_base[:3, :3], np.eye(3))
    assert scene.T_world_base[2, 3] == 0.0   # HERB stands on the floor
    for obj in scene.objects.values():
        assert obj.mass_kg > 0 and len(obj.grasp_regions) >= 1
        assert obj.handle_primitive.kind in ("cylinder", "capsule")
        expected_tol = {"skillet": 10.0}.get(obj.name, 6.0)   # paper, Sec. V-A
        assert obj.upright_tolerance_rad == pytest.approx(math.radians(expected_tol))
        assert obj.handle_axis == ("horizontal" if obj.name == "skillet" else "vertical")
        assert -math.pi <= obj.theta_initial_rad < math.pi


@pytest.mark.parametrize("name", FOUR_SCENES)
def test_objects_rest_on_their_support(name: str) -> None:
    scene = load_scene(name)
    for obj in scene.objects.values():
        support = scene.box(obj.support)
        assert support.is_level()
        assert obj.pivot_z_world == pytest.approx(support.top_z)
        assert 0.70 <= support.top_z <= 0.95   # table/counter height, below the shoulder
        for theta in np.radians(np.arange(0, 360, 30)):
            T = obj.T_world_object(theta)
            assert np.allclose(T[:3, 2], [0, 0, 1]) and T[2, 3] == pytest.approx(support.top_z)
            assert np.allclose(T[:2, 3], obj.pivot_xy_world)
            lowest = min(p.aabb(T)[0][2] for p in obj.geometry)
            assert lowest == pytest.approx(support.top_z, abs=1e-9)
        assert support.contains_xy(obj.pivot_xy_world, margin=0.1)


@pytest.mark.parametrize("name", FOUR_SCENES)
def test_objects_at_theta_initial_do_not_intersect_furniture(name: str) -> None:
    scene = load_scene(name)
    for obj in scene.objects.values():
        assert _collisions(scene, obj, obj.T_world_object_initial) == []


@pytest.mark.parametrize("name", FOUR_SCENES)
def test_destinations_have_a_free_placement(name: str) -> None:
    scene = load_scene(name)
    obj = scene.objects[scene.default_task.object]
    dest = scene.destinations[scene.default_task.destination]
    centre = dest.region.pose(dest.region.bounds.mean(axis=1) * [1, 1, 0, 1, 1, 0])
    free = [yaw for yaw in np.radians(np.arange(-180, 180, 10))
            if dest.region.contains(centre @ _rz(yaw))
            and not _collisions(scene, obj, centre @ _rz(yaw))]
    assert free, f"no collision-free yaw for {obj.name} at {dest.name}"
    assert dest.region.T0_w[2, 3] >= scene.box(dest.surface).top_z - 1e-9


@pytest.mark.parametrize("name", FOUR_SCENES)
def test_handles_reachable_in_some_orientations_only(name: str) -> None:
    """The paper's interesting case: the handle is far at some theta and near at others, and
    it is not presented at its nearest (a rotation can bring it closer). How far the pivot is
    from the robot is the layout rule's (test_scene_layout); here only what the turn changes."""
    scene = load_scene(name)
    shoulder = _shoulder(scene)
    for obj in scene.objects.values():
        grip = obj.grasp_regions[0].T0_w[:, 3]
        dist = [np.linalg.norm((obj.T_world_object(t) @ grip)[:3] - shoulder)
                for t in np.radians(np.arange(0, 360, 10))]
        at_initial = np.linalg.norm((obj.T_world_object_initial @ grip)[:3] - shoulder)
        assert max(dist) - min(dist) > 0.2   # the grip swings 0.28-0.5 m across the pivot
        assert at_initial > min(dist) + 0.1


def test_scene_is_immutable() -> None:
    scene = load_scene("kettle_counter")
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "x"  # type: ignore[misc]
    with pytest.raises(TypeError):
        scene.objects["x"] = None  # type: ignore[index]
    with pytest.raises(ValueError):
        scene.objects["kettle"].grasp_regions[0].bounds[0, 0] = 1.0
    copy_ = pickle.loads(pickle.dumps(scene))   # scenes go to multiprocessing workers
    assert list(copy_.objects) == ["kettle"]
    assert np.allclose(copy_.objects["kettle"].T_world_object(0.3),
                       scene.objects["kettle"].T_world_object(0.3))


# --------------------------------------------------------------------------- broken files

def _base() -> dict[str, Any]:
    return yaml.safe_load((SCENES_DIR / "kettle_counter.yaml").read_text())


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = doc
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node[key]
        if value is _DELETE:
            del node[last]
        elif isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return mutate


_DELETE = object()
_KETTLE = "objects.kettle"
BROKEN = [  # (mutation, field path expected in the message, words expected in the reason)
    (_set(f"{_KETTLE}.mass_kg", float("nan")), f"{_KETTLE}.mass_kg",
     "expected a finite number, got nan"),
    (_set(f"{_KETTLE}.mass_kg", -1.3), f"{_KETTLE}.mass_kg", "must be > 0"),
    (_set(f"{_KETTLE}.mass_kg", True), f"{_KETTLE}.mass_kg", "expected a finite number"),
    (_set(f"{_KETTLE}.colour", "red"), f"{_KETTLE}.colour", "unknown field"),
    # Caging grasps come from the handle's geometry now (the planner's caging_candidates): a
    # scene file written for the old format is refused, not silently half-read.
    (_set(f"{_KETTLE}.caging_region", {"T0_w": {"xyz": [0.14, 0, 0.13], "rpy": [0, 0, 0]}}),
     f"{_KETTLE}.caging_region", "unknown field"),
    (_set(f"{_KETTLE}.support", _DELETE), f"{_KETTLE}.support", "missing required field"),
    (_set(f"{_KETTLE}.pivot_xy_world", "here"), f"{_KETTLE}.pivot_xy_world", "expected a list"),
    (_set("furniture.counter.size", [1.2, 0.64]), "furniture.counter.size",
     "expected exactly 3 items, got 2"),
    (_set("furniture.counter.size.1", -0.64), "furniture.counter.size[1]", "must be > 0"),
    (_set("furniture.table_top.pose.xyz.2", float("inf")), "furniture.table_top.pose.xyz[2]",
     "expected a finite number, got inf"),
    (_set(f"{_KETTLE}.grasp_regions.power.bounds.xyz.0", [0.02, -0.02]),
     f"{_KETTLE}.grasp_regions.power.bounds.xyz[0]", "min 0.02 > max -0.02"),
    (_set(f"{_KETTLE}.grasp_regions.power.bounds.rpy_deg.0", [-200, 200]),
     f"{_KETTLE}.grasp_regions.power.bounds.rpy_deg[0]", "wider than a full turn"),
    (_set("furniture.counter.pose.rpy_deg", [0, 0, 0]), "furniture.counter.pose.rpy_deg",
     "give either 'rpy' (rad) or 'rpy_deg'"),
    (_set(f"{_KETTLE}.support", "sofa"), f"{_KETTLE}.support", "unknown furniture 'sofa'"),
    (_set("default_task.destination", "fridge"), "default_task.destination",
     "unknown destination 'fridge'"),
    (_set("destinations.counter.surface", "stove"), "destinations.counter.surface",
     "unknown furniture 'stove'"),
    (_set(f"{_KETTLE}.handle", "lid"), f"{_KETTLE}.handle", "unknown primitive 'lid'"),
    (_set(f"{_KETTLE}.handle", "lid_knob"), f"{_KETTLE}.handle", "must be a cylinder or capsule"),
    (_set(f"{_KETTLE}.handle_axis", "horizontal"), f"{_KETTLE}.handle_axis", "does not match"),
    (_set(f"{_KETTLE}.handle_axis", "diagonal"), f"{_KETTLE}.handle_axis", "expected one of"),
    (_set(f"{_KETTLE}.geometry.body.pose.xyz", [0, 0, 0.15]), f"{_KETTLE}.geometry",
     "object base is not on the support surface"),
    (_set(f"{_KETTLE}.pivot_xy_world", [3.0, 3.0]), f"{_KETTLE}.pivot_xy_world",
     "not over the top face of support 'table_top'"),
    (_set(f"{_KETTLE}.support", "counter"), f"{_KETTLE}.pivot_xy_world",
     "not over the top face of support 'counter'"),
    (_set(f"{_KETTLE}.geometry.body.kind", "cone"), f"{_KETTLE}.geometry.body.kind",
     "expected one of box, cylinder, capsule, sphere"),
    (_set(f"{_KETTLE}.geometry.body.size", [1, 1, 1]), f"{_KETTLE}.geometry.body.size",
     "unknown field"),
    (_set(f"{_KETTLE}.grasp_regions.power.T0_w.xyz", [0.0, 0, 0.13]),
     f"{_KETTLE}.grasp_regions.power.T0_w.xyz", "must sit on the handle"),
    (_set(f"{_KETTLE}.upright_tolerance_deg", 95), f"{_KETTLE}.upright_tolerance_deg",
     "below 90 deg"),
    (_set("destinations.counter.region.bounds.xyz.2", [-0.2, 0.0]),
     "destinations.counter.region.bounds.xyz", "below the top of 'counter'"),
    (_set("furniture.table_top.pose.rpy", [0.1, 0, 0]), f"{_KETTLE}.support",
     "support 'table_top' is tilted"),
    (_set(f"{_KETTLE}.grasp_regions", {}), f"{_KETTLE}.grasp_regions",
     "expected at least 1 entry, got 0"),
    (_set("version", 2), "version", "unsupported version 2"),
    (_set("robot.base_pose", _DELETE), "robot.base_pose", "missing required field"),
]


@pytest.mark.parametrize("mutate,field,reason", BROKEN, ids=[b[1] + ":" + b[2][:20] for b in BROKEN])
def test_broken_scene_names_file_and_field(tmp_path: Path, mutate: Callable[[dict], None],
                                           field: str, reason: str) -> None:
    doc = copy.deepcopy(_base())
    mutate(doc)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: {field}: "), msg
    assert reason in msg, msg
    assert info.value.file == str(path) and info.value.field == field


@pytest.mark.parametrize("text,field,reason", [
    ("version: 1\nname: a\nname: b\n", "name", "duplicate key (lines 2 and 3)"),
    ("version: 1\nname: [unclosed\n", None, "YAML syntax error"),
    ("- just\n- a list\n", "<root>", "expected a mapping"),
    ("", "<root>", "got NoneType None"),
    ("a: 1\n---\nb: 2\n", None, "YAML syntax error"),
    # issue 14: 20 000 nested brackets raised RecursionError; block nesting is bounded too
    ("[" * 20000 + "]" * 20000, None, "nested deeper than MAX_SCENE_DEPTH = 64 levels"),
    ("a: " + "[" * 65 + "]" * 65, None, "nested deeper than MAX_SCENE_DEPTH = 64 levels"),
    ("".join("  " * i + "a:\n" for i in range(70)), None, "nested deeper than MAX_SCENE_DEPTH"),
    ("a: " + "x" * MAX_SCENE_BYTES, None, "larger than MAX_SCENE_BYTES = 1048576 bytes"),
])
def test_broken_yaml_text(tmp_path: Path, text: str, field: str | None, reason: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    prefix = f"{path}: {field}: " if field else f"{path}: "
    assert str(info.value).startswith(prefix) and reason in str(info.value), str(info.value)


def test_endless_file_is_refused_after_the_size_bound() -> None:
    """issue 14: ``--scene /dev/zero`` read until memory ran out."""
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero")
    with pytest.raises(SceneError, match="larger than MAX_SCENE_BYTES"):
        load_scene("/dev/zero")


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"nope\.yaml: cannot read file"):
        load_scene(tmp_path / "nope.yaml")
    with pytest.raises(SceneError) as info:
        load_scene("kitchen_sink")
    for name in FOUR_SCENES:
        assert name in str(info.value)
    assert "'kitchen_sink'" in str(info.value)


def test_radian_and_degree_spellings_agree(tmp_path: Path) -> None:
    doc = _base()
    obj = doc["objects"]["kettle"]
    obj["theta_initial"] = math.radians(obj.pop("theta_initial_deg"))
    path = tmp_path / "rad.yaml"
    path.write_text(yaml.safe_dump(doc))
    a, b = load_scene(path).objects["kettle"], load_scene("kettle_counter").objects["kettle"]
    assert a.theta_initial_rad == pytest.approx(b.theta_initial_rad)


# --------------------------------------------------------------------------- geometry and TSRs

def test_rpy_round_trip_and_convention() -> None:
    rng = np.random.default_rng(0)
    rpy = rng.uniform([-math.pi, -math.pi / 2, -math.pi], [math.pi, math.pi / 2, math.pi], (200, 3))
    assert np.allclose(geo.matrix_to_rpy(geo.rpy_to_matrix(rpy)), rpy, atol=1e-9)
    r, p, y = 0.3, -0.4, 1.1
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    assert np.allclose(geo.rpy_to_matrix([r, p, y]), _rz(y)[:3, :3] @ Ry @ _rx(r)[:3, :3])
    for pitch in (math.pi / 2, -math.pi / 2):   # gimbal lock still reproduces the rotation
        R = geo.rpy_to_matrix([0.7, pitch, -0.2])
        assert np.allclose(geo.rpy_to_matrix(geo.matrix_to_rpy(R)), R, atol=1e-9)
    T = geo.pose_from_xyz_rpy([1, 2, 3], [r, p, y])
    assert np.allclose(geo.invert_pose(T) @ T, np.eye(4))


def test_primitive_aabb_is_exact() -> None:
    rng = np.random.default_rng(1)
    for kind, dims in [("box", (0.2, 0.1, 0.3)), ("cylinder", (0.05, 0.3)),
                       ("capsule", (0.05, 0.3)), ("sphere", (0.07,))]:
        for _ in range(5):
            T = geo.pose_from_xyz_rpy(rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3))
            lo, hi = geo.primitive_aabb(kind, dims, T)
            pts = _primitive_points(kind, dims, 41) @ T[:3, :3].T + T[:3, 3]
            assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
            assert np.allclose(pts.min(0), lo, atol=2e-3) and np.allclose(pts.max(0), hi, atol=2e-3)


def _regions() -> list[TaskSpaceRegion]:
    out = []
    for name in FOUR_SCENES:
        scene = load_scene(name)
        for obj in scene.objects.values():
            out.extend(obj.grasp_regions)
        out.extend(d.region for d in scene.destinations.values())
    return out


def test_tsr_samples_inside_and_distance_zero() -> None:
    rng = np.random.default_rng(2)
    for region in _regions():
        T = region.sample(rng, 200)
        assert T.shape == (200, 4, 4)
        assert np.allclose(region.distance(T), 0.0, atol=1e-9)
        assert np.all(region.contains(T))
        d = geo.tsr_sample_displacements(region.bounds, rng, 200)
        assert np.all(d >= region.bounds[:, 0]) and np.all(d <= region.bounds[:, 1])
        assert np.allclose(region.pose(d), np.stack([region.pose(x) for x in d]))


def test_tsr_distance_positive_outside() -> None:
    region = load_scene("kettle_counter").objects["kettle"].grasp_regions[0]
    hi = region.bounds[:, 1]
    d = np.zeros(6)
    d[0] = hi[0] + 0.01                           # 1 cm past the end of the slide along the bar
    assert np.allclose(region.distance(region.pose(d)), [0.01, 0, 0, 0, 0, 0])
    d = np.zeros(6)
    d[3] = hi[3] + 0.1                            # 0.1 rad past the roll limit
    assert np.allclose(region.distance(region.pose(d)), [0, 0, 0, 0.1, 0, 0])
    d = np.zeros(6)
    d[1], d[4] = -0.02, 0.2                       # off the bar sideways and tilted
    dist = region.distance(region.pose(d))
    assert dist[1] == pytest.approx(-0.02) and dist[4] == pytest.approx(0.2)
    assert not region.contains(region.pose(d))
    # Angles compare modulo 2 pi: 179 deg is 149 deg past +30, -160 deg is 130 deg short of -30.
    arc = TaskSpaceRegion(np.eye(4), np.eye(4), [[0, 0]] * 5 + [[-math.pi / 6, math.pi / 6]])
    assert arc.distance(_rz(math.radians(179)))[5] == pytest.approx(math.radians(149))
    assert arc.distance(_rz(math.radians(200)))[5] == pytest.approx(-math.radians(130))
    # A pitch beyond pi/2 is recovered through the alternative rpy triple.
    steep = TaskSpaceRegion(np.eye(4), np.eye(4), [[0, 0]] * 4 + [[1.9, 2.1], [0, 0]])
    assert steep.contains(steep.pose([0, 0, 0, 0, 2.0, 0]))


def test_tsr_grid_counts() -> None:
    kettle = load_scene("kettle_counter")
    power = kettle.objects["kettle"].grasp_regions[0]
    three = power.grid((1, 1, 1, 3, 1, 1))         # the paper: 3 grasps about the handle axis
    assert three.shape == (3, 4, 4)
    rolls = [power.distance(T) for T in three]
    assert np.allclose(rolls, 0.0)
    assert power.grid(3).shape == (9, 4, 4) and power.grid_size(3) == 9   # 2 free dims
    assert power.grid((2, 5, 5, 2, 5, 5)).shape == (4, 4, 4)
    dest = kettle.destinations["counter"].region
    g = dest.grid((2, 3, 1, 1, 1, 4))
    assert g.shape == (24, 4, 4) == (dest.grid_size((2, 3, 1, 1, 1, 4)), 4, 4)
    yaws = sorted({round(math.degrees(float(geo.yaw_of(T)))) for T in g})
    assert yaws == [-180, -90, 0, 90]            # full circle: -180 and +180 not both
    mid = power.grid(1)
    assert mid.shape == (1, 4, 4) and np.allclose(mid[0], power.pose(np.zeros(6)))


def test_tsr_composition_matches_hand_computation() -> None:
    kettle = load_scene("kettle_counter").objects["kettle"]
    # By hand: T0_w = handle frame, x up the bar, z toward the pivot -> columns (0,0,1), (0,1,0),
    # (-1,0,0) at (0.14, 0, 0.13); a Tw_e that backs the grasp point 1 cm off along z.
    T0_w = np.array([[0, 0, -1, 0.14], [0, 1, 0, 0], [1, 0, 0, 0.13], [0, 0, 0, 1.0]])
    Tw_e = _trans(0, 0, -0.01)
    assert np.allclose(kettle.grasp_regions[0].T0_w, T0_w)
    cage = TaskSpaceRegion(kettle.grasp_regions[0].T0_w, Tw_e, np.zeros((6, 2)))
    d = [0.02, 0.0, 0.005, 0.3, 0.0, 0.0]
    expected = T0_w @ _trans(0.02, 0.0, 0.005) @ _rx(0.3) @ Tw_e
    assert np.allclose(cage.pose(d), expected)
    # The grasp point, by hand: in w it is (0.02, 0, 0.005) + Rx(0.3) (0, 0, -0.01); w x is
    # object z, w y is object y, w z is object -x.
    w = np.array([0.02, 0.01 * math.sin(0.3), 0.005 - 0.01 * math.cos(0.3)])
    assert np.allclose(expected[:3, 3], [0.14 - w[2], w[1], 0.13 + w[0]])
    # In the world, for the kettle at theta: T_world_e = T_world_object(theta) @ T_object_e.
    theta = 0.7
    world = kettle.grasp_regions_world(theta)[0]
    assert np.allclose(world.pose(np.zeros(6)),
                       _trans(*kettle.pivot_xy_world, 0.74) @ _rz(theta) @ kettle.grasp_regions[0].T0_w)
    # Power grasp: hand x along the (vertical) bar, palm facing the pivot, point on the axis.
    e = kettle.grasp_regions[0].pose(np.zeros(6))
    assert np.allclose(e[:3, 0], [0, 0, 1]) and np.allclose(e[:3, 2], [-1, 0, 0])
    skillet = load_scene("skillet_counter").objects["skillet"]
    e = skillet.grasp_regions[0].pose(np.zeros(6))
    assert np.allclose(e[:3, 0], [1, 0, 0]) and np.allclose(e[:3, 2], [0, 0, -1])   # from above
