"""Read MCAP recordings, finalized or cut off by a crash: the one reader of the files
`wam_sim.mcap_recording` writes (``ros2 bag info``, replay and the tests use it).

No ROS import: ``ros2 bag info`` stays fast and the reader is testable on its own.

A finalized file (footer + summary) is read through its summary: channel list, per-channel
counts and time range without touching the messages, and messages streamed in log-time order
through the chunk indexes. A file without a usable summary (the recorder was killed, or is
still writing) is scanned linearly up to its last complete record: every message of every
complete chunk is kept, a partly written chunk at the cut is dropped; those messages are held
in memory and sorted by log time (stable, so equal stamps keep file order).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

__all__ = ["MCAP_MAGIC", "RecordedMessage", "Recording", "RecordingError", "TopicInfo",
           "open_recording", "resolve_bag_path"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"


class RecordingError(Exception):
    """The path is not a readable MCAP recording; the message is meant for the user."""


@dataclass
class TopicInfo:
    """One recorded topic (all its channels). `offered_qos` is the raw channel metadata."""

    name: str
    type_name: str
    serialization_format: str
    offered_qos_yaml: str = ""
    channel_ids: list[int] = field(default_factory=list)
    definition: str = ""    # the schema's ros2msg text, to write the topic again
    type_hash: str = ""     # channel metadata topic_type_hash (RIHS01)
    message_count: int = 0
    size_bytes: int = 0  # sum of payload sizes; only known after a message scan


@dataclass(frozen=True)
class RecordedMessage:
    """One stored message: CDR payload and its two times (ns)."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class Recording:
    """What `open_recording` learned about a file; `messages()` iterates its contents."""

    path: Path
    file_size: int
    finalized: bool
    topics: dict[str, TopicInfo]
    message_count: int
    start_time_ns: int
    end_time_ns: int
    ros_distro: str = ""
    sizes_known: bool = False
    _messages: list[RecordedMessage] | None = None  # linear-scan mode only
    _channel_topics: dict[int, str] = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_time_ns - self.start_time_ns)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """Messages in log-time order, optionally only those of `topics`."""
        wanted = set(self.topics) if topics is None else set(topics)
        if self._messages is not None:
            yield from (m for m in self._messages if m.topic in wanted)
            return
        with open(self.path, "rb") as stream:
            reader = SeekingReader(stream)
            for _schema, channel, message in reader.iter_messages(topics=sorted(wanted),
                                                                  log_time_order=True):
                yield RecordedMessage(channel.topic, message.log_time, message.publish_time,
                                      message.data)


