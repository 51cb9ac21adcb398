"""The recorder's parameters: their defaults, their checks and the file-name label rule.

Kept apart from the node so that the rules a user meets at start-up (``-p output_dir:=...``)
read in one place; the node only declares the parameters and passes their values here.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from pregrasp_runtime.node_runtime import ConfigError

_LABEL_DROP = re.compile(r"[^A-Za-z0-9_-]")


class ParameterError(ConfigError, ValueError):
    """A recorder parameter is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class RecorderConfig:
    """Validated parameters. Periods in s, sizes in bytes."""

    output_dir: Path
    autostart: bool = False
    label: str = "run"
    discovery_period_s: float = 0.5
    flush_period_s: float = 0.5
    chunk_size_bytes: int = 64 * 1024
    compression: str = "zstd"


def default_output_dir() -> Path:
    """``<repo>/runs``, repo = ``PREGRASP_ROOT`` or the working directory."""
    return Path(os.environ.get("PREGRASP_ROOT") or os.getcwd()) / "runs"


def sanitize_label(label: str) -> str:
    """Keep letters, digits, ``_`` and ``-`` (at most 64); empty -> ``run``."""
    return _LABEL_DROP.sub("", label)[:64] or "run"


def validated_config(get: Mapping[str, Any]) -> RecorderConfig:
    """A `RecorderConfig` from the declared parameter values (by name); the output directory
    is created if missing. Raises ParameterError naming the parameter and the valid range."""
    if not get["output_dir"].strip():
        raise ParameterError("output_dir must not be empty")
    output_dir = Path(get["output_dir"]).expanduser().resolve()
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"output_dir '{output_dir}' cannot be created: {exc}") from None
    if not os.access(output_dir, os.W_OK | os.X_OK):
        raise ParameterError(f"output_dir '{output_dir}' is not writable")
    for key in ("discovery_period_s", "flush_period_s"):
        if not 0.0 < get[key] <= 60.0:
            raise ParameterError(f"{key} must be in (0, 60] s, got {get[key]}")
    if not 1024 <= get["chunk_size_bytes"] <= 64 * 1024 * 1024:
        raise ParameterError("chunk_size_bytes must be in [1024, 67108864], got "
                             f"{get['chunk_size_bytes']}")
    compression = {"zstd": "zstd", "lz4": "lz4", "none": ""}.get(get["compression"])
    if compression is None:
        raise ParameterError(f"compression must be zstd, lz4 or none, got "
                             f"'{get['compression']}'")
    return RecorderConfig(output_dir, get["autostart"], sanitize_label(get["label"]),
                          get["discovery_period_s"], get["flush_period_s"],
                          get["chunk_size_bytes"], compression)
