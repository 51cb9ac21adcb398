"""Reading one scene file into plain YAML data, within bounds, and the loader's error type.

The bounds keep a hostile file from taking the process down: a scene is a page of YAML (the
packaged ones are < 10 KiB and 8 levels deep), so a file over ``MAX_SCENE_BYTES`` (/dev/zero
never ends) or nested deeper than ``MAX_SCENE_DEPTH`` (20 000 brackets overflow PyYAML's
recursive composer) is a ``SceneError`` like any other malformed scene.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

MAX_SCENE_BYTES = 1 << 20
MAX_SCENE_DEPTH = 64


class SceneError(ValueError):
    """A scene could not be loaded. ``str(e)`` is ``FILE: FIELD: REASON`` (FIELD may be absent)."""

    def __init__(self, file: str, field: str | None, reason: str) -> None:
        self.file, self.field, self.reason = file, field, reason
        super().__init__(": ".join(p for p in (file, field, reason) if p))


def join_path(path: str, key: object) -> str:
    """The dotted field path of ``key`` under ``path`` (as in error messages)."""
    return f"{path}.{key}" if path else str(key)


def _check_duplicate_keys(node: yaml.Node, path: str, file: str, seen_nodes: set[int]) -> None:
    """yaml.safe_load silently keeps the last of two equal keys; a typo'd copy would win."""
    if id(node) in seen_nodes:   # aliases may share (or recursively contain) a node
        return
    seen_nodes.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = str(key_node.value) if isinstance(key_node, yaml.ScalarNode) else "<complex key>"
            if key in first_line:
                raise SceneError(file, join_path(path, key), f"duplicate key (lines "
                                 f"{first_line[key]} and {key_node.start_mark.line + 1})")
            first_line[key] = key_node.start_mark.line + 1
            _check_duplicate_keys(value_node, join_path(path, key), file, seen_nodes)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicate_keys(item, f"{path}[{i}]", file, seen_nodes)


def _read_text(path: Path) -> str:
    """The file's text, reading at most ``MAX_SCENE_BYTES`` + 1 bytes (a device never ends)."""
    file = str(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_SCENE_BYTES + 1)
        if len(data) > MAX_SCENE_BYTES:
            raise SceneError(file, None, f"file is larger than MAX_SCENE_BYTES = "
                             f"{MAX_SCENE_BYTES} bytes; a scene is a short YAML file")
        return data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(file, None, f"cannot read file: {e}") from e


def _check_depth(text: str, file: str) -> None:
    """Nesting deeper than ``MAX_SCENE_DEPTH``, found by libyaml's event parser (iterative and
    fast; PyYAML's composer recurses, and its scanner is quadratic in the depth) before the
    composer runs. Syntax errors are left to the composer, which words them as before."""
    depth = 0
    too_deep = f"nested deeper than MAX_SCENE_DEPTH = {MAX_SCENE_DEPTH} levels"
    try:
        for event in yaml.parse(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_SCENE_DEPTH:
                    raise SceneError(file, None, f"{too_deep} (line {event.start_mark.line + 1})")
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
    except yaml.YAMLError as e:
        if "nesting depth" in str(e):   # libyaml's own limit (1000) came first
            raise SceneError(file, None, too_deep) from None


def read_yaml(path: Path) -> Any:
    """The file's YAML, or ``SceneError`` if it is too large or deep, not UTF-8, not valid YAML
    or has a duplicate key."""
    file = str(path)
    text = _read_text(path)
    try:
        _check_depth(text, file)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if node is not None:
            _check_duplicate_keys(node, "", file, set())
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SceneError(file, None, f"YAML syntax error: {e}".replace("\n", " ")) from e
