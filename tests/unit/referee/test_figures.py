"""The referee's figures: what a missing file gets, and the fastest joint picked by its ratio
to its own limit, not by its raw speed."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from pregrasp_referee.figures import _fastest, recording_figures


def test_a_missing_recording_is_a_specific_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no recording at"):
        recording_figures(tmp_path / "absent.mcap")


def test_the_fastest_joint_is_the_one_nearest_its_limit() -> None:
    limits = {"wam_j1": 0.75, "wam_j5": 2.5, "bh_j11": 2.0, "bh_j12": 2.0}
    speeds = {"wam_j1": 0.7, "wam_j5": 2.0, "bh_j11": 1.0, "bh_j12": 1.5}
    assert _fastest(speeds, limits, fingers=False) == (0.7 / 0.75, "wam_j1")
    assert _fastest(speeds, limits, fingers=True) == (0.75, "bh_j12")
    ratio, name = _fastest({}, limits, fingers=True)
    assert math.isnan(ratio) and name == ""
