"""Complete ROS 2 message definitions in rosbag2's `ros2msg` form, read from installed files.

An MCAP reader that does not know a type ahead of time (Foxglove, `mcap_ros2`, `rosbags`)
needs the type's "complete message definition": its own `.msg` text followed by every type it
depends on, recursively. This module builds that text the way rosbag2's
`LocalMessageDefinitionSource::get_full_text` does:

* the root definition comes first, without a delimiter;
* each dependency follows once, depth first, preceded by ``"\\n"``, a line of 80 ``=`` and a
  line ``MSG: <name as written in the referencing field>``; dependencies of one definition are
  visited in sorted order (rosbag2 keeps them in a ``std::set``);
* file texts are copied verbatim, comments included.

Where rosbag2 (Jazzy) gives up, this module synthesizes the text from the interface files,
member for member as `rosidl_parser.definition` builds the derived types:

* service parts ``pkg/srv/X_Request`` / ``_Response`` are the halves of ``X.srv``;
  ``pkg/srv/X_Event`` is ``service_msgs/ServiceEventInfo info`` plus bounded sequences of
  request and response;
* action parts ``pkg/action/X_Goal`` / ``_Result`` / ``_Feedback`` are the thirds of
  ``X.action``; ``X_FeedbackMessage`` (the type of ``/x/_action/feedback``) is
  ``unique_identifier_msgs/UUID goal_id`` + ``pkg/X_Feedback feedback``; the ``SendGoal`` /
  ``GetResult`` service parts follow rosidl too. rosbag2 Jazzy leaves the definition of
  ``_FeedbackMessage`` empty (ros2/rosbag2#1528), so feedback topics would be undecodable.

Nested action/service parts are referenced in the two-part form rosidl itself prints
(``pregrasp_msgs/FetchObject_Feedback``, as in ``get_fields_and_field_types()``), because that
is the only form both `mcap_ros2` (two-part names only) and `rosbags` (maps ``pkg/Name`` to
``pkg/msg/Name`` in fields and headers alike) resolve consistently.

No ROS import is needed: files are found under ``share/<pkg>/{msg,srv,action}/`` of the
prefixes in ``AMENT_PREFIX_PATH``, plus this interpreter's prefix (the PyPI wheels install
``.venv/share/<pkg>/...`` without putting ``.venv`` on ``AMENT_PREFIX_PATH``).
"""
from __future__ import annotations

import os
import re
import sys
import threading
from pathlib import Path
from typing import Sequence

__all__ = [
    "DELIMITER_LINE",
    "MessageDefinitionNotFoundError",
    "MessageDefinitionSource",
    "UndecodableTypeError",
    "check_decodable",
    "get_full_text",
    "interface_prefixes",
]

DELIMITER_LINE = "=" * 80
# rosbag2's set plus wstring, which rosbag2 forgets (it would look for a "pkg/wstring" type).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
# Same pattern as rosbag2's MSG_FIELD_TYPE_REGEX: the first word of a field line.
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME_RE = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*$")
_MAX_DEPTH = 50  # rosbag2's ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH

_UUID = "unique_identifier_msgs/UUID"
_EVENT_INFO = "service_msgs/ServiceEventInfo"


def _event_text(pkg: str, service: str) -> str:
    return (f"{_EVENT_INFO} info\n{pkg}/{service}_Request[<=1] request\n"
            f"{pkg}/{service}_Response[<=1] response\n")


# Derived action types: suffix -> (part index of the .action file, or None) + synthesized text.
# Longest suffixes first so that "_SendGoal_Request" is not taken for "_Request".
_ACTION_DERIVED: tuple[tuple[str, object], ...] = (
    ("_SendGoal_Request", lambda p, a: f"{_UUID} goal_id\n{p}/{a}_Goal goal\n"),
    ("_SendGoal_Response", lambda p, a: "bool accepted\nbuiltin_interfaces/Time stamp\n"),
    ("_SendGoal_Event", lambda p, a: _event_text(p, f"{a}_SendGoal")),
    ("_GetResult_Request", lambda p, a: f"{_UUID} goal_id\n"),
    ("_GetResult_Response", lambda p, a: f"int8 status\n{p}/{a}_Result result\n"),
    ("_GetResult_Event", lambda p, a: _event_text(p, f"{a}_GetResult")),
    ("_FeedbackMessage", lambda p, a: f"{_UUID} goal_id\n{p}/{a}_Feedback feedback\n"),
    ("_Feedback", 2),
    ("_Result", 1),
    ("_Goal", 0),
)
_SERVICE_DERIVED: tuple[tuple[str, object], ...] = (
    ("_Request", 0),
    ("_Response", 1),
    ("_Event", lambda p, s: _event_text(p, s)),
)


