"""How close the carried object comes to the world on a transport, by python-fcl distances.

The planner promises that the object in the hand keeps ``HELD_CLEARANCE_M`` (5 mm) from the
furniture (its own support included) and the other scene objects once it is lifted off its
support, and that it penetrates nothing anywhere. Its collision check holds that with coal
security margins; this module measures it with python-fcl's signed distance, on the scene and
robot read from ``wam_description`` only (no planner code), so neither the margins nor the
planner's sampling can hide a graze.

The lift: the object starts resting on its support (distance 0), so the first rows are exempt
from the clearance (not from penetration). The caller passes how many rows the lift has when it
knows (``TransportResult.lift_points``); otherwise the lift is the leading rows that hold the
object straight above where it started (within ``LIFT_XY_TOL_M`` across) and no higher than
``lift_height_m`` (+ ``LIFT_XY_TOL_M``) above it: the planner's vertical lift is exactly that,
and a row that has moved the object sideways or higher is carrying it.

The allowance: the planner verifies its path at samples; the referee samples finer, at
``RESOLUTION_RAD``, so it also sees the points between them, which may legitimately be a little
closer. Every point of the held object moves along a near-straight chord between two of the
planner's samples; if both ends of a chord of length c are >= D from an obstacle, every point
on it is >= sqrt(D^2 - c^2 / 4) from it (Stewart's theorem, for any obstacle shape). The
planner samples every ``PLANNER_FINE_STEP_RAD`` (max-norm) next to any sample within
D + ``PLANNER_NEAR_M`` of the world (the rest every ``PLANNER_STEP_RAD``, both ends then
>= D + PLANNER_NEAR_M), so with v the fastest held point [m per rad, max-norm], measured on the
path here, nothing between samples is closer than
``min(sqrt(D^2 - (v h_fine / 2)^2), sqrt((D + near)^2 - (v h / 2)^2))``; the allowance is D
minus that, plus ``CURVE_SLACK_M`` for the chords' curvature and coal's and fcl's micrometre
differences. On the planner's plans of the four scenes (20 seeds) v was 0.6-1.1 m/rad: 0.08 to
0.21 mm. The allowance is capped at ``MAX_ALLOWANCE_M``: past about 1.25 m/rad the planner's
coarse step no longer bounds the gap between its samples, and a path that fast is held to
4.5 mm rather than waved through.

Penetration: fcl's signed distance is trusted where it is positive (GJK on separated shapes),
not where it is negative. There it comes from EPA, which fails on shapes that just touch: a
skillet resting on the table at 240 deg (box first, cylinder second) came back 642 mm "deep",
the other argument order 0. So a negative distance is replaced by the *inscribed depth*: the
largest r such that the held shapes shrunk by r on every side still overlap a world shape
(boolean collision tests, bisected to ``DEPTH_RESOLUTION_M``; no EPA). A point of the world
then lies r inside the held object, so the penetration depth is at least r; and a box or
cylinder lies within its shrunk self grown by sqrt(3) r, so the depth is at most sqrt(3) r.
Penetration is flagged when the inscribed depth exceeds ``PENETRATION_TOL_M / sqrt(3)``: every
penetration deeper than PENETRATION_TOL_M is caught.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np
import pinocchio as pin

from pregrasp_referee.sampling import as_path, fractions, loc
from wam_description.models import GRASP_FRAME, WamModel
from wam_description.scene import Scene

__all__ = ["HELD_CLEARANCE_M", "RESOLUTION_RAD", "HeldClearance", "sampling_allowance_m",
           "measure_held_clearance", "check_held_clearance", "inferred_lift_points"]

#: The clearance [m] the planner promises for the carried object after the lift.
HELD_CLEARANCE_M = 0.005
#: The planner's dense verification: its step, its step where anything is near [rad,
#: max-norm], and how much farther than the clearance counts as near [m].
PLANNER_STEP_RAD = 0.01
PLANNER_FINE_STEP_RAD = 0.0025
PLANNER_NEAR_M = 0.003
#: For the chords' curvature (sagitta ~ c^2 / 8R: ~10 um at c = 3 mm, R = 0.1 m) and coal vs
#: fcl distance differences (~1 um) [m].
CURVE_SLACK_M = 2e-5
#: The largest sampling allowance [m] (see the module docstring).
MAX_ALLOWANCE_M = 5e-4
#: The referee's sample spacing [rad, max-norm]: the planner's finest.
RESOLUTION_RAD = 0.0025
#: Deeper than this [m] (signed distance below -PENETRATION_TOL_M) is penetration: resting on
#: the support is a distance of 0 up to rounding.
PENETRATION_TOL_M = 1e-5
#: The inscribed depth [m] above which the held object penetrates (module docstring): a
#: penetration deeper than PENETRATION_TOL_M has an inscribed depth above this.
INSCRIBED_TOL_M = PENETRATION_TOL_M / math.sqrt(3.0)
#: The bisection's resolution [m] for the inscribed depth; shallower counts as touching.
DEPTH_RESOLUTION_M = 1e-7
#: How far across [m] the object may drift and still count as being lifted straight up.
LIFT_XY_TOL_M = 1e-3


def sampling_allowance_m(speed_m_per_rad: float, clearance_m: float = HELD_CLEARANCE_M) -> float:
    """What the referee's finer samples may lose against the planner's verified ones [m], the
    held object's points moving at most ``speed_m_per_rad`` (see the module docstring), at
    most MAX_ALLOWANCE_M."""
    def floor(d: float, step: float) -> float:
        return math.sqrt(max(0.0, d * d - (0.5 * speed_m_per_rad * step) ** 2))

    worst = min(floor(clearance_m, PLANNER_FINE_STEP_RAD),
                floor(clearance_m + PLANNER_NEAR_M, PLANNER_STEP_RAD))
    return min(MAX_ALLOWANCE_M, max(0.0, clearance_m - worst) + CURVE_SLACK_M)


@dataclass(frozen=True)
class HeldClearance:
    """The carried object's distances along a transport path.

    Attributes:
        lift_points: leading rows taken as the lift (given, or inferred).
        min_after_lift_m: smallest signed distance [m] (negative: minus the inscribed depth,
            module docstring) to furniture and other objects at the
            samples after the lift's last row (inf if the path is all lift); ``at`` where, and
            ``nearest`` the world shape it was to.
        min_m / min_at / min_nearest: the same over the whole path, the lift included.
        speed_m_per_rad: fastest held-object point between samples [m per rad, max-norm].
        required_m: the clearance the path was held to after the lift [m].
    """

    lift_points: int
    min_after_lift_m: float
    at: str
    nearest: str
    min_m: float
    min_at: str
    min_nearest: str
    speed_m_per_rad: float
    required_m: float


class _World:
    """fcl shapes of the furniture and the other objects (static), and of the held object."""

    def __init__(self, wam: WamModel, scene: Scene, object_name: str,
                 T_grasp_object: np.ndarray) -> None:
        self.names: dict[int, str] = {}
        static = []
        for box in scene.furniture:
            static.append(self._object(f"furniture/{box.name}", fcl.Box(*box.size_xyz_m),
                                       np.asarray(box.T_world_box)))
        for name, obj in scene.objects.items():
            if name != object_name:
                T0 = obj.T_world_object(obj.theta_initial_rad)
                static += [self._object(f"{name}/{p.name}", _geometry(p.kind, p.dims),
                                        T0 @ p.T_object_prim) for p in obj.geometry]
        self.static = fcl.DynamicAABBTreeCollisionManager()
        self.static.registerObjects(static)
        self.static.setup()
        held = scene.objects[object_name].geometry
        self.held_primitives = held
        self.held = [(self._object(f"held/{p.name}", _geometry(p.kind, p.dims), np.eye(4)),
                      np.asarray(p.T_object_prim)) for p in held]
        self.held_manager = fcl.DynamicAABBTreeCollisionManager()
        self.held_manager.registerObjects([o for o, _ in self.held])
        self.held_manager.setup()
        # The corners of each shape's bounding box, to bound how fast any held point moves.
        self.corners = np.vstack([_corners(p.kind, p.dims, p.T_object_prim) for p in held])
        self.wam, self.T_go = wam, np.asarray(T_grasp_object, dtype=float)
        self.model = wam.full_model
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(GRASP_FRAME)

    def _object(self, name: str, geom: fcl.CollisionGeometry,
                T: np.ndarray) -> fcl.CollisionObject:
        self.names[id(geom)] = name
        return fcl.CollisionObject(geom, fcl.Transform(np.ascontiguousarray(T[:3, :3]),
                                                       np.ascontiguousarray(T[:3, 3])))

    def object_pose(self, q: np.ndarray) -> np.ndarray:
        """Held object pose (4x4) at arm configuration q (7, rad), the hand closed."""
        pin.forwardKinematics(self.model, self.data, self.wam.arm_q_to_full_q(q, "closed"))
        return pin.updateFramePlacement(self.model, self.data, self.fid).homogeneous @ self.T_go

    def distance(self, T_world_object: np.ndarray) -> tuple[float, str]:
        """(smallest signed distance [m], the world shape) of the held object placed there;
        where the shapes overlap, minus the inscribed depth (module docstring), not EPA's."""
        for obj, T_op in self.held:
            T = T_world_object @ T_op
            obj.setRotation(T[:3, :3])
            obj.setTranslation(T[:3, 3])
        self.held_manager.update()
        data = fcl.DistanceData(fcl.DistanceRequest(enable_signed_distance=True))
        self.static.distance(self.held_manager, data, fcl.defaultDistanceCallback)
        r = data.result
        names = [self.names.get(id(o), "?") for o in (r.o1, r.o2)]
        nearest = next((n for n in names if not n.startswith("held/")), "?")
        if r.min_distance >= 0.0:
            return float(r.min_distance), nearest
        depth, deepest = self.inscribed_depth(T_world_object)
        return -depth, (deepest or nearest)

    def _shrunk_overlap(self, T_world_object: np.ndarray, shrink_m: float) -> str | None:
        """The world shape overlapped by the held shapes shrunk by ``shrink_m`` on every side
        (None: no overlap; shapes thinner than 2 shrink_m vanish)."""
        for p in self.held_primitives:
            geom = _shrunk_geometry(p.kind, p.dims, shrink_m)
            if geom is None:
                continue
            T = T_world_object @ np.asarray(p.T_object_prim)
            shrunk = fcl.CollisionObject(geom, fcl.Transform(np.ascontiguousarray(T[:3, :3]),
                                                             np.ascontiguousarray(T[:3, 3])))
            data = fcl.CollisionData(fcl.CollisionRequest(num_max_contacts=1,
                                                          enable_contact=True))
            self.static.collide(shrunk, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                c = data.result.contacts[0]
                return next((self.names[id(o)] for o in (c.o1, c.o2) if id(o) in self.names),
                            "?")
        return None

    def inscribed_depth(self, T_world_object: np.ndarray) -> tuple[float, str | None]:
        """(the largest shrink [m] at which the held shapes still overlap a world shape, to
        DEPTH_RESOLUTION_M; 0 when even the smallest shrink frees them, and that shape)."""
        # Nothing is left of a shape shrunk by its largest dimension: an upper bound.
        lo, hi = DEPTH_RESOLUTION_M, max(max(p.dims) for p in self.held_primitives)
        deepest = self._shrunk_overlap(T_world_object, lo)
        if deepest is None:
            return 0.0, None
        while hi - lo > DEPTH_RESOLUTION_M:
            mid = 0.5 * (lo + hi)
            hit = self._shrunk_overlap(T_world_object, mid)
            if hit is None:
                hi = mid
            else:
                lo, deepest = mid, hit
        return lo, deepest


def _geometry(kind: str, dims) -> fcl.CollisionGeometry:
    if kind == "box":
        return fcl.Box(*dims)
    if kind == "cylinder":
        return fcl.Cylinder(dims[0], dims[1])
    if kind == "capsule":
        return fcl.Capsule(dims[0], dims[1])
    if kind == "sphere":
        return fcl.Sphere(dims[0])
    raise ValueError(f"unknown primitive kind {kind!r}")


def _shrunk_geometry(kind: str, dims, shrink_m: float) -> fcl.CollisionGeometry | None:
    """The primitive with every side moved ``shrink_m`` inwards (its points at least that deep
    inside it); None when nothing is left."""
    d = [float(x) for x in dims]
    if kind == "box":
        d = [x - 2.0 * shrink_m for x in d]
    elif kind == "cylinder":
        d = [d[0] - shrink_m, d[1] - 2.0 * shrink_m]
    elif kind in ("capsule", "sphere"):  # a capsule's segment keeps its length
        d[0] -= shrink_m
    else:
        raise ValueError(f"unknown primitive kind {kind!r}")
    return _geometry(kind, d) if min(d) > 0.0 else None


def _corners(kind: str, dims, T_object_prim: np.ndarray) -> np.ndarray:
    """Object-frame corners (8, 3) of a primitive's bounding box: any point of a rigid body
    moves at most as far as the farthest corner of a box around it."""
    if kind == "box":
        half = 0.5 * np.asarray(dims, dtype=float)
    elif kind == "sphere":
        half = np.full(3, float(dims[0]))
    else:  # cylinder / capsule (radius, length) along z
        half = np.array([dims[0], dims[0], 0.5 * dims[1] + (dims[0] if kind == "capsule" else 0.0)])
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    T = np.asarray(T_object_prim, dtype=float)
    return (signs * half) @ T[:3, :3].T + T[:3, 3]


def inferred_lift_points(poses: np.ndarray, lift_height_m: float) -> int:
    """Leading rows whose object poses (n, 4, 4) stay straight above the first one (within
    LIFT_XY_TOL_M across, at most lift_height_m + LIFT_XY_TOL_M up, never below it)."""
    p = poses[:, :3, 3] - poses[0, :3, 3]
    ok = (np.linalg.norm(p[:, :2], axis=1) <= LIFT_XY_TOL_M) \
        & (p[:, 2] >= -LIFT_XY_TOL_M) & (p[:, 2] <= lift_height_m + LIFT_XY_TOL_M)
    return int(np.cumprod(ok).sum())


def measure_held_clearance(path: np.ndarray, wam: WamModel, scene: Scene, object_name: str,
                           T_grasp_object: np.ndarray, *, lift_points: int | None = None,
                           lift_height_m: float = 0.05, held_clearance_m: float | None = None,
                           resolution_rad: float = RESOLUTION_RAD) -> HeldClearance:
    """The held object's signed distances to furniture and the other objects (at their
    initial poses) every ``resolution_rad`` along ``path`` (n, 7); ``lift_points`` None: the
    lift inferred (module docstring); ``held_clearance_m`` None: HELD_CLEARANCE_M minus
    :func:`sampling_allowance_m` at the path's measured speed."""
    p = as_path(path)
    world = _World(wam, scene, object_name, T_grasp_object)
    if lift_points is None:
        lift_points = inferred_lift_points(np.array([world.object_pose(q) for q in p]),
                                           lift_height_m)
    lift_points = max(1, min(int(lift_points), len(p)))
    after = (math.inf, "-", "-")
    overall = (math.inf, "-", "-")
    speed, prev = 0.0, None
    for i, s in fractions(p, resolution_rad):
        q = p[i] + s * (p[min(i + 1, len(p) - 1)] - p[i])
        T = world.object_pose(q)
        d, nearest = world.distance(T)
        if d < overall[0]:
            overall = (d, loc(i, s), nearest)
        # Samples on a lift segment (between the first lift_points rows) are exempt; the
        # lift's last row is where the carry starts.
        if i >= lift_points - 1 and d < after[0]:
            after = (d, loc(i, s), nearest)
        pts = world.corners @ T[:3, :3].T + T[:3, 3]
        if prev is not None and float(np.max(np.abs(q - prev[0]))) > 0.0:
            moved = float(np.max(np.linalg.norm(pts - prev[1], axis=1)))
            speed = max(speed, moved / float(np.max(np.abs(q - prev[0]))))
        prev = (q, pts)
    required = HELD_CLEARANCE_M - sampling_allowance_m(speed) if held_clearance_m is None \
        else float(held_clearance_m)
    return HeldClearance(lift_points, *after, *overall, speed, required)


def check_held_clearance(path: np.ndarray, wam: WamModel, scene: Scene, object_name: str,
                         T_grasp_object: np.ndarray, *, lift_points: int | None = None,
                         lift_height_m: float = 0.05, held_clearance_m: float | None = None,
                         resolution_rad: float = RESOLUTION_RAD) -> list[str]:
    """Violations (empty = valid): the held object penetrates furniture or another object
    anywhere (deeper than PENETRATION_TOL_M), or comes closer than the required clearance
    after the lift (see :func:`measure_held_clearance` for the arguments)."""
    m = measure_held_clearance(path, wam, scene, object_name, T_grasp_object,
                               lift_points=lift_points, lift_height_m=lift_height_m,
                               held_clearance_m=held_clearance_m, resolution_rad=resolution_rad)
    out = []
    if m.min_m < -INSCRIBED_TOL_M:
        depth_mm = -m.min_m * 1e3
        out.append(f"{m.min_at}: {object_name} penetrates {m.min_nearest} by {depth_mm:.3f}-"
                   f"{depth_mm * math.sqrt(3.0):.3f} mm (a point of {m.min_nearest} lies "
                   f"{depth_mm:.3f} mm inside the {object_name})")
    if m.min_after_lift_m < m.required_m and m.min_after_lift_m >= -INSCRIBED_TOL_M:
        out.append(f"{m.at}: {object_name} comes {m.min_after_lift_m * 1e3:.3f} mm from "
                   f"{m.nearest} after the lift (rows 0-{m.lift_points - 1}), closer than the "
                   f"held clearance {m.required_m * 1e3:.3f} mm")
    return out
