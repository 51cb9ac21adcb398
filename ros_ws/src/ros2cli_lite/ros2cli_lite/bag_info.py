"""``ros2 bag info``: the summary table of rosbag2 Jazzy (``format_bag_meta_data``).

Layout, field for field as rosbag2_py prints it (labels padded to 19 columns, times in the
local time zone, nine fractional digits, sizes in binary units with one decimal):

    <empty line>
    Files:             run.mcap
    Bag size:          19.6 KiB
    Storage id:        mcap
    ROS Distro:        jazzy
    Duration:          9.499888224s
    Start:             Jun 10 2024 12:00:00.123456789 (1718013600.123456789)
    End:               Jun 10 2024 12:00:09.623345013 (1718013609.623345013)
    Messages:          20
    Topic information: Topic: /a | Type: pkg/msg/T | Count: 10 | Serialization Format: cdr
                       Topic: /b | ...
    Service:           0
    Service information: <empty>

Topics are sorted by name (rosbag2's default ``--sort name``); service event topics
(``/x/_service_event``) are listed as services and not counted in "Messages".
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Sequence, TextIO

from wam_sim.mcap_reader import Recording, TopicInfo, open_recording

__all__ = ["format_bag_info", "format_duration", "format_file_size", "format_time_point",
           "main_info"]

_INDENT = 19  # len("Topic information: ")
_SERVICE_EVENT_SUFFIX = "/_service_event"
_SORT_KEYS = ("name", "type", "count")


def format_file_size(size: int) -> str:
    """``19.6 KiB`` / ``512 B`` as rosbag2's ``format_file_size``."""
    value = float(size)
    units = ("B", "KiB", "MiB", "GiB", "TiB")
    index = 0
    while value >= 1024 and index < len(units) - 1:
        value /= 1024
        index += 1
    return f"{value:.0f} {units[index]}" if index == 0 else f"{value:.1f} {units[index]}"


def format_duration(ns: int) -> str:
    """``9.499888224`` (seconds, nine fractional digits)."""
    seconds, fraction = divmod(int(ns), 1_000_000_000)
    return f"{seconds}.{fraction:09d}"


def format_time_point(ns: int) -> str:
    """``Jun 10 2024 12:00:00.123456789 (1718013600.123456789)`` in local time."""
    seconds, fraction = divmod(int(ns), 1_000_000_000)
    local = time.localtime(seconds)
    return (f"{time.strftime('%b %e %Y', local)} {time.strftime('%H:%M:%S', local)}"
            f".{fraction:09d} ({format_duration(ns)})")


def _is_service_event(topic: TopicInfo) -> bool:
    return (topic.name.endswith(_SERVICE_EVENT_SUFFIX) and "/srv/" in topic.type_name
            and topic.type_name.endswith("_Event"))


def _sorted(topics: Sequence[TopicInfo], sort: str) -> list[TopicInfo]:
    if sort == "type":
        return sorted(topics, key=lambda t: t.type_name)
    if sort == "count":
        return sorted(topics, key=lambda t: t.message_count)
    return sorted(topics, key=lambda t: t.name)


def format_bag_info(recording: Recording, *, display_name: str, verbose: bool = False,
                    sort: str = "name") -> str:
    """The whole ``ros2 bag info`` text (ends with a newline, as rosbag2 prints it)."""
    topics = [t for t in recording.topics.values() if not _is_service_event(t)]
    services = [t for t in recording.topics.values() if _is_service_event(t)]
    service_messages = sum(t.message_count for t in services)
    lines = ["",
             f"Files:             {display_name}",
             f"Bag size:          {format_file_size(recording.file_size)}",
             "Storage id:        mcap",
             f"ROS Distro:        {recording.ros_distro or 'unknown'}",
             f"Duration:          {format_duration(recording.duration_ns)}s",
             f"Start:             {format_time_point(recording.start_time_ns)}",
             f"End:               {format_time_point(recording.end_time_ns)}",
             f"Messages:          {recording.message_count - service_messages}"]

    def entry(topic: TopicInfo, kind: str, name: str, type_name: str, count: str) -> str:
        size = (f"Size Contribution: {format_file_size(topic.size_bytes)} | "
                if verbose else "")
        return (f"{kind}: {name} | Type: {type_name} | {count}: {topic.message_count} | "
                f"{size}Serialization Format: {topic.serialization_format}")

    def topic_line(topic: TopicInfo) -> str:
        return entry(topic, "Topic", topic.name, topic.type_name, "Count")

    def service_line(topic: TopicInfo) -> str:
        return entry(topic, "Service", topic.name[:-len(_SERVICE_EVENT_SUFFIX)],
                     topic.type_name[:-len("_Event")], "Event Count")

    ordered = [topic_line(t) for t in _sorted(topics, sort)] or [""]
    lines.append("Topic information: " + ordered[0])
    lines.extend(" " * _INDENT + line for line in ordered[1:])
    lines.append(f"Service:           {len(services)}")
    ordered_services = [service_line(t) for t in _sorted(services, sort)]
    lines.append("Service information: " + (ordered_services[0] if ordered_services else ""))
    lines.extend(" " * (_INDENT + 2) + line for line in ordered_services[1:])
    return "\n".join(lines) + "\n"


def main_info(bag_path: str, *, verbose: bool = False, topic_name: bool = False,
              sort: str = "name", out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """Print the summary of `bag_path`. RecordingError propagates (the caller maps it)."""
    recording = open_recording(bag_path, with_sizes=verbose)
    if not recording.finalized:
        # stderr, so that the table on stdout keeps the rosbag2 layout.
        print(f"note: '{recording.path}' was not finalized (recorder killed or still "
              f"writing); summary built from its {recording.message_count} readable "
              "messages", file=err)
    if topic_name:
        for topic in _sorted([t for t in recording.topics.values()
                              if not _is_service_event(t)], sort):
            print(topic.name, file=out)
        return 0
    # A bag directory lists its files by relative name; a file is shown as it was given.
    display = bag_path if Path(bag_path).is_file() else recording.path.name
    # rosbag2 ends with std::endl after the text, so there is one empty line at the end.
    print(format_bag_info(recording, display_name=display, verbose=verbose, sort=sort),
          file=out)
    return 0

