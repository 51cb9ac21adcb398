"""Frozen data model of a transport-task scene (the paper's Fig. 3 set-ups).

Units: m, rad, kg. Poses are 4x4 float arrays ``T_a_b`` (frame b in frame a), world z up.
Arrays held by these dataclasses are made read-only, so a Scene can be shared between threads
and planners without anyone moving the furniture by accident. Equality is identity (``eq=False``)
because element-wise array comparison has no single truth value.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Literal, Mapping, Sequence, TypeVar

import numpy as np

from . import geometry as geo
from .geometry import FloatArray

V = TypeVar("V")
PrimitiveKind = Literal["box", "cylinder", "capsule", "sphere"]
HandleAxis = Literal["horizontal", "vertical"]


def _frozen(a: object, shape: tuple[int, ...]) -> FloatArray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"expected an array of shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


class FrozenMap(Mapping[str, V]):
    """A read-only, picklable name -> value mapping (MappingProxyType cannot be pickled, and
    scenes travel to multiprocessing workers)."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, V]) -> None:
        self._items = dict(items)

    def __getitem__(self, key: str) -> V:
        return self._items[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"FrozenMap({self._items!r})"


@dataclass(frozen=True, eq=False)
class TaskSpaceRegion:
    """Berenson TSR: poses ``T_ref_e = T0_w @ T(d) @ Tw_e`` for d within ``bounds``.

    Attributes:
        T0_w: (4, 4) pose of the region frame w in the reference frame (the object frame for
            grasp regions, the world for destinations).
        Tw_e: (4, 4) offset of the end-effector frame e from w (for grasps, e is the robot's
            ``bh_grasp`` frame: z out of the palm, x the F1/F2 spread axis).
        bounds: (6, 2) ``[min, max]`` rows for x, y, z (m) and roll, pitch, yaw (rad) of d,
            expressed in w.
        name: label, for logs and messages.
    """

    T0_w: FloatArray
    Tw_e: FloatArray
    bounds: FloatArray
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "T0_w", _frozen(self.T0_w, (4, 4)))
        object.__setattr__(self, "Tw_e", _frozen(self.Tw_e, (4, 4)))
        b = _frozen(self.bounds, (6, 2))
        if not np.all(np.isfinite(b)) or np.any(b[:, 0] > b[:, 1]):
            raise ValueError(f"TSR bounds must be finite with min <= max, got {b.tolist()}")
        object.__setattr__(self, "bounds", b)

    def pose(self, d: Sequence[float] | FloatArray) -> FloatArray:
        """T_ref_e (..., 4, 4) for displacements d (..., 6) = [m, m, m, rad, rad, rad]."""
        return geo.tsr_pose(self.T0_w, self.Tw_e, d)

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        """n poses T_ref_e (n, 4, 4), displacements uniform within the bounds."""
        return self.pose(geo.tsr_sample_displacements(self.bounds, rng, n))

    def grid(self, counts_per_dim: int | Sequence[int]) -> FloatArray:
        """Poses T_ref_e (m, 4, 4) on a regular grid of the bounds.

        ``counts_per_dim``: one count or six (x, y, z, roll, pitch, yaw). Degenerate
        coordinates (min == max) contribute one value whatever their count, so e.g.
        ``grid((1, 1, 1, 3, 1, 1))`` gives the paper's 3 grasps about the handle axis.
        """
        return self.pose(geo.tsr_grid_displacements(self.bounds, counts_per_dim))

    def grid_size(self, counts_per_dim: int | Sequence[int]) -> int:
        """Number of poses ``grid(counts_per_dim)`` returns, without building them."""
        counts = [int(counts_per_dim)] * 6 if np.isscalar(counts_per_dim) else counts_per_dim
        return int(np.prod([1 if lo >= hi else max(int(c), 1)
                            for (lo, hi), c in zip(self.bounds, counts)]))

    def distance(self, T_ref_e: FloatArray) -> FloatArray:
        """Displacement (..., 6) [m, m, m, rad, rad, rad] from T_ref_e to the region; 0 inside."""
        return geo.tsr_distance(self.T0_w, self.Tw_e, self.bounds, T_ref_e)

    def contains(self, T_ref_e: FloatArray, tol: float = 1e-6) -> bool | np.ndarray:
        """Whether T_ref_e (4, 4) or each of (..., 4, 4) lies within the region (+- tol)."""
        inside = np.all(np.abs(self.distance(T_ref_e)) <= tol, axis=-1)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def in_frame(self, T_a_ref: FloatArray) -> TaskSpaceRegion:
        """The same region re-expressed in frame a (e.g. a grasp region in world at theta)."""
        return TaskSpaceRegion(np.asarray(T_a_ref, float) @ self.T0_w, self.Tw_e, self.bounds,
                               self.name)


