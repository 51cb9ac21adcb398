"""Writing MCAP files in the layout rosbag2 (Jazzy) writes, without importing ROS.

`McapRecordingWriter` stores already-serialized CDR messages under the `ros2` profile:
schema encoding ``ros2msg`` (name = ROS type name, data = complete definition), message
encoding ``cdr``, and per channel the metadata rosbag2's MCAP storage plugin writes:
``offered_qos_profiles`` (the publishers' offered QoS as a YAML sequence with string policy
names, rosbag2 metadata version 9) and ``topic_type_hash`` (RIHS01). On close it adds the
``rosbag2`` metadata record (``serialized_metadata``: the bag metadata YAML) that `ros2 bag`
reads: without it, rosbag2 would parse the string QoS policies with the pre-9 integer rules.
The Python `mcap-ros2-support` writer writes none of this metadata.

Crash safety: messages are grouped in small chunks (`chunk_size_bytes`, default 64 KiB) and a
chunk is closed and flushed to the OS whenever it is full or `flush_period_s` (default 0.5 s)
has passed, so a process killed with SIGKILL leaves a file readable up to its last complete
chunk (`wam_sim.mcap_reader` reads such files). No fsync: page-cache data survives a killed
process, only a power loss could lose more.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import yaml
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

__all__ = [
    "INFINITE_DURATION_NS",
    "McapRecordingWriter",
    "OfferedQos",
    "RecordingSummary",
    "qos_profiles_yaml",
]

# RMW_DURATION_INFINITE = {9223372036 s, 854775807 ns}, i.e. INT64_MAX nanoseconds.
INFINITE_DURATION_NS = 2**63 - 1
ROSBAG2_METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
_NS_PER_S = 1_000_000_000
_MESSAGE_RECORD_OVERHEAD_BYTES = 31  # opcode, length, channel, sequence, two timestamps


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS in rosbag2's vocabulary (policy names as in
    ``rmw_qos_*_policy_to_str``, e.g. ``reliable``, ``transient_local``; ``unknown`` for
    policies discovery does not report, like history). Durations in nanoseconds."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_DURATION_NS
    lifespan_ns: int = INFINITE_DURATION_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_DURATION_NS
    avoid_ros_namespace_conventions: bool = False

    def to_rosbag2(self) -> dict[str, object]:
        """The mapping rosbag2's ``YAML::convert<Rosbag2QoS>::encode`` produces (same key order)."""
        def duration(ns: int) -> dict[str, int]:
            sec, nsec = divmod(int(ns), _NS_PER_S)
            return {"sec": sec, "nsec": nsec}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def qos_profiles_yaml(profiles: Sequence[OfferedQos]) -> str:
    """Channel metadata string ``offered_qos_profiles``: a block YAML sequence, ``[]`` if empty."""
    if not profiles:
        return "[]"
    return yaml.safe_dump([p.to_rosbag2() for p in profiles], default_flow_style=False,
                          sort_keys=False).rstrip("\n")


@dataclass
class RecordingSummary:
    """What a finished (or in-progress) recording holds. Times in ns on the recorder's clock."""

    path: Path
    message_count: int
    topic_message_counts: dict[str, int]
    start_time_ns: int
    end_time_ns: int


@dataclass
class _Topic:
    channel_id: int
    type_name: str
    offered_qos: list[OfferedQos]
    type_hash: str
    message_count: int = 0


