"""The recorder's ownership rules (wam_sim.recording_ownership), case by case: each rule is a
sentence of issue 14 ("a stop ends only the caller's recording, a fetch's recording cannot be
cut by another client") or of the module docstring."""
from __future__ import annotations

import pytest

from wam_sim.recording_ownership import (OpenRecording, StartDecision, decide_start,
                                         new_recording_id, stop_refusal)

FETCH = OpenRecording("run-1", "/orchestrator", "/runs/a.mcap")
ANONYMOUS = OpenRecording("cli-1", "", "/runs/b.mcap")
LIVE = {"/orchestrator", "/recorder", "/user_tool"}


@pytest.mark.parametrize("open_recording, recording_id, owner, live, expected", [
    (None, "", "", LIVE, StartDecision.NEW),
    (None, "run-1", "/orchestrator", LIVE, StartDecision.NEW),
    # a retry after a lost reply, by anyone holding the id
    (FETCH, "run-1", "/orchestrator", LIVE, StartDecision.SAME),
    (FETCH, "run-1", "", LIVE, StartDecision.SAME),
    # the owner's next run (or the owner restarted under the same name)
    (FETCH, "run-2", "/orchestrator", LIVE, StartDecision.REPLACE_OWN),
    # another caller, owner alive: refused, whether it names itself or not
    (FETCH, "", "/user_tool", LIVE, StartDecision.REFUSE),
    (FETCH, "", "", LIVE, StartDecision.REFUSE),
    # the owner left the graph: its file no longer blocks anyone
    (FETCH, "", "/user_tool", LIVE - {"/orchestrator"}, StartDecision.REPLACE_ORPHAN),
    # an anonymous recording has no owner to leave: only its id stops it
    (ANONYMOUS, "", "/orchestrator", LIVE, StartDecision.REFUSE),
    (ANONYMOUS, "", "/orchestrator", set(), StartDecision.REFUSE),
    (ANONYMOUS, "", "", LIVE, StartDecision.REFUSE),
    (ANONYMOUS, "cli-1", "", LIVE, StartDecision.SAME),
])
def test_start_decisions(open_recording, recording_id, owner, live, expected) -> None:
    assert decide_start(open_recording, recording_id, owner, live) is expected


def test_only_the_open_recordings_id_stops_it() -> None:
    assert stop_refusal(FETCH, "run-1") == ""
    for wrong in ("", "run-2", "RUN-1"):
        reason = stop_refusal(FETCH, wrong)
        assert "run-1" in reason and "/orchestrator" in reason and FETCH.path in reason
    assert stop_refusal(None, "run-1") == "not recording"


def test_generated_ids_differ() -> None:
    ids = {new_recording_id() for _ in range(1000)}
    assert len(ids) == 1000 and all(len(i) == 12 for i in ids)
