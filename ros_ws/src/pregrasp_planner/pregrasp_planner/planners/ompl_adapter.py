"""Shared OMPL helpers for the joint-space planners (reach, transport, rotation).

Small, stable API over the OMPL 2.x nanobind bindings (``pip install ompl``)::

    space = joint_space(wam.q_lower, wam.q_upper)           # 7-DoF RealVectorStateSpace
    ss, validity = simple_setup(space, is_valid, resolution=0.0015, seed=seed)  # seeds OMPL
    ss.setStartState(to_state(space, q_start))
    ss.setGoal(goal_states(ss.getSpaceInformation(), space, goals))
    ss.setPlanner(rrt_connect(ss.getSpaceInformation(), range_rad=0.3))
    outcome = solve(ss, time_limit_s=60.0, should_stop=should_stop, validity=validity)
    if outcome.exact:
        simplify(ss, time_limit_s=10.0, should_stop=should_stop, validity=validity)
        Q = path_to_array(ss.getSolutionPath(), 7)

Binding notes (OMPL 2.0.1 wheel), found by trying:
- states: ``space.allocState()`` then index ``s[i] = x``; constrained (``ProjectedStateSpace``)
  states take ``s.copy([...])`` and read by index too. ``copyFromReals`` crashes: not used.
- ``ob.PlannerTerminationCondition(fn)`` polls ``fn`` in the planner's own thread at every
  iteration (cheap next to one collision check). The ``(fn, period)`` form would call Python
  from a second OMPL thread; it is not used.
- A constrained space works too: pass its ``ob.ConstrainedSpaceInformation`` to
  :func:`simple_setup` (states are read by index, in ambient coordinates).
- ``ob.GoalLazySamples`` exists, but it samples in its own thread concurrently with the planner,
  so which goals exist when depends on timing; planners here sample goals up front instead so
  that a seed gives one path.
- Determinism: OMPL seeds every new RNG from one global seed generator; :func:`seed_ompl`
  resets it, and the RNGs of the setup, planner, samplers and simplifier are created after
  it, in a fixed order. A solve that finishes before its time limit and a simplification that
  runs to completion (see :func:`simplify`) then give the same path for the same seed.
- Importing this module sets OMPL's global log level to WARN (its INFO lines go to stdout).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

__all__ = [
    "joint_space", "seed_ompl", "to_state", "from_state", "path_to_array", "array_to_path",
    "ValidityAdapter", "simple_setup", "goal_states", "rrt_connect", "StopCondition",
    "SolveOutcome", "solve", "simplify", "set_log_level",
]

FloatArray = NDArray[np.float64]
_OMPL_SEED_MODULUS = 2**31 - 1  # OMPL seeds are uint_fast32_t and 0 means "ignore"


def set_log_level(level: str = "warn") -> None:
    """Set OMPL's global log level: 'debug', 'info', 'warn', 'error' or 'none'."""
    levels = {"debug": ou.LOG_DEBUG, "info": ou.LOG_INFO, "warn": ou.LOG_WARN,
              "error": ou.LOG_ERROR, "none": ou.LOG_NONE}
    ou.setLogLevel(levels[level])


set_log_level("warn")


def seed_ompl(seed: int) -> None:
    """Reset OMPL's global seed generator from ``seed`` (any int; mapped to a valid nonzero
    OMPL seed). Call it right before building the SimpleSetup/planner of one query."""
    previous = ou.getLogLevel()
    # OMPL logs an error when reseeding after its first RNG was made; the reseed still takes
    # effect for every RNG created afterwards, which is all that a query needs.
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % _OMPL_SEED_MODULUS + 1)
    finally:
        ou.setLogLevel(previous)


def joint_space(q_lower: ArrayLike, q_upper: ArrayLike) -> ob.RealVectorStateSpace:
    """A RealVectorStateSpace with one dimension per joint, bounded by the joint limits [rad]."""
    lo, hi = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1 or not np.all(lo < hi):
        raise ValueError(f"joint limits must be two equal-length vectors with lower < upper, "
                         f"got {lo.tolist()} and {hi.tolist()}")
    space = ob.RealVectorStateSpace(len(lo))
    bounds = ob.RealVectorBounds(len(lo))
    for i, (a, b) in enumerate(zip(lo, hi)):
        bounds.setLow(i, float(a))
        bounds.setHigh(i, float(b))
    space.setBounds(bounds)
    return space


