"""Load scene YAML files into frozen ``Scene`` objects, validating every field.

Validation is done by a small schema walker: each field is described once by a spec (number,
vector, interval, string, mapping, record, tagged union) and the walker applies the same checks
(type, finiteness, range, list length, unknown and missing keys) everywhere, reporting errors as
``FILE: dotted.field.path: reason``. Cross-reference and geometric checks (support exists and is
level, the object stands on it, the handle is a bar, grasp frames sit on the handle, destinations
lie over their surface) run after the walk, on already typed values, with the same error format.

Angles in YAML are radians unless the key ends in ``_deg``; every angle field accepts either
spelling (exactly one of them). See ``scenes/kettle_counter.yaml`` for an annotated example.
Files are read by `yaml_file` (size and nesting bounds, duplicate keys).
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, NoReturn

import numpy as np

from . import geometry as geo
from .model import Box, Destination, ObjectModel, Primitive, Scene, Task, TaskSpaceRegion
from .yaml_file import SceneError, read_yaml
from .yaml_file import join_path as _join

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
DEFAULT_POINTER = "default"   # scenes/default.yaml names the default scene
FORMAT_VERSION = 1
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SURFACE_TOL_M = 1e-3          # the object's lowest point must be within 1 mm of its support top
_LEVEL_TOL_RAD = math.radians(0.5)
_BAR_TOL_RAD = math.radians(10.0)   # how far a 'horizontal'/'vertical' handle may deviate


# --------------------------------------------------------------------------- schema walker

Spec = Callable[[Any, str, str], Any]   # (value, dotted path, file) -> converted value


def _fail(file: str, path: str, reason: str) -> NoReturn:
    raise SceneError(file, path or "<root>", reason)


def _show(v: Any) -> str:
    text = repr(v)
    text = text if len(text) <= 40 else text[:37] + "..."
    plain = isinstance(v, (int, float)) and not isinstance(v, bool)
    return text if plain else f"{type(v).__name__} {text}"


def number(*, gt: float | None = None, ge: float | None = None, le: float | None = None) -> Spec:
    """A finite real number (YAML int or float, not bool), optionally range-checked."""
    def check(v: Any, path: str, file: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            _fail(file, path, f"expected a finite number, got {_show(v)}")
        try:
            x = float(v)
        except OverflowError:   # a YAML integer literal beyond the float range
            x = math.inf
        if not math.isfinite(x):
            _fail(file, path, f"expected a finite number, got {x}")
        if gt is not None and not x > gt:
            _fail(file, path, f"must be > {gt}, got {x}")
        if ge is not None and not x >= ge:
            _fail(file, path, f"must be >= {ge}, got {x}")
        if le is not None and not x <= le:
            _fail(file, path, f"must be <= {le}, got {x}")
        return x
    return check


def seq(item: Spec, n: int | None = None, min_len: int = 0) -> Spec:
    """A YAML list, of exactly n items if n is given; items checked at ``path[i]``."""
    def check(v: Any, path: str, file: str) -> list[Any]:
        if not isinstance(v, list):
            _fail(file, path, f"expected a list{f' of {n} items' if n else ''}, got {_show(v)}")
        if (n is not None and len(v) != n) or len(v) < min_len:
            want = f"exactly {n}" if n is not None else f"at least {min_len}"
            _fail(file, path, f"expected {want} items, got {len(v)}")
        return [item(x, f"{path}[{i}]", file) for i, x in enumerate(v)]
    return check


def vector(n: int, **limits: float) -> Spec:
    """A list of n finite numbers, returned as a float array (n,)."""
    inner = seq(number(**limits), n)
    return lambda v, path, file: np.array(inner(v, path, file), dtype=float)


def interval() -> Spec:
    """A [min, max] pair of finite numbers with min <= max."""
    def check(v: Any, path: str, file: str) -> np.ndarray:
        lo, hi = vector(2)(v, path, file)
        if lo > hi:
            _fail(file, path, f"min {lo} > max {hi}")
        return np.array([lo, hi])
    return check


def string(choices: tuple[str, ...] | None = None, name: bool = False) -> Spec:
    """A string; optionally one of ``choices`` or a name (letters, digits, underscore)."""
    def check(v: Any, path: str, file: str) -> str:
        if not isinstance(v, str):
            _fail(file, path, f"expected a string, got {_show(v)}")
        if choices is not None and v not in choices:
            _fail(file, path, f"expected one of {', '.join(choices)}, got {v!r}")
        if name and not _NAME_RE.match(v):
            _fail(file, path, f"expected a name of letters, digits and '_', got {v!r}")
        return v
    return check


def mapping(item: Spec, min_len: int = 1) -> Spec:
    """A mapping from names to items (order kept); items checked at ``path.NAME``."""
    def check(v: Any, path: str, file: str) -> dict[str, Any]:
        if not isinstance(v, dict):
            _fail(file, path, f"expected a mapping of names to entries, got {_show(v)}")
        if len(v) < min_len:
            _fail(file, path, f"expected at least {min_len} entr{'y' if min_len == 1 else 'ies'}, "
                  f"got {len(v)}")
        out = {}
        for key, x in v.items():
            if not isinstance(key, str) or not _NAME_RE.match(key):
                _fail(file, _join(path, key), "entry names must be letters, digits and '_'")
            out[key] = item(x, _join(path, key), file)
        return out
    return check


@dataclass(frozen=True)
class Field:
    """One record field. ``angle=True`` also accepts ``KEY_deg`` (degrees), converted to rad."""

    spec: Spec
    required: bool = True
    default: Any = None
    angle: bool = False


Build = Callable[[dict[str, Any], str, str, dict[str, str]], Any]


def record(fields: dict[str, Field], build: Build | None = None) -> Spec:
    """A mapping with a fixed set of keys. ``build(values, path, file, used_keys)`` converts the
    checked values (angles already in rad); ``used_keys`` maps a field to the key spelled in
    the file, so later errors can point at exactly what the user wrote."""
    spelled = {k: ((k, k + "_deg") if f.angle else (k,)) for k, f in fields.items()}
    allowed = [key for keys in spelled.values() for key in keys]

    def check(v: Any, path: str, file: str) -> Any:
        if not isinstance(v, dict):
            _fail(file, path, f"expected a mapping with fields {', '.join(allowed)}, got {_show(v)}")
        for key in v:
            if key not in allowed:
                _fail(file, _join(path, key), f"unknown field (allowed: {', '.join(allowed)})")
        out: dict[str, Any] = {}
        used: dict[str, str] = {}
        for k, f in fields.items():
            present = [key for key in spelled[k] if key in v]
            if len(present) > 1:
                _fail(file, _join(path, present[1]), f"give either {k!r} (rad) or {k + '_deg'!r}")
            if not present:
                if f.required:
                    alt = f" (or {k}_deg)" if f.angle else ""
                    _fail(file, _join(path, k), f"missing required field{alt}")
                out[k], used[k] = f.default, k
                continue
            key = used[k] = present[0]
            val = f.spec(v[key], _join(path, key), file)
            out[k] = np.radians(val) if key.endswith("_deg") and f.angle else val
        return build(out, path, file, used) if build else out
    return check


def tagged(tag: str, variants: dict[str, Spec]) -> Spec:
    """A mapping whose ``tag`` key selects which record spec checks the rest of it."""
    def check(v: Any, path: str, file: str) -> Any:
        if not isinstance(v, dict):
            _fail(file, path, f"expected a mapping with a {tag!r} field, got {_show(v)}")
        if tag not in v:
            _fail(file, _join(path, tag), f"missing required field (one of {', '.join(variants)})")
        kind = string(tuple(variants))(v[tag], _join(path, tag), file)
        return kind, variants[kind]({k: x for k, x in v.items() if k != tag}, path, file)
    return check


# --------------------------------------------------------------------------- the scene schema

def _pose(vals: dict[str, Any], *_: Any) -> np.ndarray:
    return geo.pose_from_xyz_rpy(vals["xyz"], vals["rpy"])


def _bounds(vals: dict[str, Any], path: str, file: str, used: dict[str, str]) -> np.ndarray:
    b = np.vstack([np.array(vals["xyz"]), np.array(vals["rpy"], dtype=float)])
    for i in range(3):
        if b[3 + i, 1] - b[3 + i, 0] > geo.TWO_PI + 1e-9:
            _fail(file, f"{_join(path, used['rpy'])}[{i}]", "angular range wider than a full turn")
    return b


def _tsr(vals: dict[str, Any], *_: Any) -> TaskSpaceRegion:
    return TaskSpaceRegion(vals["T0_w"], vals["Tw_e"], vals["bounds"])


POSE = record({"xyz": Field(vector(3)), "rpy": Field(vector(3), angle=True)}, _pose)
BOUNDS = record({"xyz": Field(seq(interval(), 3)), "rpy": Field(seq(interval(), 3), angle=True)},
                _bounds)
TSR = record({"T0_w": Field(POSE), "Tw_e": Field(POSE), "bounds": Field(BOUNDS)}, _tsr)
_POS = number(gt=0.0)
PRIMITIVE = tagged("kind", {
    "box": record({"size": Field(vector(3, gt=0.0)), "pose": Field(POSE)}),
    "cylinder": record({"radius": Field(_POS), "length": Field(_POS), "pose": Field(POSE)}),
    "capsule": record({"radius": Field(_POS), "length": Field(_POS), "pose": Field(POSE)}),
    "sphere": record({"radius": Field(_POS), "pose": Field(POSE)}),
})
OBJECT = record({
    "mass_kg": Field(_POS),
    "support": Field(string(name=True)),
    "pivot_xy_world": Field(vector(2)),
    "theta_initial": Field(number(), angle=True),
    "upright_tolerance": Field(number(gt=0.0), angle=True),
    "handle": Field(string(name=True)),
    "handle_axis": Field(string(("horizontal", "vertical"))),
    "geometry": Field(mapping(PRIMITIVE)),
    "grasp_regions": Field(mapping(TSR)),
}, lambda vals, path, file, used: {**vals, "_used": used})
SCENE = record({
    "version": Field(number()),
    "name": Field(string(name=True)),
    "description": Field(string(), required=False, default=""),
    "robot": Field(record({"base_pose": Field(POSE)})),
    "furniture": Field(mapping(record({"size": Field(vector(3, gt=0.0)), "pose": Field(POSE)}))),
    "objects": Field(mapping(OBJECT)),
    "destinations": Field(mapping(record({"surface": Field(string(name=True)),
                                           "region": Field(TSR)}))),
    "default_task": Field(record({"object": Field(string(name=True)),
                                  "destination": Field(string(name=True))})),
})
DEFAULT_FILE = record({"default_scene": Field(string(name=True))})


# --------------------------------------------------------------------------- semantic checks

_DIMS = {"box": ("size",), "cylinder": ("radius", "length"), "capsule": ("radius", "length"),
         "sphere": ("radius",)}


def _primitive(name: str, kind: str, vals: dict[str, Any]) -> Primitive:
    dims: list[float] = []
    for key in _DIMS[kind]:
        dims.extend(np.atleast_1d(vals[key]).tolist())
    return Primitive(name, kind, tuple(dims), vals["pose"])  # type: ignore[arg-type]


def _known(file: str, path: str, name: str, known: dict[str, Any] | list[str], what: str) -> None:
    if name not in known:
        _fail(file, path, f"unknown {what} {name!r} (known: {', '.join(known) or 'none'})")


def _on_handle(prim: Primitive, T_object_w: np.ndarray) -> bool:
    """Whether the origin of frame w lies within the handle bar (radius and length)."""
    q = geo.invert_pose(prim.T_object_prim) @ T_object_w[:, 3]
    reach = 0.5 * prim.length + (prim.radius if prim.kind == "capsule" else 0.0)
    return bool(math.hypot(q[0], q[1]) <= prim.radius + 1e-9 and abs(q[2]) <= reach + 1e-9)


def _build_object(name: str, raw: dict[str, Any], path: str, file: str,
                  boxes: dict[str, Box]) -> ObjectModel:
    geometry = tuple(_primitive(n, kind, v) for n, (kind, v) in raw["geometry"].items())
    _known(file, _join(path, "support"), raw["support"], boxes, "furniture")
    support = boxes[raw["support"]]
    if not support.is_level(_LEVEL_TOL_RAD):
        _fail(file, _join(path, "support"),
              f"support {support.name!r} is tilted; an object can only rest on a level box")
    if not support.contains_xy(raw["pivot_xy_world"]):
        _fail(file, _join(path, "pivot_xy_world"),
              f"pivot {raw['pivot_xy_world'].tolist()} is not over the top face of "
              f"support {support.name!r}")
    lowest = min(float(p.aabb()[0][2]) for p in geometry)
    if abs(lowest) > _SURFACE_TOL_M:
        _fail(file, _join(path, "geometry"),
              f"object base is not on the support surface: its lowest point is at z = "
              f"{lowest:.4f} m in the object frame, must be 0 (the object frame sits on top of "
              f"{support.name!r} at z = {support.top_z:.3f} m)")
    _known(file, _join(path, "handle"), raw["handle"], [p.name for p in geometry], "primitive")
    handle = next(p for p in geometry if p.name == raw["handle"])
    if handle.kind not in ("cylinder", "capsule"):
        _fail(file, _join(path, "handle"), f"the handle must be a cylinder or capsule bar, "
              f"{handle.name!r} is a {handle.kind}")
    tilt = float(geo.z_tilt(handle.T_object_prim))
    tilt = min(tilt, math.pi - tilt)   # a bar has no direction: fold into [0, 90 deg]
    want_vertical = raw["handle_axis"] == "vertical"
    if (want_vertical and tilt > _BAR_TOL_RAD) or \
            (not want_vertical and tilt < math.pi / 2 - _BAR_TOL_RAD):
        _fail(file, _join(path, "handle_axis"), f"{raw['handle_axis']!r} does not match primitive "
              f"{handle.name!r}, whose axis is {math.degrees(tilt):.1f} deg from vertical")
    regions = [(f"grasp_regions.{n}", replace(r, name=n)) for n, r in raw["grasp_regions"].items()]
    for where, region in regions:
        if not _on_handle(handle, region.T0_w):
            _fail(file, _join(path, f"{where}.T0_w.xyz"),
                  f"the region frame must sit on the handle {handle.name!r} (within its radius "
                  f"and length); it is at {np.round(region.T0_w[:3, 3], 4).tolist()}")
    return ObjectModel(
        name=name, mass_kg=raw["mass_kg"], geometry=geometry, support=support.name,
        pivot_xy_world=raw["pivot_xy_world"], pivot_z_world=support.top_z,
        theta_initial_rad=float(geo.wrap_angle(raw["theta_initial"])),
        grasp_regions=tuple(r for _, r in regions),
        upright_tolerance_rad=float(raw["upright_tolerance"]),
        handle_axis=raw["handle_axis"], handle=handle.name)


def _build_scene(raw: dict[str, Any], source: Path, file: str) -> Scene:
    if raw["version"] != FORMAT_VERSION:
        _fail(file, "version", f"unsupported version {raw['version']:g}; this loader reads "
              f"version {FORMAT_VERSION}")
    boxes = {n: Box(n, v["size"], v["pose"]) for n, v in raw["furniture"].items()}
    objects = {}
    for name, oraw in raw["objects"].items():
        path = f"objects.{name}"
        if oraw["upright_tolerance"] >= math.pi / 2:
            _fail(file, _join(path, oraw["_used"]["upright_tolerance"]), "must be below 90 deg")
        objects[name] = _build_object(name, oraw, path, file, boxes)
    destinations = {}
    for name, draw in raw["destinations"].items():
        path = f"destinations.{name}"
        _known(file, _join(path, "surface"), draw["surface"], boxes, "furniture")
        surface, region = boxes[draw["surface"]], replace(draw["region"], name=name)
        if not surface.contains_xy(region.T0_w[:2, 3]):
            _fail(file, f"{path}.region.T0_w.xyz", f"the region centre is not over the top "
                  f"face of its surface {surface.name!r}")
        # lowest world z the object frame can take over the translation bounds
        rz = region.T0_w[2, :3]
        z_low = region.T0_w[2, 3] + rz @ np.where(rz >= 0, region.bounds[:3, 0],
                                                  region.bounds[:3, 1])
        if z_low < surface.top_z - _SURFACE_TOL_M:
            _fail(file, f"{path}.region.bounds.xyz", f"the region reaches z = {z_low:.3f} m, "
                  f"below the top of {surface.name!r} at {surface.top_z:.3f} m")
        destinations[name] = Destination(name, region, surface.name)
    task = Task(raw["default_task"]["object"], raw["default_task"]["destination"])
    _known(file, "default_task.object", task.object, objects, "object")
    _known(file, "default_task.destination", task.destination, destinations, "destination")
    return Scene(name=raw["name"], source_path=source, robot_base_pose=raw["robot"]["base_pose"],
                 furniture=tuple(boxes.values()), objects=objects, destinations=destinations,
                 default_task=task, description=raw["description"])


def available_scenes() -> tuple[str, ...]:
    """Names of the packaged scenes (``scenes/NAME.yaml``), sorted."""
    return tuple(sorted(p.stem for p in SCENES_DIR.glob("*.yaml") if p.stem != DEFAULT_POINTER))


def default_scene_name() -> str:
    """The packaged default scene, named by ``scenes/default.yaml``."""
    path = SCENES_DIR / f"{DEFAULT_POINTER}.yaml"
    name = DEFAULT_FILE(read_yaml(path), "", str(path))["default_scene"]
    _known(str(path), "default_scene", name, list(available_scenes()), "scene")
    return name


def scene_path(name_or_path: str | os.PathLike[str] | None = None) -> Path:
    """The file a scene name or path refers to (see ``load_scene``)."""
    if name_or_path is None:
        name_or_path = DEFAULT_POINTER
    text = os.fspath(name_or_path)
    if isinstance(name_or_path, os.PathLike) or "/" in text or os.sep in text \
            or text.endswith((".yaml", ".yml")):
        return Path(text)
    name = default_scene_name() if text == DEFAULT_POINTER else text
    if name not in available_scenes():
        raise SceneError("", None, f"unknown scene {name!r}; available scenes: "
                         f"{', '.join(available_scenes())} (or pass a path to a .yaml file)")
    return SCENES_DIR / f"{name}.yaml"


def load_scene(name_or_path: str | os.PathLike[str] | None = None) -> Scene:
    """Load and validate a scene.

    ``name_or_path``: a packaged scene name (``available_scenes()``), ``'default'`` or None for
    the default scene, or a path (a ``Path``, or a string containing '/' or ending in .yaml).
    Raises ``SceneError`` (message ``FILE: FIELD: REASON``) for any problem.
    """
    path = scene_path(name_or_path)
    file = str(path)
    raw = SCENE(read_yaml(path), "", file)
    return _build_scene(raw, path, file)
