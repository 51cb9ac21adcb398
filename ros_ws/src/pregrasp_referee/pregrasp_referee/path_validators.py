"""Independent validators of planned paths: the referee shares NO code with the planners.

Nothing here imports ``pregrasp_planner``. Robot data comes from ``wam_description.models`` (URDF
text, limits, frame names, the allowed-pair table) and the world from ``wam_description.scene``.
Collision checking uses pinocchio's own stack (``collision_world``: ``buildGeomFromUrdfString`` +
coal, the FCL successor), not the planner's python-fcl checker; caging uses ``cage_test``; the
carried object's clearance from the world (5 mm after the lift, nothing penetrated anywhere) is
measured with python-fcl distances by ``held_clearance`` (the planner holds it with coal).

Every check returns a list of human-readable violation strings (empty = valid) naming the point
(``point 3`` or ``point 3+0.40`` = 40 % of the way from point 3 to point 4), the joint or shapes,
and the offending value. Conventions: SI units, rad; paths are (n, 7) arm joint arrays.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pinocchio as pin

from pregrasp_referee.cage_test import CageTest
from pregrasp_referee.collision_world import CollisionWorld, Preshape
from pregrasp_referee.held_clearance import check_held_clearance
from pregrasp_referee.sampling import as_path as _as_path, interpolate as _interpolate, wrap
from wam_description.models import GRASP_FRAME, WamModel
from wam_description.scene import ObjectModel, Scene

def _group_runs(hits: Sequence[dict[str, float | None]], locs: Sequence[str]) -> list[str]:
    """One message per run of consecutive samples sharing a key: 'key from A to B (n samples;
    worst v at C)', v being the largest value of the run (None: no value to report)."""
    out: list[str] = []
    open_runs: dict[str, list] = {}  # key -> [start, last, count, worst value, worst index]

    def close(key: str) -> None:
        start, last, count, value, at = open_runs.pop(key)
        where = f"at {locs[start]}" if count == 1 else f"from {locs[start]} to {locs[last]}"
        extra = "" if value is None else f"; worst {value:.4f} at {locs[at]}"
        out.append(f"{key} {where} ({count} sample{'s' * (count > 1)}{extra})")

    for j, sample in enumerate(list(hits) + [{}]):
        for key in [k for k in open_runs if k not in sample]:
            close(key)
        for key, value in sample.items():
            run = open_runs.setdefault(key, [j, j, 0, value, j])
            run[1], run[2] = j, run[2] + 1
            if value is not None and run[3] is not None and value > run[3]:
                run[3], run[4] = value, j
    return out


# --------------------------------------------------------------------------- limits, steps

def check_limits(path: np.ndarray, wam: WamModel, tol_rad: float = 1e-9) -> list[str]:
    """Every point finite and within ``wam.q_lower``..``wam.q_upper`` (+- tol_rad)."""
    p = _as_path(path, finite=False)
    out = []
    for i, q in enumerate(p):
        for j, name in enumerate(wam.arm_joint_names):
            lo, hi, v = float(wam.q_lower[j]), float(wam.q_upper[j]), float(q[j])
            if not math.isfinite(v):
                out.append(f"point {i}: {name} is not finite ({v})")
            elif v < lo - tol_rad:
                out.append(f"point {i}: {name} = {v:.4f} rad below its lower limit {lo:.4f} rad")
            elif v > hi + tol_rad:
                out.append(f"point {i}: {name} = {v:.4f} rad above its upper limit {hi:.4f} rad")
    return out


def check_continuity(path: np.ndarray, max_step_rad: float = 0.05,
                     joint_names: Sequence[str] | None = None) -> list[str]:
    """Max-norm joint step between consecutive points <= max_step_rad [rad]."""
    p = _as_path(path, finite=False)
    names = list(joint_names) if joint_names else [f"joint {j + 1}" for j in range(7)]
    out = []
    for i, step in enumerate(np.abs(np.diff(p, axis=0))):
        j = int(np.argmax(step))
        if not step[j] <= max_step_rad + 1e-9:  # 1e-9: float round-off; also catches NaN
            out.append(f"point {i}->{i + 1}: step {step[j]:.4f} rad on {names[j]} exceeds the "
                       f"maximum {max_step_rad:.4f} rad")
    return out