def to_state(space: ob.StateSpace, q: ArrayLike, state: ob.State | None = None) -> ob.State:
    """An OMPL state of ``space`` holding ``q`` (allocated unless ``state`` is given)."""
    values = [float(x) for x in np.asarray(q, dtype=float).reshape(-1)]
    s = space.allocState() if state is None else state
    if hasattr(s, "copy"):  # constrained-space state
        s.copy(values)
    else:
        for i, x in enumerate(values):
            s[i] = x
    return s


def from_state(state: ob.State, dim: int) -> FloatArray:
    """The first ``dim`` values of an OMPL state as a float array."""
    return np.array([state[i] for i in range(dim)], dtype=float)


def path_to_array(path: og.PathGeometric, dim: int) -> FloatArray:
    """(n, dim) waypoints of an OMPL geometric path."""
    return np.array([[s[i] for i in range(dim)] for s in path.getStates()], dtype=float)


def array_to_path(si: ob.SpaceInformation, Q: ArrayLike) -> og.PathGeometric:
    """An OMPL geometric path through the rows of Q (n, dim)."""
    space = si.getStateSpace()
    path = og.PathGeometric(si)
    for q in np.asarray(Q, dtype=float):
        path.append(to_state(space, q))
    return path


class ValidityAdapter:
    """Wraps ``is_valid(q: ndarray) -> bool`` as an OMPL state validity callable.

    A Python exception inside the callback cannot cross the C++ planner: the adapter stores
    the first one, answers False from then on (so the planner winds down), and
    :meth:`raise_if_failed` re-raises it after ``solve``. ``calls`` counts the checks.
    """

    def __init__(self, is_valid: Callable[[FloatArray], bool], dim: int) -> None:
        self.is_valid = is_valid
        self.dim = dim
        self.calls = 0
        self.error: BaseException | None = None

    def __call__(self, state: ob.State) -> bool:
        if self.error is not None:
            return False
        self.calls += 1
        try:
            return bool(self.is_valid(np.array([state[i] for i in range(self.dim)])))
        except BaseException as exc:  # noqa: BLE001 - re-raised by raise_if_failed
            self.error = exc
            return False

    def raise_if_failed(self) -> None:
        """Re-raise the exception the validity function raised during planning, if any."""
        if self.error is not None:
            raise self.error


def simple_setup(space: ob.StateSpace | ob.SpaceInformation,
                 is_valid: Callable[[FloatArray], bool], *, resolution: float,
                 seed: int | None, dim: int | None = None
                 ) -> tuple[og.SimpleSetup, ValidityAdapter]:
    """A SimpleSetup on ``space`` (a state space or a space information, e.g. a constrained
    one) with ``is_valid(q: ndarray (dim,)) -> bool`` as its validity checker.

    Args:
        resolution: motion-check step as a fraction of the space's maximum extent (OMPL's
            ``setStateValidityCheckingResolution``); for the WAM the extent is ~13.1 rad, so
            0.0015 checks every ~0.02 rad.
        seed: reseeds OMPL first (:func:`seed_ompl`), so that everything created from here on
            (setup, planner, samplers, simplifier) is deterministic; None leaves OMPL's RNG alone.
        dim: values per state handed to ``is_valid`` (default: the space's dimension).
    Returns:
        (setup, adapter); keep both alive while planning. Create the planner after this call.
    """
    if not (math.isfinite(resolution) and 0.0 < resolution < 1.0):
        raise ValueError(f"resolution must be in (0, 1), got {resolution}")
    if seed is not None:
        seed_ompl(seed)
    ss = og.SimpleSetup(space)
    if dim is None:
        dim = ss.getStateSpace().getDimension()
    adapter = ValidityAdapter(is_valid, dim)
    ss.setStateValidityChecker(adapter)
    ss.getSpaceInformation().setStateValidityCheckingResolution(float(resolution))
    return ss, adapter


def goal_states(si: ob.SpaceInformation, space: ob.StateSpace,
                goals: Sequence[ArrayLike] | FloatArray) -> ob.GoalStates:
    """A GoalStates holding every row of ``goals`` (k, dim): the planner may reach any."""
    gs = ob.GoalStates(si)
    for q in np.asarray(goals, dtype=float):
        gs.addState(to_state(space, q))
    return gs


def rrt_connect(si: ob.SpaceInformation, range_rad: float) -> og.RRTConnect:
    """A bidirectional RRT (RRTConnect) with extension step ``range_rad`` [rad]."""
    planner = og.RRTConnect(si)
    planner.setRange(float(range_rad))
    return planner


