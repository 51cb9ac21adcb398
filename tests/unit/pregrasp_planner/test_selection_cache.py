"""The batched, cached transition selection (selection.orientations, selection.cache) against
the one-at-a-time evaluation from scratch (``select_transition(..., use_cache=False)``: every
orientation through ``evaluate_orientation`` on a context of its own, no cache).

Equal means equal: theta_t, q_t, and for every candidate its orientation, configurations,
grasps, costs, percentile, score, reason and counts, compared bit for bit, on a cold context
and on one warmed by other presented orientations, other configs and other destinations.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pregrasp_planner.context import PlanningContext
from pregrasp_planner.errors import PlanningCanceled, PlanningError
from pregrasp_planner.selection.cache import SelectionCache
from pregrasp_planner.selection.carry_travel import DestinationSolutions, j1_travel_rad
from pregrasp_planner.selection.orientations import grasp_poses_fast
from pregrasp_planner.selection.transition import (SelectionConfig, SelectionResult, grasp_poses,
                                                   sample_thetas, select_transition,
                                                   warm_selection_cache)
from wam_description.scene import load_scene


def _run(ctx: PlanningContext, obj: str, theta: float, config: SelectionConfig,
         destination: str | None, use_cache: bool) -> SelectionResult | PlanningError:
    try:
        return select_transition(ctx, obj, theta, config, destination=destination,
                                 use_cache=use_cache)
    except PlanningError as err:
        return err


def assert_same(got: SelectionResult | PlanningError, want: SelectionResult | PlanningError,
                counts: bool = False) -> None:
    """Bit-identical selections (or the same error); ``counts``: the work counts too."""
    assert type(got) is type(want)
    if isinstance(want, PlanningError):
        assert (got.code, got.reason, got.details) == (want.code, want.reason, want.details)
        return
    assert got.theta_initial_rad == want.theta_initial_rad
    assert got.theta_target_rad == want.theta_target_rad
    np.testing.assert_array_equal(got.target_configurations, want.target_configurations)
    np.testing.assert_array_equal(got.target_costs, want.target_costs)
    assert len(got.candidates) == len(want.candidates)
    for a, b in zip(got.candidates, want.candidates):
        assert (a.theta_rad, a.infeasible_reason, a.ik_solutions, a.dropped_for_carry) == \
            (b.theta_rad, b.infeasible_reason, b.ik_solutions, b.dropped_for_carry)
        assert (a.percentile_cost, a.score) == (b.percentile_cost, b.score) or \
            (math.isinf(a.score) and math.isinf(b.score))
        np.testing.assert_array_equal(a.configurations, b.configurations)
        np.testing.assert_array_equal(a.costs, b.costs)
        np.testing.assert_array_equal(a.grasp_indices, b.grasp_indices)
    if counts:
        assert got.counts == want.counts


def _presented(scene: str, obj: str) -> list[float]:
    """The scene's theta_i, two orientations of the 10 deg grid and one 3.7 deg off theta_i
    (all sharing the grid's orientations, each with its own) [rad]."""
    theta_i = load_scene(scene).objects[obj].theta_initial_rad
    grid = sample_thetas(theta_i, 10.0)
    return [theta_i, float(grid[7]), float(grid[20]), theta_i + math.radians(3.7)]


@pytest.mark.parametrize("scene", ["kettle_counter", "skillet_cabinet"])
def test_cached_selection_is_the_one_by_one_selection(scene: str) -> None:
    ctx, fresh = PlanningContext.from_scene(scene), PlanningContext.from_scene(scene)
    obj = ctx.scene.default_task.object
    first = True
    for destination in (None, ""):
        for theta in _presented(scene, obj):
            for method in ("pregrasp", "direct"):
                config = SelectionConfig(method=method)
                want = _run(fresh, obj, theta, config, destination, use_cache=False)
                got = _run(ctx, obj, theta, config, destination, use_cache=True)
                # The first query finds the cache empty: the same work, counted the same.
                assert_same(got, want, counts=first)
                first = False
    cache = ctx.selection_cache
    assert cache.hits > 0 and cache.misses > 0  # the sweep reused orientations
    # Warm: all of it again, answered from the cache.
    misses = cache.misses
    for theta in _presented(scene, obj):
        want = _run(fresh, obj, theta, SelectionConfig(), "", use_cache=False)
        assert_same(_run(ctx, obj, theta, SelectionConfig(), "", use_cache=True), want)
    assert cache.misses == misses
    assert len(fresh.selection_cache) == 0  # use_cache=False touches no cache


def test_config_fields_the_evaluation_reads_are_in_the_key_and_the_others_are_not() -> None:
    scene, obj = "skillet_counter", "skillet"
    ctx, fresh = PlanningContext.from_scene(scene), PlanningContext.from_scene(scene)
    theta = ctx.scene.objects[obj].theta_initial_rad
    select_transition(ctx, obj, theta)
    cache = ctx.selection_cache
    # Applied after the evaluation: answered from the cache, and still the reference.
    for config, destination in [(SelectionConfig(percentile=50.0), None),
                                (SelectionConfig(carry_travel_slack_rad=0.3), ""),
                                (SelectionConfig(carry_travel_slack_rad=math.inf), "")]:
        misses = cache.misses
        got = _run(ctx, obj, theta, config, destination, use_cache=True)
        assert cache.misses - misses <= 1  # only the destination table, the first time
        assert_same(got, _run(fresh, obj, theta, config, destination, use_cache=False))
    # Read by the evaluation: every orientation evaluated anew.
    for config in (SelectionConfig(grasps_per_region=4), SelectionConfig(ik_free_step_rad=0.15)):
        misses = cache.misses
        got = _run(ctx, obj, theta, config, None, use_cache=True)
        assert cache.misses - misses >= 36
        assert_same(got, _run(fresh, obj, theta, config, None, use_cache=False), counts=True)


def _with_second_kettle(pivot_xy: tuple[float, float]) -> PlanningContext:
    scene = load_scene("kettle_counter")
    kettle = scene.objects["kettle"]
    other = dataclasses.replace(kettle, name="kettle2",
                                pivot_xy_world=np.asarray(pivot_xy, dtype=float))
    return PlanningContext.from_scene(dataclasses.replace(
        scene, objects={**scene.objects, "kettle2": other}))


def test_moving_another_object_or_changing_the_preshape_misses_the_cache() -> None:
    ctx, fresh = _with_second_kettle((5.0, 5.0)), _with_second_kettle((5.0, 5.0))  # out of reach
    kettle = ctx.scene.objects["kettle"]
    theta = kettle.theta_initial_rad
    before = select_transition(ctx, "kettle", theta)
    # The second kettle 0.24 m beside the first (world -y): the first hits it at some
    # orientations, the hand at others.
    near = kettle.T_world_object(0.0).copy()
    near[1, 3] -= 0.24
    for c in (ctx.checker, fresh.checker):
        c.set_object_pose("kettle2", near)
    misses = ctx.selection_cache.misses
    moved = select_transition(ctx, "kettle", theta)
    assert ctx.selection_cache.misses - misses >= 36
    assert_same(moved, select_transition(fresh, "kettle", theta, use_cache=False), counts=True)
    assert sum(c.num_configurations for c in moved.candidates) != \
        sum(c.num_configurations for c in before.candidates)  # the move mattered
    # Another hand preshape (the rotation planner's 'cage') is another world too.
    for c in (ctx.checker, fresh.checker):
        c.set_hand_preshape("cage")
    misses = ctx.selection_cache.misses
    caged = _run(ctx, "kettle", theta, SelectionConfig(), None, use_cache=True)
    assert ctx.selection_cache.misses - misses >= 36
    assert_same(caged, _run(fresh, "kettle", theta, SelectionConfig(), None, use_cache=False))


def test_contexts_do_not_share_and_results_do_not_alias_the_cache() -> None:
    a, b = (PlanningContext.from_scene("kettle_counter") for _ in range(2))
    theta = a.scene.objects["kettle"].theta_initial_rad
    first = select_transition(a, "kettle", theta)
    assert a.selection_cache is not b.selection_cache and len(b.selection_cache) == 0
    for c in first.candidates:  # a caller scribbling on its result
        c.configurations[...] = 0.0
        c.costs[...] = 0.0
    first.target_configurations[...] = 0.0
    assert_same(select_transition(a, "kettle", theta),
                select_transition(b, "kettle", theta, use_cache=False))
    # Keys hold theta's bits: -0.0 (== 0.0; the direct method keeps it) is evaluated, not
    # looked up as 0.0.
    direct = SelectionConfig(method="direct")
    _run(a, "kettle", 0.0, direct, None, use_cache=True)
    misses = a.selection_cache.misses
    assert_same(_run(a, "kettle", -0.0, direct, None, use_cache=True),
                _run(b, "kettle", -0.0, direct, None, use_cache=False))
    assert a.selection_cache.misses == misses + 1


def test_a_tiny_budget_evicts_and_changes_nothing() -> None:
    ctx, fresh = (PlanningContext.from_scene("skillet_counter") for _ in range(2))
    object.__setattr__(ctx, "selection_cache", SelectionCache(budget_bytes=100_000))
    theta = ctx.scene.objects["skillet"].theta_initial_rad
    for _ in range(2):
        got = select_transition(ctx, "skillet", theta, destination="")
        assert ctx.selection_cache.nbytes <= 100_000
        assert_same(got, select_transition(fresh, "skillet", theta, destination="",
                                           use_cache=False))


def test_a_canceled_selection_leaves_nothing_that_changes_the_next() -> None:
    ctx, fresh = (PlanningContext.from_scene("kettle_counter") for _ in range(2))
    theta = ctx.scene.objects["kettle"].theta_initial_rad
    calls: list[float] = []
    with pytest.raises(PlanningCanceled):
        select_transition(ctx, "kettle", theta, should_stop=lambda: len(calls) >= 10,
                          progress=lambda f, s: calls.append(f))
    assert 0 < len(ctx.selection_cache)
    assert_same(select_transition(ctx, "kettle", theta),
                select_transition(fresh, "kettle", theta, use_cache=False))


def test_cached_grasp_frames_give_the_same_poses_bit_for_bit() -> None:
    ctx = PlanningContext.from_scene("watering_can_plant")
    obj = ctx.scene.default_task.object
    for theta in np.linspace(-math.pi, math.pi, 23):
        for k in (1, 3, 7):
            np.testing.assert_array_equal(grasp_poses_fast(ctx, obj, float(theta), k),
                                          grasp_poses(ctx, obj, float(theta), k))


def _j1_travel_exhaustive(Q: np.ndarray, grasps: np.ndarray,
                          sols: DestinationSolutions) -> np.ndarray:
    """The definition: min over destination solutions in the same shoulder (sign of J2) and
    elbow (J4 against the stretch) branch of |J1 change|."""
    travel = np.full(len(Q), math.inf)
    stretch = sols.elbow_stretch_rad
    for i, (q, g) in enumerate(zip(Q, grasps)):
        D = sols.configurations[g]
        same = ((D[:, 1] >= 0.0) == (q[1] >= 0.0)) & ((D[:, 3] >= stretch) == (q[3] >= stretch))
        if same.any():
            travel[i] = np.min(np.abs(D[same, 0] - q[0]))
    return travel


def test_j1_travel_by_sorted_lookup_is_the_exhaustive_minimum() -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        decimals = int(rng.integers(0, 3))  # coarse values: ties, J2 == 0, duplicates
        sols = DestinationSolutions(tuple(
            np.round(rng.normal(size=(int(rng.integers(0, 25)), 7)), decimals)
            for _ in range(int(rng.integers(1, 5)))), elbow_stretch_rad=float(rng.normal()))
        n = int(rng.integers(0, 40))
        Q = np.round(rng.normal(size=(n, 7)), decimals)
        grasps = rng.integers(0, len(sols.configurations), n)
        np.testing.assert_array_equal(j1_travel_rad(Q, grasps, sols),
                                      _j1_travel_exhaustive(Q, grasps, sols))


def test_cache_is_least_recently_used_within_its_budget() -> None:
    cache = SelectionCache(budget_bytes=100)
    cache.put("a", 1, 40)
    cache.put("b", 2, 40)
    assert cache.get("a") == 1  # b is now the least recently used
    cache.put("c", 3, 40)
    assert cache.get("b") is None and cache.get("a") == 1 and cache.get("c") == 3
    assert cache.nbytes == 80
    cache.put("huge", 4, 101)  # larger than the budget: returned, not kept
    assert cache.get("huge") is None and len(cache) == 2

    def cancel() -> tuple[int, int]:
        raise PlanningCanceled("selection")

    with pytest.raises(PlanningCanceled):
        cache.get_or_make("d", cancel)
    assert cache.get("d") is None
    assert cache.get_or_make("d", lambda: (5, 10)) == 5 and cache.get("d") == 5


def test_every_presentation_shares_the_fixed_grid() -> None:
    """sample_thetas: theta_i first, then each orientation of the fixed 10 deg grid once (bit
    for bit the same for every theta_i, so the cache finds them), none at theta_i itself."""
    grid = np.radians(np.arange(-180.0, 180.0, 10.0))
    for theta_i in (0.0, math.radians(30.0), math.radians(15.0), math.radians(-175.3), 3.0):
        thetas = sample_thetas(theta_i, 10.0)
        assert thetas[0] == theta_i
        rest = thetas[1:]
        on_grid = any(abs(math.remainder(theta_i - g, 2 * math.pi)) < 1e-9 for g in grid)
        assert len(rest) == (35 if on_grid else 36) == len(set(rest.tolist()))
        assert all(np.any(np.abs(grid - t) < 1e-12) for t in rest)
        assert all(abs(math.remainder(t - theta_i, 2 * math.pi)) > 1e-9 for t in rest)
        ahead = np.mod(rest - theta_i, 2 * math.pi)
        assert np.all(np.diff(ahead) > 0)  # in turning order from theta_i
    a, b = sample_thetas(0.3, 10.0), sample_thetas(-2.0, 10.0)
    assert set(a[1:].tolist()) == set(b[1:].tolist())  # the same bits: one cache entry each


def test_after_the_warm_up_a_presentation_evaluates_only_its_own_orientation() -> None:
    """warm_selection_cache (the transition selector does it at start-up) at the kettle's
    15 deg: a selection at another presentation, off the grid, finds the grid's 36
    orientations cached and equals the uncached selection; with the destination too."""
    ctx = PlanningContext.from_scene("kettle_counter")
    warm_selection_cache(ctx, "kettle", destination="")
    # The second time its own orientation is cached too.
    for destination, cached in ((None, 36), ("", 37)):
        got = select_transition(ctx, "kettle", math.radians(-101.2), destination=destination)
        assert got.counts["cached_orientations"] == cached
        want = select_transition(PlanningContext.from_scene("kettle_counter"), "kettle",
                                 math.radians(-101.2), destination=destination, use_cache=False)
        assert_same(got, want)
