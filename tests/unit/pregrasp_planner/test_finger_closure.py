"""Fingers closing to first contact (collision.finger_closure, issue 13 item 2) against a second
implementation: the URDF's own collision geometry placed by pinocchio's forward kinematics of
the full (fingered) model, distances by coal, sampled densely along each finger's sweep.

The planner's side places python-fcl capsules by ``hand_link_poses`` and follows each finger by
conservative advancement; the two share only the scene and the URDF's numbers."""
from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.collision.finger_closure import (CONTACT_TOL_M, CREEP_STEP_M,
                                                       FINGER_CLEARANCE_M, FINGERS, FingerClosure)
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.selection.transition import grasp_poses
from wam_description.scene import load_scene, scene_path

DENSE_STEP = 0.01  # of the sweep's fraction: ~0.02 rad of proximal motion, 2.5 mm at a tip
EPS_M = 2e-5        # float noise between the two stacks


def _tf(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


class CoalHand:
    """The fingers of the URDF (pinocchio full model + its collision geometry) and the scene's
    shapes as coal objects: distances from each finger to the object and to the rest."""

    def __init__(self, ctx: PlanningContext, object_name: str) -> None:
        wam = ctx.wam
        self.model = wam.full_model
        self.data = self.model.createData()
        self.wam = wam
        gm = pin.buildGeomFromUrdfString(self.model, wam.urdf, pin.COLLISION)
        finger_joint = {self.model.getJointId(p): name for name, p, _ in FINGERS}
        finger_joint |= {self.model.getJointId(d): name for name, _, d in FINGERS}
        self.geoms = gm
        self.gdata = pin.GeometryData(gm)
        self.finger_geoms = {name: [] for name, _, _ in FINGERS}
        for i, go in enumerate(gm.geometryObjects):
            if go.parentJoint in finger_joint:
                self.finger_geoms[finger_joint[go.parentJoint]].append(i)
        self.grasp_frame = self.model.getFrameId(wam.GRASP_FRAME)
        self.scene, self.object_name = ctx.scene, object_name
        self.furniture = [(f"furniture/{b.name}", coal.Box(*b.size_xyz_m), b.T_world_box)
                          for b in ctx.scene.furniture]

    def _object_shapes(self, T_world_object: np.ndarray) -> list:
        out = []
        for p in self.scene.objects[self.object_name].geometry:
            geom = coal.Box(*p.dims) if p.kind == "box" else \
                coal.Cylinder(p.dims[0], p.dims[1]) if p.kind == "cylinder" else \
                coal.Sphere(p.dims[0])
            out.append((f"{self.object_name}/{p.name}", geom, T_world_object @ p.T_object_prim))
        return out

    def distances(self, T_world_grasp: np.ndarray, shape: dict[str, float],
                  T_world_object: np.ndarray) -> dict[str, tuple[float, float]]:
        """Per finger: (distance to the object, distance to the furniture) [m], < 0 inside."""
        q = self.wam.arm_q_to_full_q(self.wam.q_home, shape)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geoms, self.gdata)
        T_grasp_home = pin.updateFramePlacement(self.model, self.data,
                                                self.grasp_frame).homogeneous
        move = T_world_grasp @ np.linalg.inv(T_grasp_home)  # the hand moved rigidly
        objects = self._object_shapes(T_world_object)
        out = {}
        for finger, ids in self.finger_geoms.items():
            d_obj, d_world = math.inf, math.inf
            for i in ids:
                g = self.geoms.geometryObjects[i].geometry
                T_g = move @ self.gdata.oMg[i].homogeneous
                for group, shapes in (("obj", objects), ("world", self.furniture)):
                    for _, geom, T_s in shapes:
                        req, res = coal.DistanceRequest(), coal.DistanceResult()
                        d = coal.distance(g, _tf(T_g), geom, _tf(T_s), req, res)
                        if group == "obj":
                            d_obj = min(d_obj, d)
                        else:
                            d_world = min(d_world, d)
            out[finger] = (d_obj, d_world)
        return out