@dataclass
class McapRecordingWriter:
    """Thread-safe writer of one MCAP recording; see the module docstring for the layout.

    The file is created exclusively: an existing file is never overwritten (FileExistsError).
    """

    path: Path
    chunk_size_bytes: int = 64 * 1024
    flush_period_s: float = 0.5
    compression: str = "zstd"  # "zstd", "lz4" or "" (MCAP chunk compression)
    custom_data: dict[str, str] = field(default_factory=dict)  # into the rosbag2 metadata
    monotonic: Callable[[], float] = time.monotonic

    def __post_init__(self) -> None:
        if self.chunk_size_bytes < 1024:
            raise ValueError(f"chunk_size_bytes must be >= 1024, got {self.chunk_size_bytes}")
        if not self.flush_period_s > 0.0:
            raise ValueError(f"flush_period_s must be > 0, got {self.flush_period_s}")
        compressions = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                        "": CompressionType.NONE}
        if self.compression not in compressions:
            raise ValueError(f"compression must be one of {sorted(compressions)}")
        self.path = Path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._stream = open(self.path, "xb")  # "x": never overwrite an earlier run
        try:
            # mcap's own chunk limit matches ours; flush() below also bounds a chunk's age.
            self._writer = Writer(self._stream, chunk_size=self.chunk_size_bytes,
                                  compression=compressions[self.compression])
            self._writer.start(profile="ros2",
                               library=f"pregrasp wam_sim recorder; {LIBRARY_IDENTIFIER}")
            self._stream.flush()
        except BaseException:
            self._stream.close()
            raise
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._message_count = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        self._pending_bytes = 0
        self._last_flush = self.monotonic()
        self._closed = False
        self._summary: RecordingSummary | None = None

    # -- writing -------------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def message_count(self) -> int:
        return self._message_count

    def add_topic(self, topic: str, type_name: str, definition: str,
                  offered_qos: Sequence[OfferedQos] = (), type_hash: str = "") -> bool:
        """Register a channel (and its schema, once per type). Returns False if it already
        exists or the file is closed. `definition` is the complete ``ros2msg`` text."""
        with self._lock:
            if self._closed or topic in self._topics:
                return False
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(type_name, "ros2msg",
                                                         definition.encode("utf-8"))
                self._schemas[type_name] = schema_id
            profiles = list(offered_qos)
            channel_id = self._writer.register_channel(
                topic, "cdr", schema_id,
                {"offered_qos_profiles": qos_profiles_yaml(profiles),
                 "topic_type_hash": str(type_hash)})
            self._topics[topic] = _Topic(channel_id, type_name, profiles, str(type_hash))
            return True

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> bool:
        """Append one serialized message. Returns False (message dropped) if the file is
        closed; raises KeyError for a topic never added."""
        with self._lock:
            if self._closed:
                return False
            entry = self._topics[topic]
            log_time_ns = max(0, int(log_time_ns))
            self._writer.add_message(
                entry.channel_id, log_time=log_time_ns, data=bytes(data),
                publish_time=log_time_ns if publish_time_ns is None else max(0, publish_time_ns))
            entry.message_count += 1
            self._message_count += 1
            self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns,
                                                                            log_time_ns)
            self._end_ns = max(self._end_ns, log_time_ns)
            self._pending_bytes += len(data) + _MESSAGE_RECORD_OVERHEAD_BYTES
            self._flush_if_due_locked()
            return True

    def flush_if_due(self) -> bool:
        """Close and flush the open chunk if it is older than `flush_period_s`. Call this
        periodically so that a quiet topic's last messages reach the disk too."""
        with self._lock:
            return False if self._closed else self._flush_if_due_locked()

    def _flush_if_due_locked(self) -> bool:
        now = self.monotonic()
        if self._pending_bytes == 0:
            self._last_flush = now
            return False
        if (self._pending_bytes < self.chunk_size_bytes
                and now - self._last_flush < self.flush_period_s):
            return False
        self._writer.flush()  # finalizes the chunk (with its message index) + flushes the file
        self._pending_bytes = 0
        self._last_flush = now
        return True

    # -- finishing -----------------------------------------------------------------------------

    def summary(self) -> RecordingSummary:
        with self._lock:
            return self._summary_locked()

    def _summary_locked(self) -> RecordingSummary:
        start = self._start_ns if self._start_ns is not None else 0
        return RecordingSummary(self.path, self._message_count,
                                {t: e.message_count for t, e in self._topics.items()},
                                start, max(start, self._end_ns))

    def close(self) -> RecordingSummary:
        """Finalize: rosbag2 metadata record, last chunk, summary section, footer. Idempotent."""
        with self._lock:
            if self._summary is not None:
                return self._summary
            self._closed = True
            try:
                self._writer.add_metadata(
                    "rosbag2", {"serialized_metadata": self._rosbag2_metadata_yaml()})
                self._writer.finish()
                self._stream.flush()
            finally:
                self._stream.close()
            self._summary = self._summary_locked()
            return self._summary

    def _rosbag2_metadata_yaml(self) -> str:
        """BagMetadata as rosbag2's ``YAML::convert<BagMetadata>::encode`` lays it out (v9)."""
        summary = self._summary_locked()
        duration = {"nanoseconds": summary.end_time_ns - summary.start_time_ns}
        starting = {"nanoseconds_since_epoch": summary.start_time_ns}
        metadata = {
            "version": ROSBAG2_METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": duration,
            "starting_time": starting,
            "message_count": summary.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": entry.type_name,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": [q.to_rosbag2()
                                                             for q in entry.offered_qos],
                                    "type_description_hash": entry.type_hash},
                 "message_count": entry.message_count}
                for topic, entry in self._topics.items()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": starting,
                       "duration": duration, "message_count": summary.message_count}],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }
        return yaml.safe_dump(metadata, default_flow_style=False, sort_keys=False)