# --------------------------------------------------------------------------- collision

def check_collision_free(path: np.ndarray, wam: WamModel, scene: Scene, *,
                         preshape: Preshape = "open", object_name: str | None = None,
                         object_thetas: float | Sequence[float] | None = None,
                         T_grasp_object: np.ndarray | None = None,
                         hand_may_touch_object: bool = False,
                         resolution_rad: float = 0.01) -> list[str]:
    """Arm, hand and object collision-free along the path, sampled every resolution_rad.

    The hand touches ``object_name`` only while it holds it (``T_grasp_object``) or where the
    caller says so (``hand_may_touch_object``): a free object, on its pivot, is an obstacle for
    the hand like any other (issue 13: fingers went 15-32 mm into free handles).

    ``object_thetas`` (scalar or one per point, rad): ``object_name`` stands on its pivot at
    that yaw (rotation, or a reach after it); ``T_grasp_object`` (4x4): it is fixtured in the hand
    (transport; the hand and wrist then always hold it). Other objects stay at their initial yaw.
    """
    p = _as_path(path)
    if object_thetas is not None and T_grasp_object is not None:
        raise ValueError("give object_thetas (object on its pivot) or T_grasp_object (held)")
    if (object_thetas is not None or T_grasp_object is not None) and object_name is None:
        raise ValueError("object_thetas / T_grasp_object need object_name")
    thetas = None
    if object_thetas is not None:
        thetas = np.broadcast_to(np.asarray(object_thetas, dtype=float), (len(p),)).copy()
    held = T_grasp_object is not None
    world = CollisionWorld(wam, scene, preshape, object_name,
                           moving_object=thetas is not None or held,
                           hand_may_touch=hand_may_touch_object or held)
    obj = scene.objects[object_name] if object_name else None
    Q, TH, locs = _interpolate(p, resolution_rad, thetas)
    hits = []
    for k, q in enumerate(Q):
        T_wo = obj.T_world_object(float(TH[k])) if TH is not None else None
        world.place(q, T_wo, T_grasp_object if held else None)
        hits.append({f"collision {a} <-> {b}": None for a, b in world.colliding_pairs()})
    return _group_runs(hits, locs)


# --------------------------------------------------------------------------- caging

def check_rotation(path: np.ndarray, object_thetas: Sequence[float], wam: WamModel, scene: Scene,
                   object_name: str, theta_i: float, theta_t: float, *,
                   preshape: Preshape = "cage",
                   tol_rad: float = 1e-3, resolution_rad: float = 0.01,
                   max_theta_step_rad: float = 0.1, backtrack_tol_rad: float = 0.01,
                   penetration_tol_m: float = 1e-3, cage_test_points: int = 8,
                   max_escape_rad: float = 0.6, escape_step_m: float = 0.002) -> list[str]:
    """The path turns object_name from theta_i to theta_t while the hand cages its handle.

    Checks: thetas start/end at theta_i/theta_t (wrapped, +- tol_rad); every step
    <= max_theta_step_rad and none against the net direction by more than backtrack_tol_rad;
    at every sample (resolution_rad) the handle axis pierces the cage (:class:`CageTest`) and
    no palm/finger shape penetrates the object by more than penetration_tol_m; at
    cage_test_points samples, turning the object (hand fixed) by up to +-max_escape_rad, in steps
    that move the handle <= escape_step_m, a new palm/finger contact appears before the handle
    leaves the cage, in both directions.
    """
    p = _as_path(path)
    th = np.asarray(object_thetas, dtype=float).reshape(-1)
    if len(th) != len(p):
        return [f"object_thetas has {len(th)} values for {len(p)} path points"]
    out = _theta_checks(th, theta_i, theta_t, tol_rad, max_theta_step_rad, backtrack_tol_rad)
    obj = scene.objects[object_name]
    world = CollisionWorld(wam, scene, preshape, object_name, moving_object=True)
    cage = CageTest(world)
    Q, TH, locs = _interpolate(p, resolution_rad, th)
    hits, caged = _cage_hits(world, cage, obj, object_name, Q, TH, penetration_tol_m)
    out += _group_runs(hits, locs)
    candidates = np.nonzero(caged)[0]
    if len(candidates):
        picks = candidates[np.unique(np.linspace(0, len(candidates) - 1,
                                                 min(cage_test_points, len(candidates))).round()
                                     .astype(int))]
        for k in picks:
            out += _escape_test(world, cage, obj, Q[k], float(TH[k]), locs[k], max_escape_rad,
                                escape_step_m)
    return out


