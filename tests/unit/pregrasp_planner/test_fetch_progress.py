"""FetchObject feedback progress (issue 16: it went 0.30 -> 0.15 at each execution step): the
bar computed for the calls a fetch makes, in order (the transport planned before the reach
executes), never decreases, without the run's furthest-point guard (which exists for
re-planned stages)."""
from __future__ import annotations

import pytest

from pregrasp_planner.nodes.fetch_run import PROGRESS, stage_progress

P, E = "planning", "executing"


def _fetch_calls(phases: list[tuple[str, str]]) -> list[tuple[str, str, float]]:
    """(stage, phase, fraction) of FetchRun.feedback as a fetch calls it, phase by phase: a
    planning phase's start and its planner's progress 0..1; an execution's start (after
    "closing/opening the hand", which names no phase, for grasp and release)."""
    calls = []
    for stage, phase in phases:
        if phase == P:
            calls.append((stage, P, 0.0))
            calls += [(stage, P, p) for p in (0.0, 0.3, 0.99, 1.0)]
        else:
            calls += [(stage, P, 0.0)] if stage in ("grasp", "release") else []
            calls.append((stage, E, 0.0))  # "executing ..."
    return calls + [("release", E, 1.0)]


@pytest.mark.parametrize("phases", [
    # pregrasp, in task.sequence's order: the transport is planned before the reach executes
    [("selection", P), ("rotation", P), ("rotation", E), ("reach", P), ("transport", P),
     ("reach", E), ("grasp", E), ("transport", E), ("release", E)],
    # direct
    [("reach", P), ("transport", P), ("reach", E), ("grasp", E), ("transport", E),
     ("release", E)],
])
def test_progress_never_decreases_over_a_fetch(phases) -> None:
    bar = [stage_progress(*call) for call in _fetch_calls(phases)]
    assert all(b >= a for a, b in zip(bar, bar[1:])), bar
    assert bar[0] == PROGRESS[phases[0]] and bar[-1] == 1.0


def test_each_phase_starts_where_the_table_says_and_fractions_are_clipped() -> None:
    phases = list(PROGRESS)
    for i, ((stage, phase), start) in enumerate(PROGRESS.items()):
        assert stage_progress(stage, phase, 0.0) == start
        assert stage_progress(stage, phase, -3.0) == start
        end = PROGRESS[phases[i + 1]] if i + 1 < len(phases) else 1.0
        assert stage_progress(stage, phase, 7.0) == end
    assert stage_progress("grasp", P, 0.6) == PROGRESS[("grasp", E)]  # no planning phase
