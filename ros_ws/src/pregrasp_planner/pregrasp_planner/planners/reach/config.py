"""Settings of the reach planner (:mod:`.planner`) and the stage name of its errors."""
from __future__ import annotations

from dataclasses import dataclass

from wam_description.models.wam_parameters import HAND_PRESHAPES

from pregrasp_planner.config_checks import check_fields, in_range, is_int_in

__all__ = ["AVOID_GRASP_ANGLE_RAD", "AVOID_GRASP_POSITION_M", "MAX_GOAL_CONFIGURATIONS",
           "ReachConfig", "STAGE"]

STAGE = "reach"
#: Most goal configurations a caller may give one query (each is limit- and collision-checked
#: before planning; a selection gives tens to hundreds).
MAX_GOAL_CONFIGURATIONS = 100_000
#: A goal repeats an avoided grasp (``plan_reach(avoid_grasps_of=...)``) when its hand pose on
#: the object is within this distance [m] and this rotation [rad] of the avoided one: the
#: transport's refusals (a blocked lift, no clear placement) come from where the hand holds
#: the object, and a grasp a few mm or degrees away holds it the same way.
AVOID_GRASP_POSITION_M = 0.01
AVOID_GRASP_ANGLE_RAD = 0.0872664626  # 5 deg


@dataclass(frozen=True)
class ReachConfig:
    """Settings of the reach planner.

    Attributes:
        time_limit_s: wall-clock budget of one query [s] (the paper's 60 s), goal sampling,
            planning and simplification included.
        simplify: shortcut and smooth the RRT path (OMPL ``simplifySolution``).
        max_goals: at most this many goal configurations go to the planner (configuration goals:
            the first ones, i.e. the cheapest of a selection; region goals: a seeded subset).
        region_goal_samples: grasp poses sampled over the grasp regions in region mode.
        range_rad: RRTConnect extension step [rad]. 1.0 rather than 0.3: the reaches start far
            from the object (home) and most of the space is free, so long extensions pay;
            measured over 21 region reaches 1.9 -> 0.73 s median (watering can 10-15 -> 2-3 s)
            and over 13 caging approaches 1.1 -> 0.55 s, same successes.
        validity_resolution: motion-check step as a fraction of the joint space's extent
            (~13.1 rad for the WAM: 0.004 checks every ~0.05 rad, up to ~5 cm at the hand).
            Coarse on purpose: the dense check at ``verify_step_rad`` catches what it misses
            and repairs that segment; 0.0015 doubled the median approach time (2.6 -> 1.0 s
            over 16 problems) for no change in success.
        verify_step_rad: step of the final dense check of the returned path [rad].
        limit_tolerance_rad: a start or goal this close outside a joint limit is clipped onto it
            (joint encoders and rounding); farther out is an error [rad].
        ik_free_step_rad: free-joint sweep step of IK in region mode [rad].
        output_step_rad: the returned path is resampled so that consecutive waypoints are at
            most this far apart [rad] (a dense path, as the trajectory tools and the path
            validators expect); 0 returns the simplified polyline's vertices only.
        hand_preshape: the hand's shape during the reach: 'open' to grasp, 'cage' for the
            approach to a caging grasp (the hand is pre-shaped before it moves).
        shoulder_crossing_samples: configurations with J2 = 0 sampled (seeded) to find whether
            the shoulder can change branch; if none is collision-free, goals across it are
            left out as unreachable (:mod:`.shoulder`). 0: never leave them out; at most 10,000
            (~0.25 s, not interruptible).

    Every step and count that sizes work has a lower / upper bound (``__post_init__``): the
    motion checks, the final dense check and the resampling are not interruptible, so a
    step of 1e-9 would run for hours.
    """

    time_limit_s: float = 60.0
    simplify: bool = True
    max_goals: int = 200
    region_goal_samples: int = 60
    range_rad: float = 1.0
    validity_resolution: float = 0.004
    verify_step_rad: float = 0.005
    limit_tolerance_rad: float = 1e-6
    ik_free_step_rad: float = 0.1
    output_step_rad: float = 0.05
    hand_preshape: str = "open"
    shoulder_crossing_samples: int = 500

    def __post_init__(self) -> None:
        check_fields(STAGE, self, [
            ("time_limit_s", in_range(self.time_limit_s, 0.0, 1e6, lo_open=True),
             "in (0, 1e6]"),
            ("simplify", isinstance(self.simplify, bool), "a bool"),
            ("max_goals", is_int_in(self.max_goals, 1, MAX_GOAL_CONFIGURATIONS),
             f"an integer in [1, {MAX_GOAL_CONFIGURATIONS}]"),
            ("region_goal_samples", is_int_in(self.region_goal_samples, 1, 10**5),
             "an integer in [1, 100000]"),
            ("range_rad", in_range(self.range_rad, 0.0, 100.0, lo_open=True), "in (0, 100]"),
            ("validity_resolution", in_range(self.validity_resolution, 1e-5, 0.1),
             "in [1e-05, 0.1]"),
            ("verify_step_rad", in_range(self.verify_step_rad, 1e-4, 1.0), "in [0.0001, 1]"),
            ("limit_tolerance_rad", in_range(self.limit_tolerance_rad, 0.0, 0.1), "in [0, 0.1]"),
            ("ik_free_step_rad", in_range(self.ik_free_step_rad, 0.01, 1.0), "in [0.01, 1]"),
            ("output_step_rad", self.output_step_rad == 0.0
             or in_range(self.output_step_rad, 1e-3, 10.0), "0 or in [0.001, 10]"),
            ("hand_preshape", self.hand_preshape in HAND_PRESHAPES,
             f"one of {sorted(HAND_PRESHAPES)}"),
            ("shoulder_crossing_samples", is_int_in(self.shoulder_crossing_samples, 0, 10_000),
             "an integer in [0, 10000]"),
        ])
