"""FetchObject feedback progress (issue 16: it went 0.30 -> 0.15 at each execution step): the
bar computed for the calls a fetch makes, in order, never decreases, without the run's
furthest-point guard (which exists for re-planned stages)."""
from __future__ import annotations

import pytest

from pregrasp_planner.nodes.fetch_run import PLANNING_SHARE, PROGRESS, stage_progress


def _fetch_calls(stages: list[str]) -> list[tuple[str, float]]:
    """(stage, within) of FetchRun.feedback as a fetch calls it: the stage's start, its
    planner's progress 0..1 scaled into the planning share, then execution's start."""
    calls = []
    for stage in stages:
        calls.append((stage, 0.0))
        calls += [(stage, PLANNING_SHARE * p) for p in (0.0, 0.3, 0.99, 1.0)]
        calls.append((stage, PLANNING_SHARE))  # "executing ..."
    return calls + [("release", 1.0)]


@pytest.mark.parametrize("stages", [
    ["selection", "rotation", "reach", "grasp", "transport", "release"],  # pregrasp
    ["selection", "reach", "grasp", "transport", "release"],              # direct
])
def test_progress_never_decreases_over_a_fetch(stages) -> None:
    bar = [stage_progress(stage, within) for stage, within in _fetch_calls(stages)]
    assert all(b >= a for a, b in zip(bar, bar[1:])), bar
    assert bar[0] == 0.0 and bar[-1] == 1.0


def test_each_stage_starts_where_the_table_says_and_within_is_clipped() -> None:
    for stage, start in PROGRESS.items():
        assert stage_progress(stage, 0.0) == start
        assert stage_progress(stage, -3.0) == start
    assert stage_progress("transport", 7.0) == PROGRESS["release"]
