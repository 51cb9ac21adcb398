"""The fetch sequence, written once (MoveIt Task Constructor's idea: a task as stages, the
fallback a container around them):

    pregrasp:  start check -> selection -> [rotation (approach + caging rotation), falling
               back to a direct grasp at theta_i (q_t(theta_i), or the whole grasp region when
               the selection has none)] -> reach to q_t (retried to the whole grasp region)
               -> grasp -> transport -> release
    direct:    start check -> reach to the whole grasp region at theta_i -> grasp ->
               transport -> release

The transport is planned from the reach's goal before the reach is executed (as MoveIt Task
Constructor plans a task's stages before any runs): a grasp from which the object cannot be
lifted, or that puts it nowhere clear at the destination, is refused with the arm still where
the reach started, and the reach is re-planned once to the whole grasp region with that grasp
left out (our addition, for both methods).

`run_fetch` runs it against any `FetchStages`: the library's stages plan only
(`task.pipeline.plan_fetch`, driven by `run_sync`), the orchestrator node's call the planner
actions and execute on the simulator. Which failures fall back or are retried is in
`task.rules`.
"""
from __future__ import annotations

from collections.abc import Coroutine, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol, TypeVar

import numpy as np

from pregrasp_planner.errors import PlanningError
from pregrasp_planner.task.rules import (REACH_RETRY_CODES, ROTATION_FALLBACK_CODES,
                                         TRANSPORT_REGRASP_CODES, OrientationSamples,
                                         direct_configurations, same_angle)

Method = Literal["pregrasp", "direct"]
#: The stages whose plan the sequence hands back to `FetchStages.execute`.
PlannedStage = Literal["rotation", "reach", "transport"]
T = TypeVar("T")


class Selection(Protocol):
    """What the sequence needs of a transition selection (Section IV)."""

    @property
    def theta_target_rad(self) -> float: ...
    @property
    def target_configurations(self) -> np.ndarray: ...  # q_t(theta_t), (m, 7) [rad]
    @property
    def candidates(self) -> Sequence[OrientationSamples]: ...


class FetchStages(Protocol):
    """One way of carrying out the stages. Every method raises `PlanningError` on failure.

    The plan_* methods only plan; `execute` then carries a plan out (the library records it
    and moves its start configuration along; the orchestrator runs it on the simulator), so a
    fallback or a retry never follows a failure of something already done.
    """

    async def check_start(self) -> None:
        """Refuse an arm start no fetch can begin from (:mod:`.start_check`), before anything
        is planned."""

    async def select(self) -> Selection: ...
    async def plan_rotation(self, theta_initial_rad: float, theta_target_rad: float,
                            approach_time_limit_s: float) -> Any:
        """Approach to the first caging grasp (within ``approach_time_limit_s``) plus the
        caging rotation."""
    async def rotation_fell_back(self, failure: PlanningError) -> None:
        """Told that the rotation failed with `failure` and the direct grasp follows."""
    async def plan_reach(self, goals: np.ndarray | None, object_theta_rad: float,
                         time_limit_s: float, retry_of: PlanningError | None = None,
                         avoid: Any = None) -> Any:
        """Reach to the (k, 7) goals [rad], or to the whole grasp region when None;
        `retry_of` is the failure this reach is re-planned after (of the first reach, or of
        the transport from the grasp of `avoid`, a reach plan whose grasp no goal may
        repeat)."""
    async def plan_transport(self, object_theta_rad: float, reach: Any) -> Any:
        """The upright transport from the end of ``reach``, a reach plan not yet executed."""
    async def execute(self, stage: PlannedStage, plan: Any) -> None: ...
    async def object_theta_now(self, planned_theta_rad: float) -> float:
        """The object's yaw [rad] after the rotation executed: measured where the stages
        run on a robot (the simulator's /objects), the plan's end where they only plan."""
    async def grasp(self) -> None: ...
    async def release(self) -> None: ...


@dataclass(frozen=True)
class FetchRequest:
    """What to fetch and the reach's time limits [s]: the approach to the rotation's first
    caging grasp, and the first reach to q_t when it can still be retried to the whole grasp
    region, get min(reach_time_limit_s, target_reach_time_limit_s) (a fallback follows their
    failure); every other reach reach_time_limit_s."""

    method: Method
    theta_initial_rad: float
    reach_time_limit_s: float
    target_reach_time_limit_s: float


@dataclass
class FetchOutcome:
    """How far a fetch got; `failure` is None exactly when it succeeded.

    Attributes:
        theta_target_rad: orientation the object is grasped at [rad].
        rotation_failure: why the rotation failed when it fell back to the direct grasp.
        reach_widened: the reach to q_t failed and was retried to the whole grasp region.
        transport_refusal: why the transport refused the first reach's grasp, when the reach
            was re-planned without it.
    """

    theta_target_rad: float
    selection: Selection | None = None
    rotation_used: bool = False
    rotation_failure: PlanningError | None = None
    reach_widened: bool = False
    transport_refusal: PlanningError | None = None
    failure: PlanningError | None = None

    @property
    def rotation_fell_back(self) -> bool:
        return self.rotation_failure is not None


