"""The hand's sweep between preshapes (collision.hand_sweep, issue 13.2) against a second
implementation: python-fcl at every 0.005 rad of finger motion; and the rotation's use of it
(a caging start is one where the open hand can close to the cage without sweeping through
anything)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.collision.hand_sweep import HandSweep, hand_shape_between
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.planners.rotation.caging import CAGE_PRESHAPE
from pregrasp_planner.planners.rotation.config import RotationConfig
from pregrasp_planner.planners.rotation.steps import RELEASE_PRESHAPE, RotationSteps, rotation_world
from wam_description.models import wam_parameters

THETA_I = math.radians(25.0)  # skillet_cabinet's presented orientation
FINE_RAD = 0.005


@pytest.fixture(scope="module")
def ctx() -> PlanningContext:
    return PlanningContext.from_scene("skillet_cabinet")


def _fcl_sweep_hits(ctx: PlanningContext, q: np.ndarray, start: str, end: str,
                    T_world_object: np.ndarray) -> list[tuple[float, tuple[str, str]]]:
    """Every FINE_RAD shape of the sweep that python-fcl finds in contact (exact, no margin)."""
    hits = []
    for s, chk in _fine_checkers(ctx, start, end):
        chk.set_object_pose("skillet", T_world_object)
        pair = chk.first_collision(q)
        if pair is not None:
            hits.append((s, pair))
    return hits


_FINE: dict[tuple[str, str], list[tuple[float, CollisionChecker]]] = {}


def _fine_checkers(ctx: PlanningContext, start: str, end: str
                   ) -> list[tuple[float, CollisionChecker]]:
    """A checker per FINE_RAD shape of the sweep (built once per pair: ~30 ms each)."""
    if (start, end) not in _FINE:
        a, b = wam_parameters.HAND_PRESHAPES[start], wam_parameters.HAND_PRESHAPES[end]
        n = math.ceil(max(abs(b[k] - a[k]) for k in a) / FINE_RAD)
        _FINE[(start, end)] = [(i / n, CollisionChecker(ctx.wam, ctx.scene,
                                                        hand_shape_between(start, end, i / n)))
                               for i in range(n + 1)]
    return _FINE[(start, end)]


def test_shapes_between_are_the_straight_line_in_joint_space() -> None:
    a, b = (wam_parameters.HAND_PRESHAPES[p] for p in ("open", "closed"))
    assert hand_shape_between("open", "closed", 0.0) == dict(a)
    assert hand_shape_between("open", "closed", 1.0) == pytest.approx(dict(b))
    mid = hand_shape_between("open", "closed", 0.25)
    assert mid == pytest.approx({k: 0.75 * a[k] + 0.25 * b[k] for k in a})
    with pytest.raises(KeyError, match="unknown hand preshape 'fist'"):
        HandSweep(None, None, "open", "fist")  # type: ignore[arg-type]


def _caging_states(ctx: PlanningContext, preshape: str, count: int
                   ) -> tuple[RotationSteps, list[np.ndarray]]:
    """Up to ``count`` caging configurations at THETA_I whose caged state and open hand are
    both collision-free (the sweep between them is what is left to decide: here the one to the
    flat open hand, the widest the fingers sweep)."""
    obj = ctx.object("skillet")
    world = rotation_world(ctx)
    cfg = RotationConfig()
    steps = RotationSteps(ctx, obj, world.caging_set(ctx, obj, cfg.caging, preshape=preshape),
                          cfg, world)
    chk = CollisionChecker(ctx.wam, ctx.scene, RELEASE_PRESHAPE)  # the flat open hand
    out = []
    for k in steps.grasp_order(THETA_I, ctx.wam.q_home):
        T = steps.pose(THETA_I, int(k))
        for q in ctx.ik.solve(T, q_seed=ctx.wam.q_home, free_step_rad=cfg.ik_free_step_rad):
            if steps.state_valid(q, THETA_I):
                chk.set_object_pose("skillet", obj.T_world_object(THETA_I))
                if chk.is_valid(q):
                    out.append(q)
                    break
        if len(out) == count:
            break
    return steps, out


def test_a_blocked_sweep_is_one_fcl_finds_in_contact_and_a_clear_one_is_not(ctx) -> None:
    # The skillet's handle lies 6-7 cm over the table: palm down, the curling fingers reach
    # below their final tips on the way, into the table top at some caging poses and not others.
    T_wo = ctx.object("skillet").T_world_object(THETA_I)
    verdicts = {}
    for preshape in (CAGE_PRESHAPE, "spread_cage"):
        _, states = _caging_states(ctx, preshape, 6)
        sweep = ctx.hand_sweep(preshape, RELEASE_PRESHAPE)
        sweep.set_object_pose("skillet", T_wo)
        for q in states:
            clear = sweep.clear(q)
            hits = _fcl_sweep_hits(ctx, q, RELEASE_PRESHAPE, preshape, T_wo)
            verdicts.setdefault(preshape, []).append(clear)
            if clear:  # nothing in contact anywhere along the sweep, at 10 x the resolution
                assert hits == [], (preshape, hits[:3])
            else:  # a real contact, between the ends (both ends were checked free)
                assert hits and all(0.0 < s < 1.0 for s, _ in hits), (preshape, hits[:3])
                assert any("bh_link" in a or "bh_link" in b for _, (a, b) in hits)
    every = verdicts[CAGE_PRESHAPE] + verdicts["spread_cage"]
    assert any(every) and not all(every), "expected both clear and blocked sweeps"


def test_every_rotation_start_lets_the_open_hand_close_to_its_cage(ctx) -> None:
    from pregrasp_planner.planners.rotation.planner import plan_caging_rotation

    result = plan_caging_rotation(ctx, "skillet", THETA_I, math.radians(65.0), seed=0)
    T_i = ctx.object("skillet").T_world_object(THETA_I)
    T_t = ctx.object("skillet").T_world_object(float(result.object_thetas[-1]))
    # In from the approach's shape at the start, out to the open hand at the end.
    for q, T_wo, shape in ((result.path[0], T_i, result.approach_preshape),
                           (result.path[-1], T_t, RELEASE_PRESHAPE)):
        assert _fcl_sweep_hits(ctx, q, shape, result.hand_preshape, T_wo) == []


def test_a_sweep_checks_each_shape_once_per_call(ctx, monkeypatch) -> None:
    """The quick pass over a few shapes and the full pass ask for the same shapes; each is
    checked once per call (the verdicts themselves are the previous test's)."""
    T_wo = ctx.object("skillet").T_world_object(THETA_I)
    _, states = _caging_states(ctx, CAGE_PRESHAPE, 6)
    sweep = HandSweep(ctx.wam, ctx.scene, CAGE_PRESHAPE, RELEASE_PRESHAPE)
    sweep.set_object_pose("skillet", T_wo)
    calls: list[int] = []
    is_valid = CollisionChecker.is_valid

    def counting(self, q, *args, **kwargs):
        calls.append(id(self))
        return is_valid(self, q, *args, **kwargs)

    monkeypatch.setattr(CollisionChecker, "is_valid", counting)
    longest = 0
    for q in states:
        calls.clear()
        sweep.clear(q)
        assert len(calls) == len(set(calls)), "a shape was checked twice in one call"
        longest = max(longest, len(calls))
    assert longest > 5  # some sweep went past the quick pass's five shapes