def _theta_checks(th: np.ndarray, theta_i: float, theta_t: float, tol_rad: float,
                  max_theta_step_rad: float, backtrack_tol_rad: float) -> list[str]:
    """The object thetas (rad) start/end at theta_i/theta_t and move in small forward steps."""
    out = []
    for label, value, want in (("starts", th[0], theta_i), ("ends", th[-1], theta_t)):
        err = abs(float(wrap(value - want)))
        if not err <= tol_rad:
            out.append(f"rotation {label} at theta {float(wrap(value)):.4f} rad, expected "
                       f"{float(wrap(want)):.4f} rad (error {err:.4f} > {tol_rad:.4f} rad)")
    steps = wrap(np.diff(th))
    # The path's net travel sets the direction (a planner may go the long way round); only a
    # path that comes back to where it started falls back to the short way theta_i -> theta_t.
    net = float(np.sum(steps))
    direction = float(np.sign(net) if abs(net) > 1e-6
                      else np.sign(wrap(theta_t - theta_i)) or 1.0)
    for i, d in enumerate(steps):
        if abs(d) > max_theta_step_rad:
            out.append(f"point {i}->{i + 1}: object theta step {d:+.4f} rad exceeds "
                       f"{max_theta_step_rad:.4f} rad")
        elif d * direction < -backtrack_tol_rad:
            out.append(f"point {i}->{i + 1}: object theta turns back by {d:+.4f} rad")
    return out


def _cage_hits(world: CollisionWorld, cage: CageTest, obj: ObjectModel, object_name: str,
               Q: np.ndarray, TH: np.ndarray, penetration_tol_m: float
               ) -> tuple[list[dict[str, float | None]], np.ndarray]:
    """Per sample (arm q rad, object theta rad): the cage and penetration faults [m], and
    whether the handle is caged there (the candidates for the escape test)."""
    handle = obj.handle_primitive
    hits: list[dict[str, float | None]] = []
    caged = np.zeros(len(Q), dtype=bool)
    for k, (q, theta) in enumerate(zip(Q, TH)):
        T_wo = world.place(q, obj.T_world_object(float(theta)))
        T_wg = world.T_world_grasp()
        hit: dict[str, float | None] = {}
        off = cage.handle_offset(T_wg, T_wo @ handle.T_object_prim, handle.kind, handle.dims)
        caged[k] = off <= 0.0
        if not caged[k]:
            hit[f"handle '{handle.name}' not caged: its axis passes outside the palm/finger "
                "cage [m]"] = off
        dist = cage.hand_distances([(pr, T_wo @ pr.T_object_prim) for pr in obj.geometry])
        for (pi, gi) in zip(*np.nonzero(dist < -penetration_tol_m)):
            hit[f"{world.names[world.hand_ids[gi]]} penetrates {object_name}/"
                f"{obj.geometry[pi].name} [m]"] = float(-dist[pi, gi])
        hits.append(hit)
    return hits, caged


