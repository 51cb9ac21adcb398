"""Settings of transport planning (:mod:`.planner`, :mod:`.goals`) and the stage name of its
errors."""
from __future__ import annotations

import math
from dataclasses import dataclass

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in

__all__ = ["TransportConfig", "STAGE"]

STAGE = "transport"


@dataclass(frozen=True)
class TransportConfig:
    """Settings of transport planning (lengths m, angles rad, times s).

    Attributes:
        time_limit_s: wall-clock budget of the whole query.
        tolerance_rad: allowed object tilt, in (0, pi/2); None = the object's
            ``upright_tolerance_rad`` (the paper: 6 deg kettle, 10 deg pan).
        goal_samples: object poses sampled in the destination region.
        max_goals: valid goal configurations (the goal tree's roots).
        ik_free_step_rad: J3 sweep step of the goal and carry IK.
        lift_height_m / place_height_m: straight vertical lift at the start / descent at the
            end (0 disables). Only the lift may bring the object closer than
            ``collision.model.HELD_CLEARANCE_M`` to its support (it starts on it), so it must
            rise at least that far; the descent ends that far above the destination surface
            and the release drops the object from there.
        lift_step_m: Cartesian step of the lift.
        max_step_rad: CBiRRT step and largest joint step (max-norm) between output points.
        edge_check_rad: validity-check spacing along each step while planning; the default
            (= max_step_rad) checks step ends only, the final check catches what it misses.
        check_step_rad: spacing (max-norm) of the final dense verification.
        margin: fraction of tol that projection keeps free (tol_inner = tol (1 - margin)).
        shortcut_iterations: constrained shortcut attempts on the path (0 = none).
        greedy_carry: try the greedy lift-carry-lower walk before CBiRRT.
        task_space_bias: probability that CBiRRT samples a comfortable upright configuration
            over the route instead of a uniform joint configuration.
        carry_clearance_m: greedy carry height above the higher end of the transport.
        carry_height_m / carry_margin_m: how far above the higher end / beside the ends the
            task-space samples may lie.
        max_attempts: planning attempts when a path fails the final verification.

    Every count and step that sizes work is bounded (``__post_init__``): the smallest steps
    are 1e-4 (m or rad) and the counts at most 100 000, so no setting asks for unbounded
    memory or an uninterruptible check.
    """

    time_limit_s: float = 60.0
    tolerance_rad: float | None = None
    goal_samples: int = 60
    max_goals: int = 40
    ik_free_step_rad: float = 0.2
    lift_height_m: float = 0.05
    place_height_m: float = 0.05
    lift_step_m: float = 0.005
    max_step_rad: float = 0.05
    edge_check_rad: float = 0.05
    check_step_rad: float = 0.01
    margin: float = 0.15
    shortcut_iterations: int = 30
    greedy_carry: bool = True
    task_space_bias: float = 0.5
    carry_clearance_m: float = 0.05
    carry_height_m: float = 0.3
    carry_margin_m: float = 0.15
    max_attempts: int = 3

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("time_limit_s", in_range(self.time_limit_s, 0.0, 1e6, lo_open=True),
             "in (0, 1e6]"),
            ("tolerance_rad", self.tolerance_rad is None or in_range(
                self.tolerance_rad, 0.0, 0.5 * math.pi, lo_open=True, hi_open=True),
             "in (0, pi/2) rad or None"),
            ("goal_samples", is_int_in(self.goal_samples, 1, 100_000),
             "an integer in [1, 100000]"),
            ("max_goals", is_int_in(self.max_goals, 1, 100_000), "an integer in [1, 100000]"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, 0.01, 1.0), "in [0.01, 1]"),
            ("lift_height_m", in_range(self.lift_height_m, 0.0, 0.5), "in [0, 0.5] m"),
            ("place_height_m", in_range(self.place_height_m, 0.0, 0.5), "in [0, 0.5] m"),
            ("lift_step_m", in_range(self.lift_step_m, 1e-4, 0.05), "in [0.0001, 0.05] m"),
            ("max_step_rad", in_range(self.max_step_rad, 0.0, 0.5, lo_open=True),
             "in (0, 0.5] rad"),
            ("edge_check_rad", in_range(self.edge_check_rad, 1e-4, self.max_step_rad),
             "in [0.0001, max_step_rad]"),
            ("check_step_rad", in_range(self.check_step_rad, 1e-4, self.max_step_rad),
             "in [0.0001, max_step_rad]"),
            ("margin", in_range(self.margin, 0.0, 1.0, lo_open=True, hi_open=True), "in (0, 1)"),
            ("shortcut_iterations", is_int_in(self.shortcut_iterations, 0, 100_000),
             "an integer in [0, 100000]"),
            ("greedy_carry", isinstance(self.greedy_carry, bool), "a bool"),
            ("task_space_bias", in_range(self.task_space_bias, 0.0, 1.0), "in [0, 1]"),
            ("carry_clearance_m", in_range(self.carry_clearance_m, 0.0, 1.0), "in [0, 1] m"),
            ("carry_height_m", in_range(self.carry_height_m, 0.0, 1.0), "in [0, 1] m"),
            ("carry_margin_m", in_range(self.carry_margin_m, 0.0, 1.0), "in [0, 1] m"),
            ("max_attempts", is_int_in(self.max_attempts, 1, 100_000),
             "an integer in [1, 100000]"),
        ])
