"""The figures of a recorded fetch that issue 13 asks to report, from its MCAP file alone: the
verdict of every recording check (:mod:`.recorded_fetch`, :mod:`.recorded_contact`) and the
measured values behind them (the carried object's least clearance, the fastest finger and
arm joint against its URDF limit, where the rotation left the object, the recorder's receive
lag). ``scripts/referee runs/*.mcap`` prints them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.reader import read_ros2_messages

from pregrasp_referee.recorded_contact import (finger_sweep_contacts, hand_in_free_object,
                                               held_clearance)
from pregrasp_referee.recorded_fetch import (check_recorded_fetch, peak_speeds,
                                             read_recorded_fetch, rotation_end_yaw)

__all__ = ["RecordingFigures", "recording_figures"]

FINGER_JOINT_PREFIX = "bh_"


@dataclass(frozen=True)
class RecordingFigures:
    """One recording's verdict and measurements (units in the names; nan: not applicable).

    Attributes:
        problems: every finding of the checks ([] = the recording passes all of them).
        object_name / method / success: from the result record ('' / False if absent).
        held_min_clearance_m: the carried object's least distance to the world after its lift.
        finger_speed_ratio / arm_speed_ratio: the fastest finger / arm joint's peak
            finite-difference speed over its URDF limit (<= 1 within the limit).
        rotation_end_error_rad: |yaw where the cage let go - theta_t| (nan: no rotation).
        lag_median_s / lag_max_s: /joint_states log time minus publish time.
    """

    path: Path
    problems: tuple[str, ...]
    object_name: str
    method: str
    success: bool
    held_min_clearance_m: float
    finger_speed_ratio: float
    fastest_finger: str
    arm_speed_ratio: float
    fastest_arm_joint: str
    rotation_end_error_rad: float
    lag_median_s: float
    lag_max_s: float

    def summary(self) -> str:
        verdict = "PASS" if not self.problems else f"{len(self.problems)} problem(s)"
        rot = ("-" if math.isnan(self.rotation_end_error_rad)
               else f"{math.degrees(self.rotation_end_error_rad):.2e} deg")
        return (f"{self.path.name}: {self.object_name} {self.method} "
                f"{'ok' if self.success else 'failed'}: {verdict}; held clearance "
                f"{1000 * self.held_min_clearance_m:.2f} mm; fastest finger "
                f"{self.fastest_finger} {100 * self.finger_speed_ratio:.1f} % of its limit; "
                f"fastest arm joint {self.fastest_arm_joint} {100 * self.arm_speed_ratio:.2f} %; "
                f"rotation end error {rot}; recorder lag median {1000 * self.lag_median_s:.1f} "
                f"ms, max {1000 * self.lag_max_s:.1f} ms")


def _fastest(speeds: dict[str, float], limits: dict[str, float], fingers: bool
             ) -> tuple[float, str]:
    ratios = {n: v / limits[n] for n, v in speeds.items()
              if n.startswith(FINGER_JOINT_PREFIX) == fingers and limits[n] > 0}
    if not ratios:
        return math.nan, ""
    name = max(ratios, key=ratios.get)
    return ratios[name], name


def _lags_s(path: Path) -> np.ndarray:
    return np.array([(m.log_time_ns - m.publish_time_ns) / 1e9
                     for m in read_ros2_messages(str(path), topics=["/joint_states"])])


def recording_figures(path: Path) -> RecordingFigures:
    """Check and measure the recorded fetch at ``path`` (raises ValueError if it has no
    /robot_description, FileNotFoundError if there is no such file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no recording at {path}")
    rec = read_recorded_fetch(path)
    problems = list(check_recorded_fetch(path))
    problems += [str(f) for f in hand_in_free_object(path)]
    problems += [str(f) for f in finger_sweep_contacts(path)]
    held = held_clearance(path)
    problems += list(held.violations)
    result = rec.runs[-1] if rec.runs and rec.runs[-1].event == "result" else None
    t_s = (rec.joint_stamps_ns - rec.joint_stamps_ns[:1]) / 1e9
    speeds = peak_speeds(rec.joint_names, rec.joint_positions, t_s, rec.velocity_limits_rad_s)
    finger_ratio, finger = _fastest(speeds, rec.velocity_limits_rad_s, fingers=True)
    arm_ratio, arm = _fastest(speeds, rec.velocity_limits_rad_s, fingers=False)
    rotation_error = math.nan
    if result is not None and result.rotation_used:
        yaw = rotation_end_yaw(rec, result.object_name)
        if yaw is not None:
            rotation_error = abs(math.remainder(yaw - result.theta_target_rad, 2.0 * math.pi))
    lags = _lags_s(path)
    return RecordingFigures(
        path, tuple(problems), result.object_name if result else "",
        (result.method or "pregrasp") if result else "",  # FetchRecord: "" = pregrasp
        bool(result.success) if result else False,
        held.min_clearance_m, finger_ratio, finger, arm_ratio, arm, rotation_error,
        float(np.median(lags)) if len(lags) else math.nan,
        float(lags.max()) if len(lags) else math.nan)