class MessageDefinitionNotFoundError(LookupError):
    """No interface file defines a type (or one of its dependencies)."""

    def __init__(self, type_name: str, prefixes: Sequence[Path], detail: str = "") -> None:
        self.type_name = type_name
        self.prefixes = list(prefixes)
        where = ", ".join(str(p) for p in self.prefixes) or "(no prefixes)"
        extra = f" ({detail})" if detail else ""
        super().__init__(
            f"no message definition found for '{type_name}'{extra}; searched share/<pkg>/"
            f"{{msg,srv,action}} under: {where}. Is the interface package built and its "
            "install space sourced (AMENT_PREFIX_PATH)?")


class UndecodableTypeError(ValueError):
    """A type whose MCAP schema `mcap_ros2` (mcap-ros2-support) cannot parse."""


def check_decodable(type_name: str, definition: str) -> None:
    """Raise UndecodableTypeError unless `mcap_ros2` decodes a ``ros2msg`` schema named
    `type_name` with text `definition`.

    Its rosidl parser takes a message name ``^[A-Z][A-Za-z0-9]*$`` after stripping one of
    ``_Request``, ``_Response``, ``_Goal``, ``_Result``, ``_Feedback``, so it rejects the
    schema *name* of action and service internals (``X_FeedbackMessage``, ``X_SendGoal_Event``,
    ``Y_Event``) whatever the text; rosbag2 names schemas so and `rosbags` reads them, but a
    recording with such a channel makes `iter_decoded_messages()` raise midway. The recorder
    leaves such topics out (the action servers' feedback is also on a plain topic,
    `pregrasp_runtime.goal_feedback`)."""
    from mcap_ros2._dynamic import generate_dynamic  # the parser DecoderFactory uses

    try:
        parsed = generate_dynamic(type_name, definition)
    except Exception as exc:  # InvalidResourceName, InvalidFieldDefinition, ValueError ...
        raise UndecodableTypeError(
            f"mcap_ros2 cannot decode {type_name}: {exc}") from None
    if type_name not in parsed:
        raise UndecodableTypeError(f"mcap_ros2 cannot decode {type_name}: no definition")


