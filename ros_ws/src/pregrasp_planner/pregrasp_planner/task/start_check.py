"""The fetch's first stage: is the arm where a fetch can start from?

Every planner checks its own start, but the reach's is only asked after selection and the
rotation have been planned: a pregrasp fetch from a start in collision was refused after 7.35 s
(issue 15: "a fetch that cannot succeed answers with its reason in <= 5 s where the reason can be
proven cheaply"). This check runs before anything is planned, with the hand open and every
object where it stands, as the first stage of the sequence (:mod:`.sequence`), for the library
and the orchestrator alike.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.config_checks import finite_vector, limit_violation
from pregrasp_planner.errors import ErrorCode, PlanningError

__all__ = ["STAGE", "START_LIMIT_TOLERANCE_RAD", "check_start"]

STAGE = "start"
#: How far outside a joint limit a start may be [rad]: the reach's default tolerance
#: (ReachConfig.limit_tolerance_rad), float noise of a state read back from the robot.
START_LIMIT_TOLERANCE_RAD = 1e-6


def check_start(checker: CollisionChecker, q_start: ArrayLike) -> np.ndarray:
    """The start configuration (7,) [rad], clipped onto the limits, if a fetch can start there:
    finite, within the joint limits (+- START_LIMIT_TOLERANCE_RAD) and collision-free with the
    hand open (``checker``'s preshape: make it with 'open') and the objects where the checker
    has them. Raises PlanningError(stage 'start'): INVALID_JOINTS, START_OUT_OF_LIMITS or
    START_IN_COLLISION (naming the colliding pair)."""
    q = finite_vector(q_start, "the start configuration", 7, STAGE, ErrorCode.INVALID_JOINTS)
    wam = checker.wam
    reason = limit_violation(q, wam.q_lower, wam.q_upper, START_LIMIT_TOLERANCE_RAD,
                             wam.arm_joint_names)
    if reason:
        raise PlanningError(STAGE, ErrorCode.START_OUT_OF_LIMITS, f"the arm starts {reason}")
    q = np.clip(q, wam.q_lower, wam.q_upper)
    if not checker.is_valid(q):
        pair = checker.first_collision(q)
        what = " and ".join(pair) if pair is not None else \
            "within the contact margin of the world"
        raise PlanningError(STAGE, ErrorCode.START_IN_COLLISION,
                            f"the arm starts in collision ({what}): move it clear before "
                            "fetching")
    return q