def _escape_test(world: CollisionWorld, cage: CageTest, obj: object, q: np.ndarray,
                 theta: float, loc: str, max_escape_rad: float, escape_step_m: float) -> list[str]:
    """Diankov's caging check for a pivoting object: turn it with the hand fixed; a new
    palm/finger contact must appear before the handle leaves the cage, both ways."""
    handle = obj.handle_primitive
    T_wo = world.place(q, obj.T_world_object(theta))
    T_wg = world.T_world_grasp()

    def distances(T: np.ndarray) -> np.ndarray:
        return cage.hand_distances([(pr, T @ pr.T_object_prim) for pr in obj.geometry])

    d0 = np.minimum(distances(T_wo), 0.0)
    centre = (T_wo @ handle.T_object_prim)[:2, 3]
    radius = max(float(np.linalg.norm(centre - np.asarray(obj.pivot_xy_world))), 1e-3)
    step = min(0.01, escape_step_m / radius)
    out = []
    for sign in (1.0, -1.0):
        for delta in np.arange(step, max_escape_rad + 1e-12, step):
            T = obj.T_world_object(theta + sign * delta)
            if np.any(distances(T) < d0 - 1e-4):
                break  # blocked by the hand: caged this way
            if cage.handle_offset(T_wg, T @ handle.T_object_prim, handle.kind, handle.dims) > 0:
                out.append(f"{loc}: the handle escapes the cage when the object turns "
                           f"{sign * delta:+.3f} rad (hand fixed) without touching the hand")
                break
        else:
            out.append(f"{loc}: turning the object {sign * max_escape_rad:+.2f} rad (hand fixed) "
                       "never meets the hand")
    return out


# --------------------------------------------------------------------------- transport

