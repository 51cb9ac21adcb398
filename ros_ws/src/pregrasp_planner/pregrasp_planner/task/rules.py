"""The fetch's rules, in one place: which failures fall back, which are retried, the time limit
of the first reach, and when two orientations are the same.

`task.sequence.run_fetch` applies them; the library's `plan_fetch` and the orchestrator node
both run that sequence, so the rules cannot drift apart.
"""
from __future__ import annotations

from typing import Iterable, Protocol

import numpy as np
from wam_description.scene.geometry import SAME_ANGLE_TOL_RAD, same_angle

from pregrasp_planner.errors import ErrorCode

#: Rotation failures that mean "this rotation is impossible from here", after which the fetch
#: falls back to a direct grasp at theta_i (the paper's fallback, Section V-A). TIMEOUT is the
#: planner's own time limit on the approach/rotation search; a planner that does not answer at
#: all is NODE_UNAVAILABLE and ends the fetch, as do CANCELED, INVALID_GOAL and INTERNAL_ERROR
#: (a fallback would hide a bug or a stop request).
ROTATION_FALLBACK_CODES = frozenset({
    ErrorCode.NOT_CAGEABLE, ErrorCode.EXPANSIONS_EXHAUSTED, ErrorCode.PLANNING_FAILED,
    ErrorCode.GOAL_UNREACHABLE, ErrorCode.GOAL_IN_COLLISION, ErrorCode.NO_IK_SOLUTION,
    ErrorCode.ALL_IK_IN_COLLISION, ErrorCode.START_IN_COLLISION, ErrorCode.TIMEOUT,
})
#: Reach failures after which the reach to q_t is retried to the whole grasp region (the few
#: cheapest goals can all be hard to reach, or all lie across a shoulder the arm cannot
#: cross: GOAL_UNREACHABLE, planners.reach.shoulder).
REACH_RETRY_CODES = frozenset({ErrorCode.PLANNING_FAILED, ErrorCode.TIMEOUT,
                               ErrorCode.GOAL_IN_COLLISION, ErrorCode.GOAL_UNREACHABLE})
#: Transport failures that say the reached grasp cannot be carried (the lift is blocked, or the
#: object fits nowhere clear at the destination held that way), proven before its search:
#: the reach is re-planned once to the whole grasp region with that grasp left out. In the
#: grid at d9a6347, 19 trials failed so after the reach (a 20th came from selection, fixed in
#: selection.carry_travel); in 18 of them another seed succeeded with the same method at the
#: same orientation: the refusal was of one grasp, not of the orientation.
TRANSPORT_REGRASP_CODES = frozenset({ErrorCode.START_IN_COLLISION, ErrorCode.GOAL_IN_COLLISION})
#: Time limit [s] of that first reach to q_t when the retry is possible (the retry gets the
#: reach's full limit), and of the approach to the rotation's first caging grasp (its failure
#: falls back to the direct grasp). In the seed-0 experiments the slowest of 110 successful
#: reaches to q_t took 4.6 s, while each of the 13 that failed used its whole 60 s before the
#: retry; in the grid at d9a6347 the slowest of 434 successful approaches took 2.5 s, while the
#: 5 that failed (kettle at 40 deg, every seed) each ran the whole 60 s before the fallback.
#: Cut to 10 s then; at 10 s the grid at 88310b1b58da has 653 successful first reaches to q_t
#: (slowest 2.53 s, 99th percentile 1.28 s) and 473 approaches (slowest 2.47 s), one trial
#: per core at load ~2, while each of the 36 failed first reaches (19 of the 32 pregrasp
#: successes over 5 s) spent its 10 s before the retry succeeded in 0.0-1.4 s: 4 s, 1.6 x the
#: slowest success. At 4 s (the pregrasp grid at 30a72e8, docs/results/pregrasp_speed.jsonl)
#: the slowest of 540 successful first reaches took 1.53 s (99th percentile 0.92 s), of 435
#: approaches 1.40 s, while the 16 kettle fallbacks' first reaches and 9 of the 24 plans over
#: 5 s spent the whole 4 s: 2.5 s, again 1.6 x the slowest success.
TARGET_REACH_TIME_LIMIT_S = 2.5
# When two orientations are the same (no rotation needed; the fallback reuses the selection's
# candidate at theta_i) is decided by `same_angle` of the scene geometry, which the rotation
# planner uses too; re-exported here with the other rules.
__all__ = ["REACH_RETRY_CODES", "ROTATION_FALLBACK_CODES", "SAME_ANGLE_TOL_RAD",
           "TARGET_REACH_TIME_LIMIT_S", "TRANSPORT_REGRASP_CODES", "OrientationSamples",
           "direct_configurations", "same_angle"]

class OrientationSamples(Protocol):
    """The pre-planning samples of one orientation (a selection candidate)."""

    @property
    def theta_rad(self) -> float: ...
    @property
    def configurations(self) -> np.ndarray: ...  # (n, 7) [rad]
    @property
    def costs(self) -> np.ndarray: ...  # (n,) payload cost c(q) [1/N]
    @property
    def percentile_cost(self) -> float: ...  # [1/N]


def direct_configurations(candidates: Iterable[OrientationSamples],
                          theta_rad: float) -> np.ndarray:
    """q_t(theta): the configurations at `theta_rad` [rad] with cost at or below that
    orientation's percentile, (k, 7) [rad] (empty when theta was not sampled or has none).
    The direct fallback reuses the pre-planning samples, as the paper does."""
    for c in candidates:
        if same_angle(c.theta_rad, theta_rad):
            return c.configurations[c.costs <= c.percentile_cost]
    return np.zeros((0, 7))