def interface_prefixes(environ: dict[str, str] | None = None) -> list[Path]:
    """Install prefixes to search, in priority order: ``AMENT_PREFIX_PATH``, then sys.prefix.

    sys.prefix comes last so that a sourced workspace overrides the wheels, as on a normal
    ROS install where the underlay is listed after the overlay.
    """
    env = os.environ if environ is None else environ
    prefixes = [Path(p) for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    venv = Path(sys.prefix)
    if venv not in prefixes and (venv / "share" / "ament_index").is_dir():
        prefixes.append(venv)
    return prefixes


def _split_parts(text: str) -> list[str]:
    """Split a .srv/.action text on its ``---`` separator lines (as rosidl_adapter does)."""
    parts: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip() == "---":
            parts.append([])
        else:
            parts[-1].append(line)
    return ["\n".join(lines) + "\n" for lines in parts]


class MessageDefinitionSource:
    """Finds and caches complete `ros2msg` definitions. Thread-safe.

    ``full_text("sensor_msgs/msg/JointState")`` returns the text to store as the MCAP schema
    data (schema encoding ``ros2msg``, schema name = the type name).
    """

    def __init__(self, prefixes: Sequence[Path | str] | None = None) -> None:
        self._prefixes = ([Path(p) for p in prefixes] if prefixes is not None
                          else interface_prefixes())
        self._lock = threading.Lock()
        self._specs: dict[str, tuple[str, str]] = {}  # name -> (text, package)
        self._full: dict[str, str] = {}
        self._files: dict[Path, str | None] = {}

    @property
    def prefixes(self) -> list[Path]:
        return list(self._prefixes)

    def full_text(self, type_name: str) -> str:
        """Complete definition of `type_name` (``pkg/msg/T``, ``pkg/T``, ``pkg/srv/T_Event``,
        ``pkg/action/T_FeedbackMessage`` ...). Raises MessageDefinitionNotFoundError."""
        with self._lock:
            cached = self._full.get(type_name)
            if cached is None:
                cached = self._build(type_name)
                self._full[type_name] = cached
            return cached

    # -- internals (called with the lock held) -------------------------------------------------

    def _build(self, root: str) -> str:
        seen: set[str] = set()

        def append(name: str, depth: int) -> str:
            if depth <= 0:
                raise RecursionError(f"max recursion depth reached resolving {root}")
            text, package = self._spec(name, root)
            result = text
            for dep in self._dependencies(text, package):
                if dep not in seen:
                    seen.add(dep)
                    result += f"\n{DELIMITER_LINE}\nMSG: {dep}\n" + append(dep, depth - 1)
            return result

        return append(root, _MAX_DEPTH)

    @staticmethod
    def _dependencies(text: str, package: str) -> list[str]:
        deps: set[str] = set()
        for match in _FIELD_TYPE_RE.finditer(text):
            field_type = match.group(1)
            if field_type in PRIMITIVE_TYPES:
                continue
            deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
        return sorted(deps)

    def _spec(self, name: str, root: str) -> tuple[str, str]:
        spec = self._specs.get(name)
        if spec is None:
            spec = self._load(name, root)
            self._specs[name] = spec
        return spec

    def _read(self, package: str, subfolder: str, filename: str) -> str | None:
        for prefix in self._prefixes:
            path = prefix / "share" / package / subfolder / filename
            if path not in self._files:
                try:
                    self._files[path] = path.read_text(encoding="utf-8")
                except OSError:
                    self._files[path] = None
            if self._files[path] is not None:
                return self._files[path]
        return None

    def _load(self, name: str, root: str) -> tuple[str, str]:
        parts = name.split("/")
        if len(parts) == 2:
            package, namespace, base = parts[0], None, parts[1]
        elif len(parts) == 3 and parts[1] in ("msg", "srv", "action"):
            package, namespace, base = parts
        else:
            raise MessageDefinitionNotFoundError(name, self._prefixes, "not a type name")
        if not (_NAME_RE.match(package) and _NAME_RE.match(base)):
            raise MessageDefinitionNotFoundError(name, self._prefixes, "not a type name")

        if namespace in (None, "msg"):
            text = self._read(package, "msg", f"{base}.msg")
            if text is not None:
                return text, package
        # A two-part name may be a service or action part (rosidl prints those as pkg/T too).
        tables = {None: (("srv", _SERVICE_DERIVED), ("action", _ACTION_DERIVED)),
                  "srv": (("srv", _SERVICE_DERIVED),),
                  "action": (("action", _ACTION_DERIVED),),
                  "msg": ()}[namespace]
        for subfolder, derived in tables:
            for suffix, how in derived:
                if not base.endswith(suffix) or len(base) == len(suffix):
                    continue
                owner = base[: -len(suffix)]
                text = self._read(package, subfolder, f"{owner}.{subfolder}")
                if text is None:
                    continue
                if isinstance(how, int):
                    sections = _split_parts(text)
                    expected = 2 if subfolder == "srv" else 3
                    if len(sections) != expected:
                        raise MessageDefinitionNotFoundError(
                            name, self._prefixes,
                            f"{owner}.{subfolder} has {len(sections)} parts, not {expected}")
                    return sections[how], package
                return how(package, owner), package  # type: ignore[operator]
        detail = "" if name == root else f"dependency of '{root}'"
        raise MessageDefinitionNotFoundError(name, self._prefixes, detail)


_default_source: MessageDefinitionSource | None = None
_default_lock = threading.Lock()


def get_full_text(type_name: str) -> str:
    """Complete `ros2msg` definition of `type_name` from a process-wide cached source."""
    global _default_source
    with _default_lock:
        if _default_source is None:
            _default_source = MessageDefinitionSource()
        source = _default_source
    return source.full_text(type_name)