@dataclass(frozen=True, eq=False)
class Primitive:
    """A collision primitive of an object, posed in the OBJECT frame.

    Attributes:
        name: unique within its object (the handle is referred to by name).
        kind: 'box' | 'cylinder' | 'capsule' | 'sphere'.
        dims: box (sx, sy, sz) full sizes; cylinder (radius, length); capsule (radius, length
            of the straight part); sphere (radius,). All m. Cylinders and capsules lie along the
            primitive frame's z axis, centred at its origin.
        T_object_prim: (4, 4) pose of the primitive in the object frame.
    """

    name: str
    kind: PrimitiveKind
    dims: tuple[float, ...]
    T_object_prim: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_object_prim", _frozen(self.T_object_prim, (4, 4)))
        object.__setattr__(self, "dims", tuple(float(x) for x in self.dims))

    @property
    def radius(self) -> float:
        """Radius (m) of a cylinder, capsule or sphere."""
        if self.kind == "box":
            raise AttributeError("a box has no radius")
        return self.dims[0]

    @property
    def length(self) -> float:
        """Length (m) of a cylinder or capsule (capsule: straight part only)."""
        if self.kind not in ("cylinder", "capsule"):
            raise AttributeError(f"a {self.kind} has no length")
        return self.dims[1]

    def aabb(self, T_a_object: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """Exact axis-aligned bounds (lo, hi) in frame a (default: the object frame), m."""
        T = self.T_object_prim if T_a_object is None else np.asarray(T_a_object) @ self.T_object_prim
        return geo.primitive_aabb(self.kind, self.dims, T)


@dataclass(frozen=True, eq=False)
class Box:
    """A piece of furniture: a solid box of full size ``size_xyz_m`` (m) centred at its frame."""

    name: str
    size_xyz_m: FloatArray
    T_world_box: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "size_xyz_m", _frozen(self.size_xyz_m, (3,)))
        object.__setattr__(self, "T_world_box", _frozen(self.T_world_box, (4, 4)))

    @property
    def top_z(self) -> float:
        """Height (m, world) of the highest point: the top surface when the box is level."""
        return float(geo.box_corners(self.size_xyz_m, self.T_world_box)[:, 2].max())

    def is_level(self, tol_rad: float = 1e-6) -> bool:
        """Whether the box's z axis is vertical within tol_rad, so its top face is a surface."""
        return bool(geo.z_tilt(self.T_world_box) <= tol_rad)

    def contains_xy(self, xy: Sequence[float], margin: float = 0.0) -> bool:
        """Whether world point xy (m) lies over the box footprint shrunk by margin (m)."""
        p = geo.invert_pose(self.T_world_box) @ np.array([xy[0], xy[1], self.T_world_box[2, 3], 1.0])
        half = 0.5 * self.size_xyz_m[:2] - margin
        return bool(np.all(np.abs(p[:2]) <= half + 1e-9))

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        """World axis-aligned bounds (lo, hi), m."""
        pts = geo.box_corners(self.size_xyz_m, self.T_world_box)
        return pts.min(axis=0), pts.max(axis=0)


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A movable object that rests on a support and may pivot about a vertical axis.

    The object frame lies ON the pivot axis at the height of the support's top surface, so the
    object's lowest point is at object z = 0; +x points from the pivot toward the handle.
    ``T_world_object(theta) = Trans(pivot_x, pivot_y, pivot_z) @ Rz(theta)``.

    Attributes:
        name: key of the object in the scene.
        mass_kg: mass with its typical contents (kg).
        geometry: collision primitives in the object frame.
        support: name of the furniture box the object rests on.
        pivot_xy_world: (2,) world x, y (m) of the vertical pivot axis.
        pivot_z_world: world z (m) of the object frame = top of the support (derived on load).
        theta_initial_rad: presented orientation, world yaw of the object frame (rad).
        grasp_regions: power-grasp TSRs for the ``bh_grasp`` frame, relative to the object frame.
            (Caging grasps are not part of the scene: the planner generates them from the
            handle's geometry and the hand's.)
        upright_tolerance_rad: allowed tilt of the object z axis during transport (rad).
        handle_axis: 'horizontal' or 'vertical': direction of the handle bar.
        handle: name of the primitive that is the handle.
    """

    name: str
    mass_kg: float
    geometry: tuple[Primitive, ...]
    support: str
    pivot_xy_world: FloatArray
    pivot_z_world: float
    theta_initial_rad: float
    grasp_regions: tuple[TaskSpaceRegion, ...]
    upright_tolerance_rad: float
    handle_axis: HandleAxis
    handle: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "pivot_xy_world", _frozen(self.pivot_xy_world, (2,)))
        object.__setattr__(self, "geometry", tuple(self.geometry))
        object.__setattr__(self, "grasp_regions", tuple(self.grasp_regions))

    def T_world_object(self, theta: float | FloatArray) -> FloatArray:  # noqa: N802
        """Pose (4, 4) (or (..., 4, 4) for an array of theta) of the object at yaw theta (rad)."""
        return geo.object_pose(self.pivot_xy_world, self.pivot_z_world, theta)

    @property
    def T_world_object_initial(self) -> FloatArray:  # noqa: N802
        """Pose (4, 4) of the object as presented (theta_initial_rad)."""
        return self.T_world_object(self.theta_initial_rad)

    def primitive(self, name: str) -> Primitive:
        """The geometry primitive called name (KeyError if none)."""
        for prim in self.geometry:
            if prim.name == name:
                return prim
        raise KeyError(f"object {self.name!r} has no primitive {name!r}")

    @property
    def handle_primitive(self) -> Primitive:
        """The primitive that is the handle."""
        return self.primitive(self.handle)

    def grasp_regions_world(self, theta: float) -> tuple[TaskSpaceRegion, ...]:
        """Grasp regions re-expressed in the world for the object at yaw theta (rad)."""
        T = self.T_world_object(theta)
        return tuple(r.in_frame(T) for r in self.grasp_regions)


@dataclass(frozen=True, eq=False)
class Destination:
    """Where an object may be put down.

    Attributes:
        name: key of the destination in the scene.
        region: TSR on the OBJECT frame's pose in the world (reference = world, e = object
            frame): positions above ``surface``, roll/pitch 0, yaw usually free.
        surface: name of the furniture box it is on (or beside, for the plant).
    """

    name: str
    region: TaskSpaceRegion
    surface: str


@dataclass(frozen=True)
class Task:
    """A transport command: move ``object`` to ``destination`` (both names in the scene)."""

    object: str
    destination: str


@dataclass(frozen=True, eq=False)
class Scene:
    """One transport-task scenario.

    Attributes:
        name: scene name (the file stem for packaged scenes).
        source_path: the YAML file it was loaded from.
        robot_base_pose: (4, 4) T_world_base, HERB's base frame (herb_base) on the floor.
        furniture: static boxes.
        objects: movable objects by name (read-only mapping).
        destinations: destination regions by name (read-only mapping).
        default_task: what ``fetch`` does with no arguments.
        description: free text from the file.
    """

    name: str
    source_path: Path
    robot_base_pose: FloatArray
    furniture: tuple[Box, ...]
    objects: Mapping[str, ObjectModel]
    destinations: Mapping[str, Destination]
    default_task: Task
    description: str = field(default="")

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot_base_pose", _frozen(self.robot_base_pose, (4, 4)))
        object.__setattr__(self, "furniture", tuple(self.furniture))
        object.__setattr__(self, "objects", FrozenMap(self.objects))
        object.__setattr__(self, "destinations", FrozenMap(self.destinations))

    @property
    def T_world_base(self) -> FloatArray:  # noqa: N802
        """Alias of robot_base_pose: pose of herb_base in the world."""
        return self.robot_base_pose

    def box(self, name: str) -> Box:
        """The furniture box called name (KeyError if none)."""
        for b in self.furniture:
            if b.name == name:
                return b
        raise KeyError(f"scene {self.name!r} has no furniture {name!r}")