async def run_fetch(stages: FetchStages, request: FetchRequest) -> FetchOutcome:
    """Run the whole fetch; a `PlanningError` of any stage ends it and is returned in the
    outcome (anything else propagates)."""
    outcome = FetchOutcome(theta_target_rad=request.theta_initial_rad)
    try:
        await stages.check_start()
        goals = None
        if request.method == "pregrasp":
            goals = await _select_and_rotate(stages, request, outcome)
        reach, transport = await _plan_reach_and_transport(stages, request, outcome, goals)
        await stages.execute("reach", reach)
        await stages.grasp()
        await stages.execute("transport", transport)
        await stages.release()
    except PlanningError as err:
        outcome.failure = err
    return outcome


async def _select_and_rotate(stages: FetchStages, request: FetchRequest,
                             outcome: FetchOutcome) -> np.ndarray | None:
    """Selection, then the rotation to theta_t unless theta_t = theta_i; returns the reach's
    goals: q_t(theta_t), or q_t(theta_i) of the same selection after a fallback, or None (the
    grasp region) when the object ended the rotation measurably off theta_t or the fallback
    finds no q_t(theta_i)."""
    selection = await stages.select()
    outcome.selection = selection
    theta_i, theta_t = request.theta_initial_rad, selection.theta_target_rad
    if same_angle(theta_t, theta_i):
        return selection.target_configurations
    try:
        # The approach's failure falls back to the direct grasp, so it is cut short like the
        # first reach to q_t (task.rules.TARGET_REACH_TIME_LIMIT_S).
        rotation = await stages.plan_rotation(
            theta_i, theta_t, min(request.reach_time_limit_s, request.target_reach_time_limit_s))
    except PlanningError as err:
        if err.code not in ROTATION_FALLBACK_CODES:
            raise
        outcome.rotation_failure = err
        await stages.rotation_fell_back(err)
        goals = direct_configurations(selection.candidates, theta_i)
        # The selection's grid (a few grasps per region) can have no configuration at theta_i
        # where the region's other grasps have some: then the fallback is the direct method's
        # reach to the whole grasp region, so that a failed rotation never does worse than
        # the baseline (our addition to Section V-A's fallback, like the reach's retry).
        return goals if len(goals) else None
    await stages.execute("rotation", rotation)
    outcome.rotation_used = True
    # Reach and transport plan for where the object is, not where the rotation meant it to be.
    theta_now = await stages.object_theta_now(theta_t)
    outcome.theta_target_rad = theta_now
    if not same_angle(theta_now, theta_t):
        return None  # q_t grasps the object at theta_t: use the grasp region where it is
    return selection.target_configurations


async def _plan_reach_and_transport(stages: FetchStages, request: FetchRequest,
                                    outcome: FetchOutcome, goals: np.ndarray | None
                                    ) -> tuple[Any, Any]:
    """The reach and, from its goal, the transport, neither executed yet. In the grid at
    d9a6347, 20 of 1440 trials reached a grasp whose lift was blocked (START_IN_COLLISION) or
    whose every placement at the destination collided (GOAL_IN_COLLISION) and failed after
    the reach; such a refusal now re-plans the reach once, to the whole grasp region (the
    reach's retry limit) with the refused grasp left out."""
    theta = outcome.theta_target_rad
    reach = await _plan_reach(stages, request, outcome, goals)
    try:
        return reach, await stages.plan_transport(theta, reach)
    except PlanningError as err:
        if err.code not in TRANSPORT_REGRASP_CODES:
            raise
        outcome.transport_refusal = err
    reach = await stages.plan_reach(None, theta, request.reach_time_limit_s,
                                    retry_of=outcome.transport_refusal, avoid=reach)
    return reach, await stages.plan_transport(theta, reach)


async def _plan_reach(stages: FetchStages, request: FetchRequest, outcome: FetchOutcome,
                      goals: np.ndarray | None) -> Any:
    """Plan the reach to `goals` (None: the whole grasp region). The few low-cost goals q_t
    (a grid of 3 grasps per region) can all sit in hard-to-reach corners; rather than give up
    where a direct grasp would succeed, a failed reach to them is retried with the direct
    method's goals at that orientation (our addition to the paper's procedure, so that pre-grasp
    planning never does worse than the baseline for want of goals). The first try is short
    (target_reach_time_limit_s); the retry has the reach's whole time limit."""
    first_limit_s = request.reach_time_limit_s if goals is None else min(
        request.reach_time_limit_s, request.target_reach_time_limit_s)
    try:
        reach = await stages.plan_reach(goals, outcome.theta_target_rad, first_limit_s)
    except PlanningError as err:
        if err.code not in REACH_RETRY_CODES or goals is None:
            raise
        outcome.reach_widened = True
        reach = await stages.plan_reach(None, outcome.theta_target_rad,
                                        request.reach_time_limit_s, retry_of=err)
    return reach


def run_sync(coroutine: Coroutine[Any, Any, T]) -> T:
    """Drive a coroutine whose awaits never suspend (synchronous stages) to its result, with
    no event loop; raises RuntimeError if it suspends after all."""
    try:
        coroutine.send(None)
    except StopIteration as done:
        return done.value
    coroutine.close()
    raise RuntimeError("a synchronous fetch stage suspended: run it in an event loop instead")
