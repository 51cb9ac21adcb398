"""Fixtures of the viewer's tests: the synthetic recording (synthetic_recording.py)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import synthetic_recording  # noqa: E402


@pytest.fixture(scope="session")
def synthetic_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic fetch recording, written once per session."""
    return synthetic_recording.write(tmp_path_factory.mktemp("viewer") / "synthetic.mcap")
