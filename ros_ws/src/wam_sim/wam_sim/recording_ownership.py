"""Who may start and stop the recorder's one open recording (issue 14: recordings belong to
whoever started them).

The recorder writes one file at a time. Before ownership, any start finalized the open file and
any stop ended it: a refused fetch's clean-up stopped a user's own recording, and a user's start
during a fetch cut the fetch's file short. Now a recording has an id and an owner:

* only a stop with its id ends it;
* a start with the open recording's id answers with the same file (a client whose reply was
  lost retries safely: it does not get a second, split file);
* a start by the open recording's owner (the same node name) finalizes it first: a client that
  crashed and was restarted takes its recording back instead of being locked out;
* a start by anyone else is refused while the owner is in the graph, and finalizes the file
  when the owner has left (a crashed client must not block every later run).

Alternatives rejected: a lease the owner must renew (every client would need a timer, and a
stalled planner would lose its file mid-fetch); queueing starts (a fetch would silently record
into somebody else's file).

Plain Python, no ROS: the node feeds it the graph's node names.
"""
from __future__ import annotations

import enum
import secrets
from dataclasses import dataclass
from typing import Collection

__all__ = ["OpenRecording", "StartDecision", "decide_start", "new_recording_id",
           "stop_refusal"]


@dataclass(frozen=True)
class OpenRecording:
    """The open file's identity: `recording_id` stops it; `owner` is a fully qualified node
    name ("/orchestrator") or "" (anonymous: e.g. a one-off command-line call)."""

    recording_id: str
    owner: str
    path: str


class StartDecision(enum.Enum):
    """What a start request does to the open recording (see the module docstring)."""

    NEW = "no recording is open: open a file"
    SAME = "the open recording has this id: answer with its file"
    REPLACE_OWN = "the caller owns the open recording: finalize it, open a new file"
    REPLACE_ORPHAN = "the open recording's owner left the graph: finalize it, open a new file"
    REFUSE = "another caller's recording is open: refuse"


def decide_start(open_recording: OpenRecording | None, recording_id: str, owner: str,
                 live_node_names: Collection[str]) -> StartDecision:
    """Decide a start request by `owner` asking for `recording_id` ("" = any new id), given
    the fully qualified names of the nodes now in the graph."""
    if open_recording is None:
        return StartDecision.NEW
    if recording_id and recording_id == open_recording.recording_id:
        return StartDecision.SAME
    if owner and owner == open_recording.owner:
        return StartDecision.REPLACE_OWN
    if open_recording.owner and open_recording.owner not in live_node_names:
        return StartDecision.REPLACE_ORPHAN
    return StartDecision.REFUSE


def stop_refusal(open_recording: OpenRecording | None, recording_id: str) -> str:
    """Why a stop with `recording_id` is refused, or "" when it stops the open recording."""
    if open_recording is None:
        return "not recording"
    if recording_id != open_recording.recording_id:
        given = f"id {recording_id!r}" if recording_id else "no recording_id"
        return (f"{given} does not stop the open recording (id {open_recording.recording_id!r}"
                f", owner {open_recording.owner or 'anonymous'}, {open_recording.path}): "
                "pass the id /recorder/start replied with")
    return ""


def new_recording_id() -> str:
    """A fresh id for a start that did not choose one (12 hex digits: collisions among the
    recordings of one recorder are not a concern at 2^-48)."""
    return secrets.token_hex(6)
