"""The J1-travel filter of transition selection (pregrasp_planner.selection.carry_travel)."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pregrasp_planner.selection.carry_travel import (DestinationSolutions, destination_solutions,
                                           j1_travel_rad)
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.selection.transition import SelectionConfig, grasp_poses, select_transition

SCENE, OBJECT, THETA_I = "skillet_counter", "skillet", math.radians(30.0)


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return PlanningContext.from_scene(SCENE)


def test_travel_is_the_least_j1_change_within_the_shoulder_and_elbow_branch() -> None:
    # Grasp 0: solutions at J1 = 1.0 (J2 > 0), -2.0 (J2 < 0), 0.3 (J2 > 0 but the elbow
    # bent the other way: J4 = -1 against a stretch at 0); grasp 1: none.
    sols = DestinationSolutions((np.array([[1.0, 0.5, 0, 0.5, 0, 0, 0],
                                           [-2.0, -0.5, 0, 0.5, 0, 0, 0],
                                           [0.3, 0.5, 0, -1.0, 0, 0, 0]]), np.zeros((0, 7))),
                                elbow_stretch_rad=0.0)
    Q = np.array([[0.2, 0.1, 0, 0.2, 0, 0, 0],     # same branches as J1 = 1.0: 0.8 (not 0.1)
                  [0.2, -0.1, 0, 0.2, 0, 0, 0],    # same as J1 = -2.0: 2.2 (not 0.8)
                  [0.2, 0.1, 0, -0.2, 0, 0, 0],    # same as J1 = 0.3: 0.1
                  [0.2, 0.1, 0, 0.2, 0, 0, 0]])    # grasp 1 has no solution
    travel = j1_travel_rad(Q, np.array([0, 0, 0, 1]), sols)
    assert travel[:3] == pytest.approx([0.8, 2.2, 0.1])
    assert travel[3] == math.inf


def test_grasps_with_the_elbow_bent_the_other_way_are_dropped_on_the_skillet(ctx) -> None:
    """The evidence the elbow branch was added for: at 50-80 deg every skillet_counter grasp
    whose elbow is bent short of full stretch failed its transport; none is left in the
    selection's configurations there (those of the other branch are)."""
    from pregrasp_planner.kinematics.branches import elbow_stretch_rad
    stretch = elbow_stretch_rad(ctx.ik.params)
    paper = select_transition(ctx, OBJECT, THETA_I)
    filtered = select_transition(ctx, OBJECT, THETA_I, destination="")
    for a, b in zip(paper.candidates, filtered.candidates):
        if not 49.0 < math.degrees(a.theta_rad) % 360.0 < 81.0:
            continue
        assert np.any(a.configurations[:, 3] < stretch)  # the paper's set has them
        assert b.num_configurations > 0 and np.all(b.configurations[:, 3] >= stretch)


