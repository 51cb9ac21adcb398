"""The one fetch sequence (pregrasp_planner.task.sequence) and its rules, with fake stages (no
planners): which rotation failures fall back to the direct grasp, which reach failures are
retried, the first reach's time limit; and that the orchestrator runs this same sequence."""
from __future__ import annotations

import inspect
from dataclasses import dataclass, field

import numpy as np
import pytest

from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.task import sequence
from pregrasp_planner.task.rules import (REACH_RETRY_CODES, ROTATION_FALLBACK_CODES,
                                         SAME_ANGLE_TOL_RAD, TRANSPORT_REGRASP_CODES,
                                         direct_configurations)
from pregrasp_planner.task.sequence import FetchRequest, FetchStages, run_fetch, run_sync

THETA_I, THETA_T = 0.25, 1.5  # rad
Q_T = np.full((2, 7), 0.1)  # q_t(theta_t)
Q_I = np.array([[0.2] * 7, [0.3] * 7, [0.4] * 7])  # the samples at theta_i, the last too costly
REQUEST = FetchRequest("pregrasp", THETA_I, reach_time_limit_s=60.0, target_reach_time_limit_s=10.0)
ALLOWED = {ErrorCode.NOT_CAGEABLE, ErrorCode.EXPANSIONS_EXHAUSTED, ErrorCode.PLANNING_FAILED,
           ErrorCode.GOAL_UNREACHABLE, ErrorCode.GOAL_IN_COLLISION, ErrorCode.NO_IK_SOLUTION,
           ErrorCode.ALL_IK_IN_COLLISION, ErrorCode.START_IN_COLLISION, ErrorCode.TIMEOUT}


@dataclass(frozen=True)
class _Samples:
    theta_rad: float
    configurations: np.ndarray
    costs: np.ndarray
    percentile_cost: float


@dataclass(frozen=True)
class _Selection:
    theta_target_rad: float
    target_configurations: np.ndarray
    candidates: tuple[_Samples, ...]


def _selection(theta_t: float = THETA_T, q_i: np.ndarray = Q_I) -> _Selection:
    costs = np.array([1.0, 2.0, 3.0])[:len(q_i)]
    return _Selection(theta_t, Q_T, (
        _Samples(THETA_T, Q_T, np.array([1.0, 1.0]), 1.0),
        _Samples(THETA_I + 2 * np.pi, q_i, costs, 2.0)))  # theta_i, one turn on


@dataclass
class FakeStages:
    """Records every call; fails the named stages with the given codes."""

    selection: _Selection = field(default_factory=_selection)
    rotation_code: ErrorCode | None = None
    reach_codes: list[ErrorCode] = field(default_factory=list)
    rotation_end_error_rad: float = 0.0  # where the executed rotation leaves the object
    start_code: ErrorCode | None = None  # the start check refuses the arm's start
    transport_codes: list[ErrorCode] = field(default_factory=list)  # its plans fail in turn
    calls: list[tuple] = field(default_factory=list)

    async def check_start(self) -> None:
        if self.start_code is not None:
            raise PlanningError("start", self.start_code, "fake")

    async def select(self) -> _Selection:
        self.calls.append(("select",))
        return self.selection

    async def plan_rotation(self, theta_initial_rad: float, theta_target_rad: float,
                            approach_time_limit_s: float) -> str:
        self.calls.append(("plan_rotation", theta_initial_rad, theta_target_rad,
                           approach_time_limit_s))
        if self.rotation_code is not None:
            raise PlanningError("rotation", self.rotation_code, "fake")
        return "rotation plan"

    async def rotation_fell_back(self, failure: PlanningError) -> None:
        self.calls.append(("fell_back", failure.code))

    async def plan_reach(self, goals, object_theta_rad, time_limit_s, retry_of=None,
                         avoid=None) -> str:
        call = ("plan_reach", goals, object_theta_rad, time_limit_s,
                None if retry_of is None else retry_of.code)
        self.calls.append(call if avoid is None else call + (avoid,))
        if self.reach_codes:
            raise PlanningError("reach", self.reach_codes.pop(0), "fake")
        return "reach plan" if avoid is None else f"reach plan avoiding ({avoid})"

    async def plan_transport(self, object_theta_rad: float, reach: str) -> str:
        self.calls.append(("plan_transport", object_theta_rad, reach))
        if self.transport_codes:
            raise PlanningError("transport", self.transport_codes.pop(0), "fake")
        return "transport plan"

    async def execute(self, stage, plan) -> None:
        self.calls.append(("execute", stage, plan))

    async def object_theta_now(self, planned_theta_rad: float) -> float:
        return planned_theta_rad + self.rotation_end_error_rad

    async def grasp(self) -> None:
        self.calls.append(("grasp",))

    async def release(self) -> None:
        self.calls.append(("release",))


