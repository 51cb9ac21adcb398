"""Finding and repairing recordings a killed recorder left unfinished.

A recorder killed with SIGKILL leaves an MCAP without summary and footer, which
``mcap.reader.make_reader(...).iter_messages()`` and rosbag2 refuse. `wam_sim.mcap_reader`
reads such a file up to its last complete chunk; `recover_recording` writes every one of those
messages, with their topics (type, definition, offered QoS, type hash), into a new finalized
file through `McapRecordingWriter`, so the copy is laid out like any other recording
(``ros2 bag recover`` in ros2cli_lite runs it). `unfinished_recordings` lists the files of a
directory that do not end in the closing magic (the recorder logs them when it starts).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from wam_sim.mcap_reader import MCAP_MAGIC, RecordingError, open_recording
from wam_sim.mcap_recording import McapRecordingWriter, OfferedQos, RecordingSummary

__all__ = ["recover_recording", "recovered_path", "unfinished_recordings"]


def recovered_path(source: Path) -> Path:
    """The default output of recovering ``source``: ``NAME.recovered.mcap`` beside it."""
    return source.with_name(f"{source.stem}.recovered.mcap")


def unfinished_recordings(directory: Path) -> list[Path]:
    """The ``*.mcap`` files directly in ``directory`` that lack the closing magic (sorted)."""
    unfinished = []
    for path in sorted(Path(directory).glob("*.mcap")):
        try:
            with open(path, "rb") as stream:
                stream.seek(max(0, os.path.getsize(path) - len(MCAP_MAGIC)))
                if stream.read() != MCAP_MAGIC:
                    unfinished.append(path)
        except OSError:
            unfinished.append(path)
    return unfinished


def _duration_ns(value: Any) -> int:
    return int(value["sec"]) * 1_000_000_000 + int(value["nsec"])


def _offered_qos(text: str) -> list[OfferedQos]:
    """The inverse of ``qos_profiles_yaml`` (rosbag2 v9 string policies); [] if unreadable."""
    try:
        rows = yaml.safe_load(text or "[]") or []
        return [OfferedQos(str(r["history"]), int(r["depth"]), str(r["reliability"]),
                           str(r["durability"]), _duration_ns(r["deadline"]),
                           _duration_ns(r["lifespan"]), str(r["liveliness"]),
                           _duration_ns(r["liveliness_lease_duration"]),
                           bool(r["avoid_ros_namespace_conventions"])) for r in rows]
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        return []


def recover_recording(source: Path | str, output: Path | str | None = None) -> RecordingSummary:
    """Rewrite every whole message of ``source`` (finalized or torn) into a new finalized MCAP
    at ``output`` (default `recovered_path`), in log-time order. Raises RecordingError (not a
    recording, or ``output`` exists: a recovery never overwrites)."""
    recording = open_recording(source)
    target = recovered_path(recording.path) if output is None else Path(output)
    try:
        writer = McapRecordingWriter(target, custom_data={"recovered_from": recording.path.name})
    except FileExistsError:
        raise RecordingError(f"'{target}' exists; pass another output path") from None
    except OSError as exc:
        raise RecordingError(f"cannot write '{target}': {exc.strerror or exc}") from None
    try:
        for topic in recording.topics.values():
            writer.add_topic(topic.name, topic.type_name, topic.definition,
                             _offered_qos(topic.offered_qos_yaml), topic.type_hash)
        for message in recording.messages():
            writer.write(message.topic, message.data, message.log_time_ns,
                         message.publish_time_ns)
    finally:
        summary = writer.close()
    return summary
