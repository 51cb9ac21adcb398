"""Settings of the caging rotation (:mod:`.planner`, :mod:`.steps`) and of its caging-set
precomputation (:mod:`.caging`), and the stage name of their errors."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from wam_description.scene import geometry as geo

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in
from pregrasp_planner.errors import ErrorCode, PlanningError

__all__ = ["CagingConfig", "MAX_CAGING_CANDIDATES", "RotationConfig", "STAGE"]

STAGE = "rotation"
#: Most caging-grid candidates (the product of ``CagingConfig.grid_counts``; the default grid
#: has 189). Each candidate takes milliseconds of sweeps, so 20 000 is minutes of work once
#: (then cached); 50 per coordinate on all six would be 1.6e10.
MAX_CAGING_CANDIDATES = 20_000
#: Most pivot perturbations (each adds two sweeps per hand perturbation and candidate).
MAX_PIVOT_PERTURBATIONS = 10
#: Least pivot sweep step [deg] (the sweep limit, at most 90 deg, over this many steps).
MIN_SWEEP_STEP_DEG = 0.01


@dataclass(frozen=True)
class CagingConfig:
    """Settings of the caging-set precomputation.

    Attributes:
        grid_counts: candidates per caging-TSR coordinate (x, y, z [m], roll, pitch, yaw [rad]);
            degenerate coordinates collapse to one value (``TaskSpaceRegion.grid``).
        pivot_perturbations_deg: pivot-angle perturbations [deg] checked in both directions.
        hand_offset_m: hand translation perturbation along each grasp axis [m].
        hand_tilt_deg: hand rotation perturbation about each grasp axis [deg].
        sweep_step_deg: pivot sweep step [deg]; at 0.25 m from the pivot, 1 deg moves the handle
            4.4 mm, well below the 2.2-3.2 cm finger and handle thicknesses, so no contact is
            stepped over.
        sweep_limit_deg: a sweep this long without contact is an escape [deg].
    """

    grid_counts: tuple[int, int, int, int, int, int] = (7, 1, 3, 9, 1, 1)
    pivot_perturbations_deg: tuple[float, ...] = (2.0, 5.0)
    hand_offset_m: float = 0.003
    hand_tilt_deg: float = 3.0
    sweep_step_deg: float = 1.0
    sweep_limit_deg: float = 30.0

    def __post_init__(self) -> None:
        checks = [
            (len(self.grid_counts) == 6 and all(isinstance(c, int) and 1 <= c <= 50
                                                 for c in self.grid_counts),
             f"grid_counts must be six integers in [1, 50], got {self.grid_counts}"),
            (math.prod(self.grid_counts) <= MAX_CAGING_CANDIDATES,
             f"grid_counts must have a product (candidates) in [1, {MAX_CAGING_CANDIDATES}], "
             f"got {self.grid_counts} ({math.prod(self.grid_counts)})"),
            (len(self.pivot_perturbations_deg) <= MAX_PIVOT_PERTURBATIONS,
             f"pivot_perturbations_deg must have 0 to {MAX_PIVOT_PERTURBATIONS} values (range "
             f"[0, {MAX_PIVOT_PERTURBATIONS}]), got {len(self.pivot_perturbations_deg)}: "
             f"{self.pivot_perturbations_deg}"),
            (all(math.isfinite(d) and 0.0 < d < 90.0 for d in self.pivot_perturbations_deg),
             f"pivot_perturbations_deg must be in (0, 90), got {self.pivot_perturbations_deg}"),
            (math.isfinite(self.hand_offset_m) and 0.0 <= self.hand_offset_m <= 0.02,
             f"hand_offset_m must be in [0, 0.02], got {self.hand_offset_m}"),
            (math.isfinite(self.hand_tilt_deg) and 0.0 <= self.hand_tilt_deg <= 15.0,
             f"hand_tilt_deg must be in [0, 15], got {self.hand_tilt_deg}"),
            (math.isfinite(self.sweep_step_deg)
             and MIN_SWEEP_STEP_DEG <= self.sweep_step_deg <= 5.0,
             f"sweep_step_deg must be in [{MIN_SWEEP_STEP_DEG}, 5], got {self.sweep_step_deg}"),
            (math.isfinite(self.sweep_limit_deg)
             and max(self.pivot_perturbations_deg, default=0.0) <= self.sweep_limit_deg <= 90.0,
             f"sweep_limit_deg must be in [max perturbation, 90], got {self.sweep_limit_deg}"),
        ]
        for ok, message in checks:
            if not ok:
                raise PlanningError(STAGE, ErrorCode.INVALID_GOAL, message)

    def hand_perturbations(self) -> np.ndarray:
        """(13, 4, 4) hand offsets in the grasp frame: identity, then +-offset along and
        +-tilt about x, y, z."""
        out = [np.eye(4)]
        tilt = math.radians(self.hand_tilt_deg)
        for axis in range(3):
            for s in (-1.0, 1.0):
                d = np.zeros(6)
                d[axis] = s * self.hand_offset_m
                out.append(geo.displacement_pose(d))
                d = np.zeros(6)
                d[3 + axis] = s * tilt
                out.append(geo.displacement_pose(d))
        return np.array(out)



@dataclass(frozen=True)
class RotationConfig:
    """Settings of the caging-rotation search (see the module docstring for their roles).

    Attributes:
        max_expansions: node expansions before giving up; 200 is the paper's limit (Sec. V-A).
        theta_step_deg, theta_spread_deg: object turn per step [deg], drawn uniformly from
            step +- spread (clipped at the goal).
        theta_samples: theta steps drawn per expansion.
        min_theta_step_deg: when no sampled step gives a valid child, the steps are halved
            and redrawn, down to this turn [deg] (needed near wrist singularities).
        grasp_candidates: caging grasps tried per theta step (the current one + neighbours).
        regrasp_candidates: neighbouring grasps tried per expansion with the object still
            (the hand re-grasps within the cage); 0 disables.
        ik_solutions: nearest IK solutions tried per grasp pose.
        max_joint_step_rad: largest max-norm joint change between nodes [rad].
        heuristic_weight: h per rad of remaining turn [rad of joint motion per rad]. Turning
            these objects by 1 rad takes 1.0-1.7 rad of joint-space (L2) motion (kettle,
            skillet), up to ~2.5 next to a wrist singularity (watering can). 4.0 over-estimates
            that on purpose: a greedy, weighted A* dives toward the goal and backtracks locally,
            which is what fits the paper's 200 expansions (1.3, the "true" ratio, runs out of
            expansions on the watering can; 4.0 succeeded on every seed tried, paths ~10-20 %
            longer than with 2.0).
        closed_theta_deg, closed_q_rad: closed-set cells: a node whose (theta bin [deg], grasp,
            q cell [rad]) was expanded is skipped.
        interpolation_step_rad, interpolation_theta_deg: collision-check resolution along an
            edge: max-norm joint motion [rad] / object turn [deg] between checked points.
        verify_step_rad, verify_theta_deg: the same for the final dense collision check of the
            path found (refined where the hand skims furniture, :mod:`.dense_check`); an edge
            that fails it is dropped and the search goes on. At 0.05 rad alone, 3 of 76
            experiment rotations had a fingertip graze the table between checked points.
        start_solutions_per_grasp: IK solutions per caging grasp kept as start (and goal
            feasibility) candidates, nearest to the reference configuration first.
        direction: 'shortest' or 'both' (module docstring).
        ik_free_step_rad: the IK solver's J3 sweep step [rad].
        caging: the caging-set precomputation settings.
    """

    max_expansions: int = 200
    theta_step_deg: float = 7.5
    theta_spread_deg: float = 2.5
    theta_samples: int = 2
    min_theta_step_deg: float = 1.0
    grasp_candidates: int = 3
    regrasp_candidates: int = 1
    ik_solutions: int = 3
    max_joint_step_rad: float = 0.35
    heuristic_weight: float = 4.0
    interpolation_step_rad: float = 0.05
    interpolation_theta_deg: float = 1.0
    verify_step_rad: float = 0.01
    verify_theta_deg: float = 0.5
    start_solutions_per_grasp: int = 3
    closed_theta_deg: float = 1.0
    closed_q_rad: float = 0.35
    direction: Literal["shortest", "both"] = "shortest"
    ik_free_step_rad: float = 0.1
    caging: CagingConfig = field(default_factory=CagingConfig)

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            (name, is_int_in(getattr(self, name), lo, hi), f"an integer in [{lo}, {hi}]")
            if isinstance(getattr(RotationConfig, name), int)  # integers where the default is
            else (name, in_range(getattr(self, name), lo, hi), f"in [{lo}, {hi}]")
            for name, (lo, hi) in _LIMITS.items()])
        check_fields(STAGE, self, [  # the numbers are valid now
            ("theta_spread_deg", self.theta_spread_deg < self.theta_step_deg,
             f"below theta_step_deg ({self.theta_step_deg!r})"),
            ("min_theta_step_deg", self.min_theta_step_deg <= self.theta_step_deg,
             f"at most theta_step_deg ({self.theta_step_deg!r})"),
            ("direction", self.direction in ("shortest", "both"), "'shortest' or 'both'"),
            ("caging", isinstance(self.caging, CagingConfig), "a CagingConfig"),
        ])


#: Allowed [min, max] of every numeric RotationConfig field (integers where the default is).
_LIMITS: dict[str, tuple[float, float]] = {
    "max_expansions": (1, 1_000_000), "theta_step_deg": (0.1, 45.0),
    "theta_spread_deg": (0.0, 45.0), "theta_samples": (1, 20),
    "min_theta_step_deg": (0.01, 45.0), "grasp_candidates": (1, 50),
    "regrasp_candidates": (0, 50), "ik_solutions": (1, 50), "max_joint_step_rad": (0.01, 3.0),
    "heuristic_weight": (0.0, 100.0), "interpolation_step_rad": (1e-3, 0.5),
    "interpolation_theta_deg": (0.01, 10.0),
    "verify_step_rad": (1e-4, 0.5), "verify_theta_deg": (0.001, 10.0), "start_solutions_per_grasp": (1, 100),
    "ik_free_step_rad": (0.01, 1.0), "closed_theta_deg": (0.01, 45.0),
    "closed_q_rad": (0.01, 10.0),
}
