"""An MCAP recording read into timeline frames: every frame is what the topics last said."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import synthetic_recording as sr
from pregrasp_viewer.recording import read_recording
from pregrasp_viewer.timeline import Timeline


def test_the_recording_is_read_whole(synthetic_mcap: Path) -> None:
    rec = read_recording(synthetic_mcap)
    assert rec.start_ns == sr.T0_NS and rec.duration_s == pytest.approx(2.0, abs=1e-9)
    assert len(rec.joint_stamps_ns) == 2 * sr.RATE_HZ + 1
    assert rec.joint_names[:7] == sr.ARM
    assert [r.stage for _, r in rec.stage_results] == ["selection", "rotation", "transport"]
    assert [r.event for r in rec.runs] == ["goal", "result"]
    assert len(rec.markers) == 2 and len(rec.objects) == 2
    assert rec.goal().object_name == sr.OBJECT and rec.result().success


@pytest.mark.parametrize("t_s", [0.0, 0.5, 0.999, 1.0, 1.3, 1.77, 2.0])
def test_a_frame_holds_the_last_joint_state_at_or_before_its_time(synthetic_mcap: Path,
                                                                    t_s: float) -> None:
    frame = Timeline(read_recording(synthetic_mcap)).frame_at(t_s)
    sample_t = np.floor(t_s * sr.RATE_HZ + 1e-9) / sr.RATE_HZ   # 50 Hz samples from 0
    q = np.array([frame.joint_positions[n] for n in sr.ARM])
    np.testing.assert_allclose(q, sr.joint_q(sample_t), atol=1e-12)


def test_times_outside_the_recording_are_clamped(synthetic_mcap: Path) -> None:
    timeline = Timeline(read_recording(synthetic_mcap))
    before, after = timeline.frame_at(-5.0), timeline.frame_at(99.0)
    assert before.t_s == 0.0 and after.t_s == pytest.approx(2.0)
    np.testing.assert_allclose([before.joint_positions[n] for n in sr.ARM], sr.Q_A)
    np.testing.assert_allclose([after.joint_positions[n] for n in sr.ARM], sr.Q_B)


def test_stage_markers_and_stage_results_follow_the_clock(synthetic_mcap: Path) -> None:
    timeline = Timeline(read_recording(synthetic_mcap))
    assert timeline.stage_starts_s() == [("selection", pytest.approx(0.1)),
                                         ("rotation", pytest.approx(0.5)),
                                         ("transport", pytest.approx(1.0))]
    early, mid, late = (timeline.frame_at(t) for t in (0.05, 0.6, 1.6))
    assert (early.stage, mid.stage, late.stage) == ("", "rotation", "transport")
    assert [r.stage for r in early.stage_results] == []
    assert [r.stage for r in mid.stage_results] == ["selection", "rotation"]
    assert [r.stage for r in late.stage_results] == ["selection", "rotation", "transport"]

    def kettle_colour(frame) -> tuple[float, float, float]:
        m = next(m for m in frame.markers.markers if m.ns.startswith("object/kettle/"))
        return (m.color.r, m.color.g, m.color.b)
    # wam_sim.markers colours a free object blue and a caged one orange.
    assert kettle_colour(mid) == pytest.approx((0.2, 0.45, 0.85))
    assert kettle_colour(late) == pytest.approx((0.95, 0.6, 0.1))


def test_a_file_without_a_robot_description_is_refused(tmp_path: Path) -> None:
    from wam_sim.mcap_recording import McapRecordingWriter
    writer = McapRecordingWriter(tmp_path / "empty.mcap", compression="")
    writer.close()
    with pytest.raises(ValueError, match="no /robot_description"):
        read_recording(tmp_path / "empty.mcap")
