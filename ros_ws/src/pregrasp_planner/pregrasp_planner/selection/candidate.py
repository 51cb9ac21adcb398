"""What transition selection is asked (`SelectionConfig`) and what it gives per orientation
(`Candidate`): shared by the one-at-a-time evaluation (:mod:`.transition`) and the batched,
cached one (:mod:`.orientations`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in

__all__ = ["STAGE", "MIN_THETA_STEP_DEG", "MIN_IK_FREE_STEP_RAD", "SelectionConfig", "Candidate",
           "SelectionResult", "infeasible"]

STAGE = "selection"
#: Least orientation step [deg] (3600 orientations): the step sizes the work, and 1e-9 asked
#: for terabytes.
MIN_THETA_STEP_DEG = 0.1
#: Least IK free-joint step [rad], as the rotation planner's.
MIN_IK_FREE_STEP_RAD = 0.01


@dataclass(frozen=True)
class SelectionConfig:
    """Settings of transition selection; defaults are the paper's (Section V-A).

    Attributes:
        theta_step_deg: orientation sampling step [deg]; 10 gives 36 orientations, the least
            allowed (0.1) 3600.
        grasps_per_region: grasps per grasp region, spread evenly over the rotation about the
            handle axis (the region's roll bounds), as in Section V-A; at most 1000.
        percentile: threshold percentile t in (0, 100].
        method: "pregrasp" samples every theta; "direct" evaluates only theta_i.
        ik_free_step_rad: step of the IK solver's free-joint (J3) sweep [rad], at least 0.01
            (~630 J3 values per pose; a smaller step only multiplies the work).
        carry_travel_slack_rad: with a destination, keep the configurations whose J1 travel
            to the destination is at most the orientation's least travel plus this [rad]
            (inf keeps all, the paper's selection).
    """

    theta_step_deg: float = 10.0
    grasps_per_region: int = 3
    percentile: float = 10.0
    method: Literal["pregrasp", "direct"] = "pregrasp"
    ik_free_step_rad: float = 0.1
    carry_travel_slack_rad: float = 1.0

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("theta_step_deg", in_range(self.theta_step_deg, MIN_THETA_STEP_DEG, 360.0),
             f"in [{MIN_THETA_STEP_DEG}, 360]"),
            ("grasps_per_region", is_int_in(self.grasps_per_region, 1, 1000),
             "an integer in [1, 1000]"),
            ("percentile", in_range(self.percentile, 0.0, 100.0, lo_open=True), "in (0, 100]"),
            ("method", self.method in ("pregrasp", "direct"), "'pregrasp' or 'direct'"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, MIN_IK_FREE_STEP_RAD, 1.0),
             f"in [{MIN_IK_FREE_STEP_RAD}, 1]"),
            ("carry_travel_slack_rad",
             in_range(self.carry_travel_slack_rad, 0.0, math.inf, allow_inf=True),
             ">= 0 (inf allowed)"),
        ])


@dataclass(frozen=True, eq=False)
class Candidate:
    """One sampled orientation.

    Attributes:
        theta_rad: object yaw about its pivot [rad].
        configurations: (N, 7) collision-free IK solutions over all grasps [rad].
        costs: (N,) payload cost c(q) of each [1/N].
        grasp_indices: (N,) which sampled grasp each configuration realises.
        percentile_cost: percentile(c, t) [1/N]; inf when N = 0.
        score: s = percentile_cost / N; inf when N = 0.
        infeasible_reason: why N = 0 ('' when feasible).
        ik_solutions: IK solutions found before collision filtering.
        dropped_for_carry: collision-free configurations left out for their J1 travel to the
            destination (0 without a destination).
    """

    theta_rad: float
    configurations: np.ndarray
    costs: np.ndarray
    grasp_indices: np.ndarray
    percentile_cost: float
    score: float
    infeasible_reason: str = ""
    ik_solutions: int = 0
    dropped_for_carry: int = 0

    @property
    def num_configurations(self) -> int:
        return int(self.configurations.shape[0])


@dataclass(frozen=True, eq=False)
class SelectionResult:
    """Outcome of a selection.

    Attributes:
        theta_initial_rad, theta_target_rad: presented and selected orientation [rad].
        target_configurations: q_t(theta_t), (m, 7) [rad], sorted by cost.
        target_costs: (m,) [1/N].
        candidates: every sampled orientation, in sampling order.
        planning_time_s: wall clock [s].
        counts: work done ('ik_calls', 'ik_solutions', 'collision_checks', 'cost_evaluations').
    """

    theta_initial_rad: float
    theta_target_rad: float
    target_configurations: np.ndarray
    target_costs: np.ndarray
    candidates: tuple[Candidate, ...]
    planning_time_s: float
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def target(self) -> Candidate:
        return min(self.candidates, key=lambda c: c.score)


def infeasible(theta_rad: float, reason: str, ik_solutions: int = 0) -> Candidate:
    """A candidate with no configuration: score inf, and why."""
    return Candidate(theta_rad, np.zeros((0, 7)), np.zeros(0), np.zeros(0, dtype=int), math.inf,
                     math.inf, reason, ik_solutions)