def _names(stages: FakeStages) -> list[str]:
    return [c[0] if c[0] != "execute" else f"execute {c[1]}" for c in stages.calls]


def test_the_allow_list_is_the_documented_one() -> None:
    assert ROTATION_FALLBACK_CODES == ALLOWED
    assert not ROTATION_FALLBACK_CODES & {ErrorCode.CANCELED, ErrorCode.INVALID_GOAL,
                                          ErrorCode.INTERNAL_ERROR, ErrorCode.NODE_UNAVAILABLE}


@pytest.mark.parametrize("method", ["pregrasp", "direct"])
def test_a_start_the_check_refuses_ends_the_fetch_before_anything_is_planned(method) -> None:
    """Issue 15: a start in collision was refused by the reach, after selection and rotation
    had been planned (7.35 s); the start check runs first, for both methods."""
    stages = FakeStages(start_code=ErrorCode.START_IN_COLLISION)
    outcome = run_sync(run_fetch(stages, FetchRequest(method, THETA_I, 60.0, 10.0)))
    assert outcome.failure.code == ErrorCode.START_IN_COLLISION
    assert outcome.failure.stage == "start" and stages.calls == []


def test_a_rotation_runs_before_the_reach_to_q_t() -> None:
    stages = FakeStages()
    outcome = run_sync(run_fetch(stages, REQUEST))
    assert outcome.failure is None and outcome.rotation_used and not outcome.rotation_fell_back
    assert outcome.theta_target_rad == THETA_T
    assert _names(stages) == ["select", "plan_rotation", "execute rotation", "plan_reach",
                              "plan_transport", "execute reach", "grasp", "execute transport",
                              "release"]
    assert stages.calls[1] == ("plan_rotation", THETA_I, THETA_T, 10.0)  # a fallback follows
    reach = stages.calls[3]
    assert reach[1] is Q_T and reach[2] == THETA_T and reach[3] == 10.0  # the short first try
    assert stages.calls[4] == ("plan_transport", THETA_T, "reach plan")  # from its goal


@pytest.mark.parametrize("method", ["pregrasp", "direct"])
@pytest.mark.parametrize("code", [c for c in ErrorCode if c != ErrorCode.SUCCESS])
def test_a_transport_that_fails_ends_the_fetch_before_the_reach_moves(method, code) -> None:
    """Grid at d9a6347: 20 trials reached a grasp the object could not be lifted from or
    placed with, and failed after the reach had been executed. Whatever the transport's
    failure (refused twice, where a re-plan follows), nothing is executed after the
    rotation."""
    stages = FakeStages(transport_codes=[code, code])
    outcome = run_sync(run_fetch(stages, FetchRequest(method, THETA_I, 60.0, 10.0)))
    assert outcome.failure.stage == "transport" and outcome.failure.code == code
    assert "execute reach" not in _names(stages) and "grasp" not in _names(stages)
    assert _names(stages)[-1] == "plan_transport"