def _grasps(ctx: PlanningContext, name: str, step_deg: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(T_world_grasp, T_world_object) of every collision-free open-hand grasp on a grid."""
    obj = ctx.object(name)
    out = []
    for theta in np.radians(np.arange(0.0, 360.0, step_deg)):
        T_wo = obj.T_world_object(theta)
        ctx.checker.set_object_pose(name, T_wo)
        out += [(T, T_wo) for T in grasp_poses(ctx, name, theta, 3)
                if not ctx.checker.hand_collides(T)]
    ctx.checker.set_object_pose(name, obj.T_world_object_initial)
    return out


@pytest.mark.parametrize("scene, name, meets", [("kettle_counter", "kettle", True),
                                                ("watering_can_plant", "watering_can", True),
                                                ("skillet_counter", "skillet", False)])
def test_each_finger_stops_at_first_contact_and_never_enters_anything(scene: str, name: str,
                                                                      meets: bool) -> None:
    """``meets``: some finger stops on the object. The skillet's 25 mm bar sits loose in the
    'closed' fist (about 2.5 mm of play: enclosed, not touched), so there every finger closes
    fully."""
    ctx = PlanningContext.from_scene(scene)
    closure, referee = FingerClosure(ctx.wam, ctx.scene), CoalHand(ctx, name)
    grasps = _grasps(ctx, name, 90.0)
    assert len(grasps) >= 4
    touching = 0
    for T, T_wo in grasps:
        c = closure.close(T, name, T_wo)
        assert c.clear, c.blocked_by
        for k, (finger, _, _) in enumerate(FINGERS):
            s_stop = c.stop_fractions[k]
            d_obj, _ = referee.distances(T, closure.shape_at([s_stop] * 3), T_wo)[finger]
            if c.touching[k]:
                touching += 1
                assert -EPS_M <= d_obj <= CONTACT_TOL_M + EPS_M, (finger, d_obj)
            else:
                assert s_stop == 1.0 and d_obj > CONTACT_TOL_M - EPS_M
            for s in np.arange(0.0, s_stop, DENSE_STEP):
                d_obj, d_world = referee.distances(T, closure.shape_at([s] * 3), T_wo)[finger]
                assert d_obj > -EPS_M, (finger, s, d_obj)  # never inside the object
                assert d_world >= FINGER_CLEARANCE_M - CREEP_STEP_M - EPS_M, (finger, s, d_world)
    assert (touching > 0) == meets


def test_a_low_handle_cannot_be_grasped_from_above_without_sweeping_through_the_table(
        tmp_path: Path) -> None:
    """The skillet as it was (handle axis 0.045 m above the table): closing to 'closed' took the
    fingertips 25 mm through the table top (the issue's referee); the closure says so."""
    text = scene_path("skillet_counter").read_text()
    assert text.count("0.085") >= 3
    low = tmp_path / "skillet_low.yaml"
    low.write_text(text.replace("xyz: [0.22, 0, 0.085]", "xyz: [0.22, 0, 0.045]")
                   .replace("T0_w: {xyz: [0.25, 0, 0.085]", "T0_w: {xyz: [0.25, 0, 0.045]"))
    ctx = PlanningContext.from_scene(load_scene(low))
    closure, referee = FingerClosure(ctx.wam, ctx.scene), CoalHand(ctx, "skillet")
    grasps = _grasps(ctx, "skillet", 90.0)
    assert grasps
    for T, T_wo in grasps:
        c = closure.close(T, "skillet", T_wo)
        assert "furniture/table_top" in c.blocked_by
        # the second stack: the straight open -> closed sweep goes into the table...
        deepest = min(referee.distances(T, closure.shape_at([s] * 3), T_wo)[f][1]
                      for s in np.arange(0.0, 1.0, 0.05) for f, _, _ in FINGERS)
        assert deepest < -0.01
        # ... and the finger named stopped within the clearance of it, outside it
        finger = c.blocked_by.split()[0]
        k = [f for f, _, _ in FINGERS].index(finger)
        d_world = referee.distances(T, closure.shape_at([c.stop_fractions[k]] * 3), T_wo)[finger][1]
        assert 0.0 <= d_world + EPS_M and d_world < FINGER_CLEARANCE_M + EPS_M


def test_opening_is_refused_where_a_finger_would_hit_the_world() -> None:
    """A hand closed on the kettle, then carried (rigidly, grasp and object together) down until
    the fingertips' opening arc meets the table: the opening sweep is refused there and allowed
    high above, as the dense coal scan of the same opening says."""
    ctx = PlanningContext.from_scene("kettle_counter")
    closure, referee = FingerClosure(ctx.wam, ctx.scene), CoalHand(ctx, "kettle")
    T, T_wo = _grasps(ctx, "kettle", 90.0)[0]
    c = closure.close(T, "kettle", T_wo)
    assert c.clear and any(c.touching)
    far = ctx.object("kettle").T_world_object_initial.copy()
    far[:3, 3] += [0.0, 0.0, 5.0]  # the object out of the way: only the opening is judged
    verdicts = []
    for dz in np.arange(0.0, -0.16, -0.02):  # (below -0.2 m the hand is under the table top)
        T_low = T.copy()
        T_low[2, 3] += dz
        blocked = closure.opening_blocked(T_low, c, ignore_objects=("kettle",))
        worst = min(referee.distances(T_low, closure.shape_at(
            [s * sk for sk in c.stop_fractions]), far)[f][1]
            for s in np.arange(0.0, 1.0 + 1e-9, 0.02) for f, _, _ in FINGERS)
        if worst > FINGER_CLEARANCE_M + 1e-4:
            assert blocked == "", (dz, worst)
        if worst < FINGER_CLEARANCE_M - CREEP_STEP_M - 1e-4:
            assert "furniture/" in blocked, (dz, worst)
        verdicts.append(bool(blocked))
    assert verdicts[0] is False and any(verdicts)  # both cases were met


def test_the_closure_is_reported_by_the_reach_and_held_by_the_transport() -> None:
    """A direct kettle fetch: the reach's grasp closure is the hand the transport carries, and
    it is what the closure gives at the reached configuration."""
    from pregrasp_planner.kinematics.forward import GraspFrameFK
    from pregrasp_planner.task.pipeline import plan_fetch
    ctx = PlanningContext.from_scene("kettle_counter")
    plan = plan_fetch(ctx, "kettle", method="direct", theta_initial_rad=math.radians(120.0))
    assert plan.success, plan.failure
    reach, transport = plan.stage("reach"), plan.stage("transport")
    assert reach.hand_shape and reach.hand_shape == transport.hand_shape
    T = GraspFrameFK(ctx.wam.model).T_world_grasp(reach.path[-1])
    again = FingerClosure(ctx.wam, ctx.scene).close(
        T, "kettle", ctx.object("kettle").T_world_object(math.radians(120.0)))
    assert dict(again.hand_shape) == pytest.approx(reach.hand_shape, abs=1e-12)
    # the fingers stopped short of 'closed' on at least one finger: they met the kettle
    assert min(reach.hand_shape[p] for _, p, _ in FINGERS) < 1.75 - 1e-3


def test_bad_preshapes_are_refused_with_the_valid_names() -> None:
    ctx = PlanningContext.from_scene("kettle_counter")
    with pytest.raises(KeyError, match="valid"):
        FingerClosure(ctx.wam, ctx.scene, "open", "fist")
    with pytest.raises(ValueError, match="spread"):
        FingerClosure(ctx.wam, ctx.scene, "open", "spread_cage")
    with pytest.raises(KeyError, match="kettle"):
        FingerClosure(ctx.wam, ctx.scene).close(np.eye(4), "teapot")