class StopCondition:
    """A termination condition: wall-clock deadline or ``should_stop()`` (polled at most every
    ``poll_period_s`` since it may be costly, e.g. an action server's cancel check).

    ``abort`` is a cheap check polled every time (e.g. "the validity function failed").
    ``ptc`` is the OMPL object; afterwards ``canceled`` / ``timed_out`` say why it fired.
    """

    def __init__(self, time_limit_s: float, should_stop: Callable[[], bool] | None = None,
                 poll_period_s: float = 0.05, abort: Callable[[], bool] | None = None) -> None:
        self.start = time.perf_counter()
        self.deadline = self.start + max(0.0, float(time_limit_s))
        self.should_stop = should_stop
        self.poll_period_s = poll_period_s
        self.abort = abort
        self._next_poll = self.start
        self.canceled = False
        self.timed_out = False
        self.aborted = False
        self.ptc = ob.PlannerTerminationCondition(self)

    def __call__(self) -> bool:
        if self.abort is not None and self.abort():
            self.aborted = True
            return True
        now = time.perf_counter()
        if self.should_stop is not None and now >= self._next_poll:
            self._next_poll = now + self.poll_period_s
            try:
                self.canceled = self.canceled or bool(self.should_stop())
            except Exception:  # noqa: BLE001 - a broken cancel hook must not hang a plan
                self.canceled = True
        if now >= self.deadline:
            self.timed_out = True
        return self.canceled or self.timed_out

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.start


@dataclass(frozen=True)
class SolveOutcome:
    """What one ``solve`` call did.

    Attributes:
        status: OMPL's status text (e.g. 'Exact solution', 'Timeout').
        exact: an exact solution path exists (start to a goal).
        canceled: ``should_stop`` fired; timed_out: the time limit fired (not set when OMPL
            rejected the start or goal states: see ``status``).
        elapsed_s: wall clock of the solve [s]; validity_checks: states checked.
    """

    status: str
    exact: bool
    canceled: bool
    timed_out: bool
    elapsed_s: float
    validity_checks: int


def solve(ss: og.SimpleSetup, time_limit_s: float,
          should_stop: Callable[[], bool] | None = None,
          validity: ValidityAdapter | None = None) -> SolveOutcome:
    """Run the planner until a solution, the time limit [s] or ``should_stop()``.

    Re-raises an exception from the validity function (when ``validity`` is given).
    """
    stop = StopCondition(time_limit_s, should_stop, abort=_failed(validity))
    checks_before = validity.calls if validity is not None else 0
    status = ss.solve(stop.ptc)
    if validity is not None:
        validity.raise_if_failed()
    kind = status.getStatus()
    exact = bool(ss.haveExactSolutionPath()) and kind == ob.PlannerStatus.EXACT_SOLUTION
    # An invalid start/goal also ends only when the condition fires: that is no timeout.
    bad_input = kind in (ob.PlannerStatus.INVALID_START, ob.PlannerStatus.INVALID_GOAL,
                         ob.PlannerStatus.UNRECOGNIZED_GOAL_TYPE, ob.PlannerStatus.CRASH)
    return SolveOutcome(str(status), exact, stop.canceled and not exact,
                        stop.timed_out and not (exact or bad_input), stop.elapsed_s,
                        (validity.calls if validity is not None else 0) - checks_before)


def simplify(ss: og.SimpleSetup, time_limit_s: float,
             should_stop: Callable[[], bool] | None = None,
             validity: ValidityAdapter | None = None) -> bool:
    """Simplify the solution path in place (shortcutting, vertex reduction, B-spline smoothing;
    OMPL's ``simplifySolution``). Runs to completion, which is deterministic, unless the time
    limit [s] or ``should_stop`` fires first. Returns False if it was cut short. Re-raises an
    exception from the validity function (when ``validity`` is given)."""
    stop = StopCondition(time_limit_s, should_stop, abort=_failed(validity))
    ss.simplifySolution(stop.ptc)
    if validity is not None:
        validity.raise_if_failed()
    return not (stop.canceled or stop.timed_out)


def _failed(validity: ValidityAdapter | None) -> Callable[[], bool] | None:
    # Once the validity function has raised, every state reads invalid: stop at once instead
    # of searching until the time limit.
    return None if validity is None else (lambda: validity.error is not None)
