"""Fixtures of the viewer's tests: the synthetic recording (synthetic_recording.py)."""
from __future__ import annotations

from pathlib import Path

import pytest

# pytest's default import mode puts this folder on the import path, as for tests/graph's
# graph_utils: no sys.path edit needed.
import synthetic_recording


@pytest.fixture(scope="session")
def synthetic_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic fetch recording, written once per session."""
    return synthetic_recording.write(tmp_path_factory.mktemp("viewer") / "synthetic.mcap")
