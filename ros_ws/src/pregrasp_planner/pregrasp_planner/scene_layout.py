"""Where each scene's object stands: the layout procedure (issue 12, written down before any
pre-grasp result was looked at).

The paper (Chang et al. 2010) gives no distances, but its results are evidence of the layout:
"direct grasping without pre-grasp rotation was only successful when the object was presented
in the environment with the handle oriented toward the robot" (Sec. V-B), so with the handle
away the grasp was out of reach. One parameter per scene reproduces that, everything else in
the scene file stays as documented:

    d_m, the distance of the object's pivot in front of the robot (along herb_base +x; the
    pivot's lateral offset, the furniture and the robot stay where the scene file puts them),
    is the NEAREST placement, on a grid of ``LayoutConfig.step_m`` outward from the nearest
    point where the object stands on its support (the footprint of the shapes it rests on,
    at any yaw, ``edge_margin_m`` inside the support's top edges: set down, not balanced on
    the edge; handles and spouts may overhang) and is free of the rest of the world with the
    handle away, at which NO direct
    grasp with the handle pointing straight away from the robot (object +x = herb_base +x)
    has a collision-free IK solution.

"A direct grasp has a collision-free IK solution" is the transition selector's own test at one
orientation (:func:`selection.transition.evaluate_orientation`: grasps sampled from every grasp
region, every IK solution, arm + hand checked against the world), sampled more densely than a
fetch does (``LayoutConfig``) so that a sparse sample cannot make an orientation look
unreachable. Alternatives rejected: placing objects at a fixed fraction of the arm's reach (an
invented number, and blind to the grasp regions and the body); tuning the distance until the
pre-grasp method wins (the result would be an input).

``scripts/layout_scenes`` runs this for every scene and writes or checks the scene files; the
tests check that the committed files are what the procedure gives.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from wam_description.scene import Scene
from wam_description.scene import geometry as geo

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.selection.transition import SelectionConfig, evaluate_orientation

STAGE = "layout"


@dataclass(frozen=True)
class LayoutConfig:
    """Settings of the layout procedure.

    Attributes:
        step_m: spacing of the placements tried [m].
        edge_margin_m: least distance of the resting footprint from the support's edges [m].
        grasps_per_region: grasps sampled per grasp region over its roll range (a fetch uses 3).
        ik_free_step_rad: the IK free-joint (J3) sweep step [rad] (a fetch uses 0.1).
        max_placements: placements tried before giving up (bounds the work).
    """

    step_m: float = 0.01
    edge_margin_m: float = 0.05
    grasps_per_region: int = 13
    ik_free_step_rad: float = 0.05
    max_placements: int = 200

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("step_m", in_range(self.step_m, 0.001, 0.1), "in [0.001, 0.1]"),
            ("edge_margin_m", in_range(self.edge_margin_m, 0.0, 0.5), "in [0, 0.5]"),
            ("grasps_per_region", is_int_in(self.grasps_per_region, 1, 100),
             "an integer in [1, 100]"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, 0.01, 1.0), "in [0.01, 1]"),
            ("max_placements", is_int_in(self.max_placements, 1, 10_000),
             "an integer in [1, 10000]"),
        ])


@dataclass(frozen=True)
class Placement:
    """One placement tried.

    Attributes:
        distance_m: pivot distance in front of the robot (herb_base x) [m].
        configurations: collision-free IK solutions of direct grasps, handle away.
        reason: why there are none ('' when there are some).
    """

    distance_m: float
    configurations: int
    reason: str


@dataclass(frozen=True)
class LayoutResult:
    """The procedure's answer for one scene's object.

    Attributes:
        scene: scene name; object_name: the object placed.
        distance_m: the chosen pivot distance in front of the robot [m].
        lateral_m: the pivot's herb_base y, kept from the scene file [m].
        pivot_xy_world: the chosen pivot in the world [m].
        placements: every placement tried, nearest first (the last is the chosen one).
    """

    scene: str
    object_name: str
    distance_m: float
    lateral_m: float
    pivot_xy_world: tuple[float, float]
    placements: tuple[Placement, ...]


def pivot_in_base(scene: Scene, object_name: str) -> tuple[float, float]:
    """(distance in front, lateral offset) [m] of the object's pivot in herb_base."""
    obj = scene.objects[object_name]
    p = geo.invert_pose(scene.T_world_base) @ np.array([*obj.pivot_xy_world, 0.0, 1.0])
    return float(p[0]), float(p[1])


def _pivot_xy_world(scene: Scene, distance_m: float, lateral_m: float) -> np.ndarray:
    """World xy [m] of the point (distance_m, lateral_m) of herb_base."""
    return (scene.T_world_base @ np.array([distance_m, lateral_m, 0.0, 1.0]))[:2]