def resolve_bag_path(path: Path | str) -> Path:
    """The MCAP file for `path`: the file itself, or the single ``.mcap`` of a bag directory."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"'{path}' does not exist")
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if len(files) == 1:
            return files[0]
        if not files:
            raise RecordingError(f"'{path}' is a directory without an .mcap file")
        raise RecordingError(f"'{path}' holds {len(files)} .mcap files (split bags are not "
                             f"supported); pass one of: {', '.join(f.name for f in files)}")
    return path


def _check_magic(path: Path, head: bytes) -> None:
    if head.startswith(_SQLITE_MAGIC):
        raise RecordingError(f"'{path}' is a SQLite (.db3) bag; only MCAP files are supported")
    if len(head) < len(MCAP_MAGIC):
        if MCAP_MAGIC.startswith(head) and head:
            return  # cut off inside the magic: an empty recording
        raise RecordingError(f"'{path}' is not an MCAP file ({len(head)} bytes)")
    if not head.startswith(MCAP_MAGIC):
        raise RecordingError(f"'{path}' is not an MCAP file (no MCAP magic bytes at its start)")


def _distro_from_metadata(records: Iterable[Metadata]) -> str:
    """``ros_distro`` from the ``rosbag2`` metadata record rosbag2 (and our recorder) write."""
    for record in records:
        if record.name != "rosbag2":
            continue
        try:
            parsed = yaml.safe_load(record.metadata.get("serialized_metadata", "")) or {}
        except yaml.YAMLError:
            continue
        if isinstance(parsed, dict):
            return str(parsed.get("ros_distro") or "")
    return ""


def _add_channel(topics: dict[str, TopicInfo], channel: Channel,
                 schemas: dict[int, Schema]) -> None:
    schema = schemas.get(channel.schema_id)
    info = topics.get(channel.topic)
    if info is None:
        info = TopicInfo(channel.topic, schema.name if schema is not None else "",
                         channel.message_encoding,
                         channel.metadata.get("offered_qos_profiles", ""),
                         definition=schema.data.decode("utf-8", "replace") if schema else "",
                         type_hash=channel.metadata.get("topic_type_hash", ""))
        topics[channel.topic] = info
    if channel.id not in info.channel_ids:
        info.channel_ids.append(channel.id)


def _from_summary(path: Path, file_size: int, with_sizes: bool) -> Recording | None:
    """Read a finalized file through its summary; None if it has no usable summary."""
    with open(path, "rb") as stream:
        reader = SeekingReader(stream)
        try:
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - any footer/summary damage means "not finalized"
            return None
        if summary is None or summary.statistics is None:
            return None
        topics: dict[str, TopicInfo] = {}
        for channel in summary.channels.values():
            _add_channel(topics, channel, summary.schemas)
        stats = summary.statistics
        for info in topics.values():
            info.message_count = sum(stats.channel_message_counts.get(cid, 0)
                                     for cid in info.channel_ids)
        try:
            distro = _distro_from_metadata(reader.iter_metadata())
        except Exception:  # noqa: BLE001 - metadata is optional decoration
            distro = ""
        recording = Recording(path, file_size, True, topics, stats.message_count,
                              stats.message_start_time if stats.message_count else 0,
                              stats.message_end_time if stats.message_count else 0, distro,
                              _channel_topics={cid: t for t, i in topics.items()
                                               for cid in i.channel_ids})
        if with_sizes:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                topics[channel.topic].size_bytes += len(message.data)
            recording.sizes_known = True
        return recording


def _linear_scan(path: Path, file_size: int) -> Recording:
    """Scan records from the start, keeping everything before the first damaged record."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    topics: dict[str, TopicInfo] = {}
    metadata: list[Metadata] = []
    messages: list[RecordedMessage] = []
    footer_seen = complete = False
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, record_size_limit=max(file_size, 1)).records:
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is not None:
                        messages.append(RecordedMessage(channel.topic, record.log_time,
                                                        record.publish_time, record.data))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    _add_channel(topics, record, schemas)
                elif isinstance(record, Metadata):
                    metadata.append(record)
                elif isinstance(record, Footer):
                    footer_seen = True
        except Exception:  # noqa: BLE001 - the cut (EOF, bad length, broken chunk) ends data
            pass
        else:
            complete = footer_seen  # the footer and the closing magic after it are whole
    messages.sort(key=lambda m: m.log_time_ns)
    for message in messages:
        info = topics[message.topic]
        info.message_count += 1
        info.size_bytes += len(message.data)
    start = messages[0].log_time_ns if messages else 0
    end = messages[-1].log_time_ns if messages else 0
    return Recording(path, file_size, complete, topics, len(messages), start, end,
                     _distro_from_metadata(metadata), sizes_known=True, _messages=messages)


def open_recording(path: Path | str, *, with_sizes: bool = False) -> Recording:
    """Open a recording (file or one-file bag directory). Raises RecordingError.

    `with_sizes` also sums payload sizes per topic (a full read for finalized files).
    """
    path = resolve_bag_path(path)
    try:
        file_size = os.path.getsize(path)
        with open(path, "rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise RecordingError(f"cannot read '{path}': {exc.strerror or exc}") from None
    _check_magic(path, head)
    if len(head) < len(MCAP_MAGIC):
        return Recording(path, file_size, False, {}, 0, 0, 0, sizes_known=True, _messages=[])
    try:
        recording = _from_summary(path, file_size, with_sizes)
        return recording if recording is not None else _linear_scan(path, file_size)
    except OSError as exc:
        raise RecordingError(f"cannot read '{path}': {exc.strerror or exc}") from None