def check_transport(path: np.ndarray, wam: WamModel, scene: Scene, object_name: str,
                    T_grasp_object: np.ndarray, destination: str, tol_rad: float, *,
                    resolution_rad: float = 0.01, region_tol_m: float = 1e-3,
                    region_tol_rad: float = 1e-3, theta_start: float | None = None,
                    start_tol_m: float = 5e-3, lift_points: int | None = None,
                    held_clearance_m: float | None = None) -> list[str]:
    """Held object upright within tol_rad at every sample and, at the last point, inside
    ``scene.destinations[destination].region`` (+- region_tol_m / region_tol_rad per
    coordinate). Object pose = FK(bh_grasp) @ T_grasp_object. With ``theta_start``, the first
    point must also hold the object where it stands (at that yaw on its pivot, +- start_tol_m).
    The held object penetrates nothing and, after the lift (the first ``lift_points`` rows;
    None: inferred), keeps ``held_clearance_m`` (None: 5 mm less the sampling allowance) from
    furniture and other objects (:mod:`.held_clearance`, python-fcl distances)."""
    p = _as_path(path)
    if destination not in scene.destinations:
        return [f"unknown destination {destination!r}; scene has {sorted(scene.destinations)}"]
    model = wam.full_model
    data = model.createData()
    fid = model.getFrameId(GRASP_FRAME)
    T_go = np.asarray(T_grasp_object, dtype=float)

    def object_pose(q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(model, data, wam.arm_q_to_full_q(q, "closed"))
        return pin.updateFramePlacement(model, data, fid).homogeneous @ T_go

    Q, _, locs = _interpolate(p, resolution_rad)
    hits = []
    for q in Q:
        z = object_pose(q)[:3, 2]
        tilt = math.acos(max(-1.0, min(1.0, float(z @ np.array([0.0, 0.0, 1.0])))))
        hits.append({f"{object_name} tilt [rad] exceeds the tolerance {tol_rad:.4f} rad": tilt}
                    if tilt > tol_rad + 1e-9 else {})
    out = _group_runs(hits, locs)
    T_end = object_pose(p[-1])
    d = np.asarray(scene.destinations[destination].region.distance(T_end), dtype=float)
    names = ("x", "y", "z", "roll", "pitch", "yaw")
    bad = [f"{n} {v:+.4f} {'m' if i < 3 else 'rad'}" for i, (n, v) in enumerate(zip(names, d))
           if abs(v) > (region_tol_m if i < 3 else region_tol_rad)]
    if bad:
        out.append(f"point {len(p) - 1}: final {object_name} pose at "
                   f"{np.round(T_end[:3, 3], 4).tolist()} is outside destination "
                   f"'{destination}': " + ", ".join(bad) + " beyond the region")
    if theta_start is not None:
        T_rest = scene.objects[object_name].T_world_object(theta_start)
        err = float(np.linalg.norm(object_pose(p[0])[:3, 3] - T_rest[:3, 3]))
        if err > start_tol_m:
            out.append(f"point 0: the grasp holds {object_name} {err:.4f} m away from where it "
                       f"stands (theta {theta_start:.4f} rad)")
    return out + check_held_clearance(p, wam, scene, object_name, T_go, lift_points=lift_points,
                                      held_clearance_m=held_clearance_m)


# --------------------------------------------------------------------------- whole plan

def validate_plan(wam: WamModel, scene: Scene, object_name: str, *,
                  destination: str | None = None, theta_i: float | None = None,
                  theta_t: float | None = None, rotation_path: np.ndarray | None = None,
                  rotation_thetas: Sequence[float] | None = None,
                  rotation_preshape: Preshape = "cage",
                  reach_path: np.ndarray | None = None, transport_path: np.ndarray | None = None,
                  T_grasp_object: np.ndarray | None = None, tol_rad: float | None = None,
                  max_step_rad: float = 0.05, junction_tol_rad: float = 1e-3,
                  transport_lift_points: int | None = None,
                  transport_hand: Preshape = "closed") -> list[str]:
    """Every check for a pipeline result given as plain arrays; messages prefixed by stage.

    Stages (each optional): rotation (caging preshape ``rotation_preshape``, object turning
    theta_i -> theta_t), reach
    (open hand, object standing at theta_t, or theta_i without a rotation), transport (closed
    hand, object held by T_grasp_object, ending in ``destination``; tol_rad defaults to the
    object's upright tolerance; ``transport_lift_points``: its leading rows that lift the
    object off its support, None = inferred; ``transport_hand``: the hand holding it, a
    preshape name or finger angles [rad]). Consecutive stages must meet within
    junction_tol_rad.
    """
    obj = scene.objects[object_name]
    theta_i = obj.theta_initial_rad if theta_i is None else theta_i
    standing = theta_i if rotation_path is None else (theta_t if theta_t is not None else theta_i)
    out: list[str] = []

    def add(stage: str, msgs: list[str]) -> None:
        out.extend(f"{stage}: {m}" for m in msgs)

    stages = []
    if rotation_path is not None:
        if rotation_thetas is None or theta_t is None:
            raise ValueError("a rotation needs rotation_thetas and theta_t")
        stages.append(("rotation", rotation_path))
        # The caging hand may touch the handle it turns; how deep is check_rotation's.
        add("rotation", check_collision_free(rotation_path, wam, scene,
                                             preshape=rotation_preshape,
                                             object_name=object_name,
                                             object_thetas=rotation_thetas,
                                             hand_may_touch_object=True))
        add("rotation", check_rotation(rotation_path, rotation_thetas, wam, scene, object_name,
                                       theta_i, theta_t, preshape=rotation_preshape))
    if reach_path is not None:
        stages.append(("reach", reach_path))
        add("reach", check_collision_free(reach_path, wam, scene, preshape="open",
                                          object_name=object_name, object_thetas=standing))
    if transport_path is not None:
        if T_grasp_object is None or destination is None:
            raise ValueError("a transport needs T_grasp_object and destination")
        stages.append(("transport", transport_path))
        add("transport", check_collision_free(transport_path, wam, scene, preshape=transport_hand,
                                              object_name=object_name,
                                              T_grasp_object=T_grasp_object))
        add("transport", check_transport(
            transport_path, wam, scene, object_name, T_grasp_object, destination,
            obj.upright_tolerance_rad if tol_rad is None else tol_rad, theta_start=standing,
            lift_points=transport_lift_points))
    for stage, path in stages:
        add(stage, check_limits(path, wam) + check_continuity(path, max_step_rad,
                                                               wam.arm_joint_names))
    for (a, pa), (b, pb) in zip(stages, stages[1:]):
        gap = float(np.max(np.abs(np.asarray(pa)[-1] - np.asarray(pb)[0])))
        if gap > junction_tol_rad:
            out.append(f"{a} -> {b}: {b} starts {gap:.4f} rad (max-norm) away from where {a} "
                       "ends")
    return out
