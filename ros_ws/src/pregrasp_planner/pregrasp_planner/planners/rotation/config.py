"""Settings of the caging rotation (:mod:`.planner`, :mod:`.steps`) and of its caging-set
precomputation (:mod:`.caging`), and the stage name of their errors."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, Mapping

import numpy as np

from wam_description.scene import geometry as geo

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in
from pregrasp_planner.errors import ErrorCode, PlanningError

__all__ = ["APPROACH_PRESHAPES", "CAGING_PRESHAPES", "CagingConfig", "LIMITS",
           "MAX_CAGING_CANDIDATES", "RotationConfig", "STAGE"]

STAGE = "rotation"
#: Most caging candidates of one object (bar positions x rolls x standoffs x 2 sides; the
#: defaults give 1152 for the kettle, 1728 for the watering can, 3456 for the skillet). Each
#: candidate takes milliseconds of sweeps, so 20 000 is a few minutes of work once (then cached).
MAX_CAGING_CANDIDATES = 20_000
#: Most configured standoffs.
MAX_STANDOFFS = 10
#: Most pivot perturbations (each adds two sweeps per hand perturbation and candidate).
MAX_PIVOT_PERTURBATIONS = 10
#: Least pivot sweep step [deg] (the sweep limit, at most 90 deg, over this many steps).
MIN_SWEEP_STEP_DEG = 0.01


#: The caging preshapes (``wam_parameters.HAND_PRESHAPES``) -> the bar's direction in the grasp
#: frame, as the angle [rad] about the grasp z axis from its x axis: 'cage' holds the bar along
#: the F1/F2 spread axis (x), the curled fingers hooked round it from both sides; 'spread_cage'
#: holds it along y, between F1 and F2 spread to face each other (F3 open).
CAGING_PRESHAPES: Mapping[str, float] = MappingProxyType({"cage": 0.0,
                                                          "spread_cage": 0.5 * math.pi})
#: The hand shape the approach to a caging grasp comes in with, per caging preshape: half way
#: there on the fingers' closing line, so neither the flat open fingers (0.14 m sideways, into
#: the object's body or the table at most caging poses) nor the curled cage (which would have to
#: hook through the handle) has to pass anything; the hand closes from it where the approach
#: ends (issue 13.1-2).
APPROACH_PRESHAPES: Mapping[str, str] = MappingProxyType({"cage": "pre_cage",
                                                          "spread_cage": "pre_spread_cage"})


@dataclass(frozen=True)
class CagingConfig:
    """Settings of the caging-set precomputation (candidates: :mod:`.caging_candidates`).

    Attributes:
        bar_step_m: spacing of the grasp positions along the handle bar [m] (1 cm: a third of
            the 3.2 cm finger width, so neighbouring grasps overlap on the bar).
        roll_step_deg: spacing of the approach directions around the bar [deg]; a full circle,
            so it must divide 360. 10 deg: the kettle cages up to 50 deg of roll (its body
            blocks more), which is what reaches it with the handle turned 20 deg away; 15 deg
            steps stop at 45 deg.
        standoffs_m: distances of the bar axis in front of the grasp origin along the approach
            [m]; those that would put the bar outside the cage volume are skipped. 1.5-3 cm in
            5 mm steps: nearer the palm the fingertips reach past the bar into a body 3-4 cm
            behind it (kettle, watering can), farther out the bar meets the curled distal links.
        pivot_perturbations_deg: pivot-angle perturbations [deg] checked in both directions.
        hand_offset_m: hand translation perturbation along each grasp axis [m].
        hand_tilt_deg: hand rotation perturbation about each grasp axis [deg].
        sweep_step_deg: pivot sweep step [deg]; at 0.25 m from the pivot, 1 deg moves the handle
            4.4 mm, well below the 2.2-3.2 cm finger and handle thicknesses, so no contact is
            stepped over.
        sweep_limit_deg: a sweep this long without contact is an escape [deg].
    """

    bar_step_m: float = 0.01
    roll_step_deg: float = 10.0
    standoffs_m: tuple[float, ...] = (0.015, 0.02, 0.025, 0.03)
    pivot_perturbations_deg: tuple[float, ...] = (2.0, 5.0)
    hand_offset_m: float = 0.003
    hand_tilt_deg: float = 3.0
    sweep_step_deg: float = 1.0
    sweep_limit_deg: float = 30.0

    def __post_init__(self) -> None:
        n_roll = 360.0 / self.roll_step_deg if in_range(self.roll_step_deg, 1.0, 180.0) else 0.5
        checks = [
            (in_range(self.bar_step_m, 0.001, 0.1),
             f"bar_step_m must be in [0.001, 0.1], got {self.bar_step_m!r}"),
            (in_range(self.roll_step_deg, 1.0, 180.0) and abs(n_roll - round(n_roll)) < 1e-9,
             f"roll_step_deg must be in [1, 180] and divide 360, got {self.roll_step_deg!r}"),
            (1 <= len(self.standoffs_m) <= MAX_STANDOFFS
             and all(in_range(s, -0.05, 0.1) for s in self.standoffs_m)
             and len(set(self.standoffs_m)) == len(self.standoffs_m),
             f"standoffs_m must be 1 to {MAX_STANDOFFS} distinct values in [-0.05, 0.1] m, "
             f"got {self.standoffs_m!r}"),
            (round(n_roll) * len(self.standoffs_m) * 2 <= MAX_CAGING_CANDIDATES,
             f"roll_step_deg and standoffs_m must give at most {MAX_CAGING_CANDIDATES} "
             f"candidates per bar position (range [1, {MAX_CAGING_CANDIDATES}]), got "
             f"{round(n_roll)} x {len(self.standoffs_m)} x 2"),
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
        start_grasps: caging grasps with valid configurations that seed the search: grasps are
            tried nearest the hand's pose at the reference configuration first (position [m] +
            0.1 m per rad of rotation), until this many gave starts. The geometric caging sets
            hold up to thousands of grasps (the skillet's ~2300), and IK for every one of them
            took seconds; 40 grasps x 3 solutions is still more starts than the search uses.
        direction: 'shortest' or 'both' (module docstring).
        ik_free_step_rad: the IK solver's J3 sweep step [rad].
        caging: the caging-set precomputation settings.
        hand_preshapes: the caging preshapes (:data:`CAGING_PRESHAPES`) tried in this order,
            each with its own caging set and search; the first that turns the object is the
            result (a fallback over preshapes: the 'cage' hook first, as before the second
            preshape existed; a regrasp from one preshape to the other is not modelled).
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
    start_grasps: int = 40
    closed_theta_deg: float = 1.0
    closed_q_rad: float = 0.35
    direction: Literal["shortest", "both"] = "shortest"
    ik_free_step_rad: float = 0.1
    caging: CagingConfig = field(default_factory=CagingConfig)
    hand_preshapes: tuple[str, ...] = ("cage", "spread_cage")

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            (name, is_int_in(getattr(self, name), lo, hi), f"an integer in [{lo}, {hi}]")
            if isinstance(getattr(RotationConfig, name), int)  # integers where the default is
            else (name, in_range(getattr(self, name), lo, hi), f"in [{lo}, {hi}]")
            for name, (lo, hi) in LIMITS.items()])
        check_fields(STAGE, self, [  # the numbers are valid now
            ("theta_spread_deg", self.theta_spread_deg < self.theta_step_deg,
             f"below theta_step_deg ({self.theta_step_deg!r})"),
            ("min_theta_step_deg", self.min_theta_step_deg <= self.theta_step_deg,
             f"at most theta_step_deg ({self.theta_step_deg!r})"),
            ("direction", self.direction in ("shortest", "both"), "'shortest' or 'both'"),
            ("caging", isinstance(self.caging, CagingConfig), "a CagingConfig"),
            ("hand_preshapes", isinstance(self.hand_preshapes, tuple) and self.hand_preshapes
             and all(p in CAGING_PRESHAPES for p in self.hand_preshapes)
             and len(set(self.hand_preshapes)) == len(self.hand_preshapes),
             f"a non-empty tuple of distinct names from {sorted(CAGING_PRESHAPES)}"),
        ])

    @property
    def max_step_deg(self) -> float:
        """The largest object turn of one search step [deg] (theta_step_deg +
        theta_spread_deg; steps are halved from there, never grown)."""
        return self.theta_step_deg + self.theta_spread_deg


#: Allowed [min, max] of every numeric RotationConfig field (integers where the default is);
#: also the ranges of the rotation planner's ROS parameters (nodes/node_params.py).
LIMITS: dict[str, tuple[float, float]] = {
    "max_expansions": (1, 1_000_000), "theta_step_deg": (0.1, 45.0),
    "theta_spread_deg": (0.0, 45.0), "theta_samples": (1, 20),
    "min_theta_step_deg": (0.01, 45.0), "grasp_candidates": (1, 50),
    "regrasp_candidates": (0, 50), "ik_solutions": (1, 50), "max_joint_step_rad": (0.01, 3.0),
    "heuristic_weight": (0.0, 100.0), "interpolation_step_rad": (1e-3, 0.5),
    "interpolation_theta_deg": (0.01, 10.0),
    "verify_step_rad": (1e-4, 0.5), "verify_theta_deg": (0.001, 10.0),
    "start_solutions_per_grasp": (1, 100), "start_grasps": (1, MAX_CAGING_CANDIDATES),
    "ik_free_step_rad": (0.01, 1.0), "closed_theta_deg": (0.01, 45.0),
    "closed_q_rad": (0.01, 10.0),
}