@pytest.mark.parametrize("method", ["pregrasp", "direct"])
@pytest.mark.parametrize("code", [c for c in ErrorCode if c != ErrorCode.SUCCESS])
def test_a_refused_grasp_replans_the_reach_once_to_the_region_without_it(method, code) -> None:
    """Only the transport's proofs that the reached grasp cannot be carried (the lift blocked,
    no clear placement) re-plan the reach: to the whole grasp region at that orientation, the
    reach's full limit, the refused reach's grasp to avoid."""
    stages = FakeStages(transport_codes=[code])
    outcome = run_sync(run_fetch(stages, FetchRequest(method, THETA_I, 60.0, 10.0)))
    theta = THETA_T if method == "pregrasp" else THETA_I
    if code in TRANSPORT_REGRASP_CODES:
        assert outcome.failure is None and outcome.transport_refusal.code == code
        reaches = [c for c in stages.calls if c[0] == "plan_reach"]
        assert reaches[-1] == ("plan_reach", None, theta, 60.0, code, "reach plan")
        assert _names(stages)[-6:] == ["plan_reach", "plan_transport", "execute reach", "grasp",
                                       "execute transport", "release"]
        assert stages.calls[-6:-4] == [
            reaches[-1], ("plan_transport", theta, "reach plan avoiding (reach plan)")]
        assert ("execute", "reach", "reach plan avoiding (reach plan)") in stages.calls
    else:
        assert outcome.failure.code == code and outcome.transport_refusal is None
        assert len([c for c in stages.calls if c[0] == "plan_reach"]) == 1


def test_the_regrasp_codes_are_the_documented_ones() -> None:
    assert TRANSPORT_REGRASP_CODES == {ErrorCode.START_IN_COLLISION, ErrorCode.GOAL_IN_COLLISION}


def test_after_a_rotation_that_ends_off_theta_t_reach_and_transport_plan_for_the_object() -> None:
    # Issue 13.3: an object left 1.2 deg short. q_t grasps it at theta_t, so the reach goes to
    # the grasp region at the measured angle, and the transport carries it from there.
    short = -np.radians(1.2)
    stages = FakeStages(rotation_end_error_rad=short)
    outcome = run_sync(run_fetch(stages, REQUEST))
    assert outcome.failure is None and outcome.rotation_used
    assert outcome.theta_target_rad == pytest.approx(THETA_T + short)
    reach = next(c for c in stages.calls if c[0] == "plan_reach")
    assert reach[1] is None and reach[2] == pytest.approx(THETA_T + short) and reach[3] == 60.0
    transport = next(c for c in stages.calls if c[0] == "plan_transport")
    assert transport[1] == pytest.approx(THETA_T + short)


@pytest.mark.parametrize("code", [c for c in ErrorCode if c != ErrorCode.SUCCESS])
def test_the_rotation_falls_back_only_on_the_allow_listed_failures(code) -> None:
    stages = FakeStages(rotation_code=code)
    outcome = run_sync(run_fetch(stages, REQUEST))
    if code in ALLOWED:
        assert outcome.failure is None and outcome.rotation_fell_back
        assert outcome.rotation_failure.code == code and not outcome.rotation_used
        assert outcome.theta_target_rad == THETA_I
        assert _names(stages)[:4] == ["select", "plan_rotation", "fell_back", "plan_reach"]
        goals, theta = stages.calls[3][1], stages.calls[3][2]
        np.testing.assert_array_equal(goals, Q_I[:2])  # q_t(theta_i): cost <= percentile
        assert theta == THETA_I
    else:
        assert outcome.failure is not None and outcome.failure.code == code
        assert outcome.failure.stage == "rotation" and not outcome.rotation_fell_back
        assert _names(stages) == ["select", "plan_rotation"]