def test_destination_solutions_put_the_object_in_the_region(ctx) -> None:
    obj = ctx.scene.objects[OBJECT]
    dest = ctx.destination("")
    theta = 0.4
    poses = grasp_poses(ctx, OBJECT, theta, 3)
    sols = destination_solutions(ctx, OBJECT, "", poses, theta)
    assert len(sols.configurations) == len(poses)
    model, data = ctx.wam.model, ctx.wam.model.createData()
    fid = model.getFrameId("bh_grasp")
    T_world_object = obj.T_world_object(theta)
    for T_world_grasp, Q in zip(poses, sols.configurations):
        assert len(Q) > 0
        T_grasp_object = np.linalg.inv(T_world_grasp) @ T_world_object
        for q in Q[:: max(1, len(Q) // 10)]:  # FK, independent of the IK solver
            pin.framesForwardKinematics(model, data, q)
            T = data.oMf[fid].homogeneous @ T_grasp_object
            assert dest.region.contains(T, tol=1e-5)


def test_destination_solutions_are_those_where_the_held_object_fits() -> None:
    """Grid at d9a6347, watering_can_plant 180 deg seed 3: selection chose a grasp whose every
    placement at the plant collided. Against all IK solutions of the same destination grid:
    every kept solution is clear by python-fcl (a second collision implementation, no contact
    margin, so the kept are a subset of its clear ones), and the grasp the fcl check finds no
    clear placement for keeps none (then no J1 travel: it is not counted as carry-able)."""
    from pregrasp_planner.collision.held import held_object_in_grasp
    from pregrasp_planner.planners.transport.goals import clear_of_surface

    ctx = PlanningContext.from_scene("watering_can_plant")
    name = "watering_can"
    obj, dest = ctx.object(name), ctx.destination("")
    poses = grasp_poses(ctx, name, 0.0, 3)
    sols = destination_solutions(ctx, name, "", poses, 0.0)
    D = clear_of_surface(ctx, dest, dest.region.grid(3))
    checker = ctx.holding_checker  # the 'closed' hand, as destination_solutions checks
    none_clear = 0
    for T_world_grasp, kept in zip(poses, sols.configurations):
        T_object_grasp = np.linalg.inv(obj.T_world_object(0.0)) @ T_world_grasp
        Q = np.concatenate([np.zeros((0, 7))] + [
            s for s in ctx.ik.solve_batch(D @ T_object_grasp, free_step_rad=0.2) if len(s)])
        held = held_object_in_grasp(ctx.scene, obj, np.linalg.inv(T_object_grasp))
        fcl_clear = np.array([checker.is_valid_fcl(q, held=held, carried=True) for q in Q])
        assert len(kept) < len(Q)  # some placements collide at every grasp of this scene
        rows = {tuple(np.round(q, 12)) for q in Q[fcl_clear]}
        assert all(tuple(np.round(q, 12)) in rows for q in kept)
        if not fcl_clear.any():
            none_clear += 1
            assert len(kept) == 0
    assert none_clear > 0
    no_clear = [g for g, kept in enumerate(sols.configurations) if len(kept) == 0]
    travel = j1_travel_rad(np.array([[1.5, 0.5, 0, 1.5, 0, 0, 0]]), np.array(no_clear[:1]), sols)
    assert travel[0] == math.inf


def test_filter_keeps_a_subset_within_the_slack_and_drops_the_far_twins(ctx) -> None:
    paper = select_transition(ctx, OBJECT, THETA_I)
    filtered = select_transition(ctx, OBJECT, THETA_I, destination="")
    slack = SelectionConfig().carry_travel_slack_rad
    sols = destination_solutions(ctx, OBJECT, "", grasp_poses(ctx, OBJECT, 0.0, 3), 0.0)
    dropped_any = False
    for a, b in zip(paper.candidates, filtered.candidates):
        assert a.theta_rad == b.theta_rad
        assert b.num_configurations + b.dropped_for_carry == a.num_configurations
        assert a.dropped_for_carry == 0
        if b.num_configurations == 0:
            continue
        rows = {tuple(np.round(q, 12)) for q in a.configurations}
        assert all(tuple(np.round(q, 12)) in rows for q in b.configurations)
        # Travel of every configuration at theta, recomputed from the paper's set.
        all_travel = j1_travel_rad(a.configurations, a.grasp_indices, sols)
        kept_travel = j1_travel_rad(b.configurations, b.grasp_indices, sols)
        assert np.all(kept_travel <= all_travel.min() + slack + 1e-12)
        dropped_any |= b.dropped_for_carry > 0
    assert dropped_any
    # The case that motivated it: at this theta_i the paper's q_t mixes both shoulder
    # families and the twin needs ~4 rad of J1; none of that is left after filtering.
    t_paper = j1_travel_rad(paper.target.configurations, paper.target.grasp_indices, sols)
    t_kept = j1_travel_rad(filtered.target.configurations, filtered.target.grasp_indices, sols)
    assert t_paper.max() > 3.0 and t_kept.max() < 2.5


def test_infinite_slack_is_the_papers_selection(ctx) -> None:
    paper = select_transition(ctx, OBJECT, THETA_I)
    off = select_transition(ctx, OBJECT, THETA_I, SelectionConfig(carry_travel_slack_rad=math.inf),
                            destination="")
    assert off.theta_target_rad == paper.theta_target_rad
    assert np.array_equal(off.target_configurations, paper.target_configurations)