def with_pivot_at(scene: Scene, object_name: str, distance_m: float, lateral_m: float) -> Scene:
    """The scene with the object's pivot at (distance_m, lateral_m) in herb_base."""
    obj = scene.objects[object_name]
    xy = _pivot_xy_world(scene, distance_m, lateral_m)
    objects = dict(scene.objects)
    objects[object_name] = replace(obj, pivot_xy_world=xy)
    return replace(scene, objects=objects)


#: A shape whose lowest point is this close to the support's top [m] is one the object rests on.
RESTING_TOLERANCE_M = 1e-3


def _footprint_radius_m(scene: Scene, object_name: str) -> float:
    """Radius [m] about the pivot of a circle holding, at every yaw, the footprint of the shapes
    the object rests on (lowest point at object z = 0): the kettle's and watering can's body,
    the skillet's pan."""
    obj = scene.objects[object_name]
    radius = 0.0
    for prim in obj.geometry:
        T = prim.T_object_prim
        lo, hi = geo.primitive_aabb(prim.kind, prim.dims, T)
        if lo[2] > RESTING_TOLERANCE_M:
            continue
        centre_m = float(np.hypot(T[0, 3], T[1, 3]))
        vertical = abs(abs(T[2, 2]) - 1.0) < 1e-9
        if prim.kind == "sphere" or (prim.kind in ("cylinder", "capsule") and vertical):
            radius = max(radius, centre_m + prim.dims[0])  # exact at every yaw
        else:  # the corners of a box, or of a lying cylinder's bounding box (an upper bound)
            corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
            radius = max(radius, float(np.max(np.linalg.norm(corners, axis=1))))
    if radius == 0.0:
        raise ValueError(f"{obj.name!r} has no shape resting on its support (lowest point at "
                         f"object z = 0)")
    return radius


def _stands(scene: Scene, object_name: str, distance_m: float, lateral_m: float,
            edge_margin_m: float) -> bool:
    """Whether the object's resting footprint, at any yaw, lies edge_margin_m [m] inside its
    support's top with the pivot at (distance_m, lateral_m) in herb_base."""
    support = scene.box(scene.objects[object_name].support)
    return support.contains_xy(_pivot_xy_world(scene, distance_m, lateral_m),
                               margin=_footprint_radius_m(scene, object_name) + edge_margin_m)


def nearest_standing_distance_m(scene: Scene, object_name: str, lateral_m: float,
                                step_m: float, edge_margin_m: float) -> float:
    """The least pivot distance [m] (on the grid of step_m from 0) at which the object stands
    (`_stands`)."""
    for k in range(int(math.ceil(5.0 / step_m))):
        if _stands(scene, object_name, k * step_m, lateral_m, edge_margin_m):
            return k * step_m
    raise ValueError(f"{scene.name}: {object_name!r} stands nowhere on "
                     f"{scene.objects[object_name].support!r} within 5 m in front of the robot "
                     f"at lateral offset {lateral_m:.3f} m")


def layout_object(scene: Scene, object_name: str | None = None,
                  config: LayoutConfig | None = None) -> LayoutResult:
    """Run the procedure (module docstring) for one object (default: the default task's)."""
    config = config or LayoutConfig()
    name = object_name or scene.default_task.object
    _, lateral = pivot_in_base(scene, name)
    base_yaw = float(geo.yaw_of(scene.T_world_base))
    selection = SelectionConfig(grasps_per_region=config.grasps_per_region,
                                ik_free_step_rad=config.ik_free_step_rad,
                                carry_travel_slack_rad=math.inf, method="direct")
    d0 = nearest_standing_distance_m(scene, name, lateral, config.step_m, config.edge_margin_m)
    tried: list[Placement] = []
    for k in range(config.max_placements):
        d = round(d0 + k * config.step_m, 9)
        if not _stands(scene, name, d, lateral, config.edge_margin_m):
            break
        placed = with_pivot_at(scene, name, d, lateral)
        ctx = PlanningContext.from_scene(placed)
        if ctx.checker.object_collides(name, placed.objects[name].T_world_object(base_yaw)):
            break  # the object would stand in the furniture beyond (a wall, the far edge)
        cand = evaluate_orientation(ctx, name, base_yaw, selection, {})
        tried.append(Placement(d, cand.num_configurations, cand.infeasible_reason))
        if cand.num_configurations == 0:
            xy = placed.objects[name].pivot_xy_world
            return LayoutResult(scene.name, name, d, lateral, (float(xy[0]), float(xy[1])),
                                tuple(tried))
    raise ValueError(f"{scene.name}: a direct grasp of {name!r} with the handle away is "
                     f"reachable at every free placement on {scene.objects[name].support!r} "
                     f"({len(tried)} tried from {d0:.3f} m); the rule has no answer here")