def test_a_fallback_with_no_configuration_at_theta_i_reaches_the_grasp_region_as_direct() -> None:
    """The direct method's reach (whole region at theta_i, full limit), so a failed rotation
    never ends a fetch the baseline would plan."""
    stages = FakeStages(selection=_selection(q_i=np.zeros((0, 7))),
                        rotation_code=ErrorCode.NOT_CAGEABLE)
    outcome = run_sync(run_fetch(stages, REQUEST))
    assert outcome.failure is None and outcome.rotation_fell_back
    assert outcome.rotation_failure.code == ErrorCode.NOT_CAGEABLE
    reaches = [c for c in stages.calls if c[0] == "plan_reach"]
    assert reaches == [("plan_reach", None, THETA_I, 60.0, None)]
    assert outcome.theta_target_rad == THETA_I and not outcome.reach_widened
    # and when that reach fails too, the fetch fails with the reach's code, the rotation's kept
    stages = FakeStages(selection=_selection(q_i=np.zeros((0, 7))),
                        rotation_code=ErrorCode.NOT_CAGEABLE,
                        reach_codes=[ErrorCode.PLANNING_FAILED])
    outcome = run_sync(run_fetch(stages, REQUEST))
    assert outcome.failure.stage == "reach" and outcome.failure.code == ErrorCode.PLANNING_FAILED
    assert outcome.rotation_failure.code == ErrorCode.NOT_CAGEABLE
    assert len([c for c in stages.calls if c[0] == "plan_reach"]) == 1


def test_no_rotation_when_theta_t_is_theta_i() -> None:
    stages = FakeStages(selection=_selection(theta_t=THETA_I + 0.5 * SAME_ANGLE_TOL_RAD))
    outcome = run_sync(run_fetch(stages, REQUEST))
    assert outcome.failure is None and not outcome.rotation_used
    assert "plan_rotation" not in _names(stages)
    assert stages.calls[1][1] is Q_T


@pytest.mark.parametrize("code", [c for c in ErrorCode if c != ErrorCode.SUCCESS])
def test_the_reach_to_q_t_is_retried_to_the_grasp_region_only_on_the_retry_codes(code) -> None:
    stages = FakeStages(reach_codes=[code])
    outcome = run_sync(run_fetch(stages, REQUEST))
    reaches = [c for c in stages.calls if c[0] == "plan_reach"]
    if code in REACH_RETRY_CODES:
        assert outcome.failure is None and outcome.reach_widened
        assert reaches[1] == ("plan_reach", None, THETA_T, 60.0, code)  # region, full limit
    else:
        assert outcome.failure.code == code and not outcome.reach_widened
        assert len(reaches) == 1


def test_the_direct_method_reaches_the_region_once_with_the_full_limit() -> None:
    stages = FakeStages(reach_codes=[ErrorCode.PLANNING_FAILED])
    outcome = run_sync(run_fetch(stages, FetchRequest("direct", THETA_I, 60.0, 10.0)))
    assert outcome.failure.code == ErrorCode.PLANNING_FAILED and outcome.selection is None
    assert stages.calls == [("plan_reach", None, THETA_I, 60.0, None)]


def test_direct_configurations_are_the_samples_at_that_angle_up_to_the_percentile() -> None:
    candidates = _selection().candidates
    np.testing.assert_array_equal(direct_configurations(candidates, THETA_I), Q_I[:2])
    assert direct_configurations(candidates, THETA_I + 1e-3).shape == (0, 7)


def test_run_sync_refuses_a_stage_that_suspends() -> None:
    class Suspends(FakeStages):
        async def select(self):
            import asyncio
            await asyncio.sleep(0)

    with pytest.raises(RuntimeError, match="suspended"):
        run_sync(run_fetch(Suspends(), REQUEST))


def test_the_library_and_the_orchestrator_run_this_one_sequence() -> None:
    pytest.importorskip("rclpy")
    from pregrasp_planner.nodes import fetch_run
    from pregrasp_planner.task import pipeline

    assert fetch_run.run_fetch is sequence.run_fetch
    assert pipeline.run_fetch is sequence.run_fetch
    protocol = {n for n, f in inspect.getmembers(FetchStages, inspect.iscoroutinefunction)}
    assert len(protocol) == 10
    for implementation in (fetch_run.FetchRun, pipeline._LibraryStages):
        for name in protocol:
            assert inspect.iscoroutinefunction(getattr(implementation, name)), name
    # Neither side keeps a rule of its own.
    for module in (fetch_run, pipeline):
        source = inspect.getsource(module)
        assert "CODES" not in source and "_wrap" not in source
