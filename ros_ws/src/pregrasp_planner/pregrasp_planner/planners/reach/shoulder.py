"""Goals on the other side of the shoulder, and whether the arm can get there at all.

The IK lists most grasp poses twice: (q1, q2, q3) and (q1 +- pi, -q2, q3 +- pi) place the arm
the same way (:mod:`..kinematics.branches`, the shoulder branch is the sign of J2). A path from
one copy to the other moves J2 through 0, continuously, so if no configuration with J2 = 0 is
collision-free the two branches are disconnected and a goal in the other branch than the start
cannot be reached by any planner. At J2 = 0 the upper arm points along J1's axis, forward over
the table: in HERB's kettle and watering-can scenes it then meets the counter or the object
whatever the other joints do (0 of 20,000 uniform samples with J2 = 0 free, at every object
yaw tried; the skillet scenes: 47 %). There RRTConnect searched 30 s for each of the four
direct fallbacks whose q_t(theta_i) all lie across J2 = 0 (kettle at 30 and 150 deg, watering
can at 160 and 180 deg) and found no path, and in the grid at bf4972f the 20 first reaches that
failed and were retried to the grasp region were exactly those, each after its whole 2.5 s.

So a reach first asks whether the shoulder can cross: it samples configurations with J2 = 0
(seeded, uniform over the other joints' limits) until one is free. None free among
``ReachConfig.shoulder_crossing_samples``: the goals across are left out (they cannot be
reached), and a query left with none fails at once (GOAL_UNREACHABLE) instead of searching for
its time limit. This is a sampled answer, not a proof: a free slice of J2 = 0 smaller than
about one sample in a few hundred would be missed, and with it goals a planner could reach
through that slice (RRTConnect would have to find the same slice; in the scenes above the free
fraction is 0 or about one half). Rejected: proving the crossing blocked from the upper arm's
shapes alone (at J2 = 0 their pose depends only on q1 + q3): in the kettle scene the forearm
or the hand, not the upper arm, is what hits the counter in most samples, so that test would
rarely apply.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.typing import NDArray

from pregrasp_planner.kinematics.branches import SHOULDER_JOINT, shoulder_branch

__all__ = ["across_shoulder", "shoulder_can_cross"]

FloatArray = NDArray[np.float64]


def across_shoulder(q_start: FloatArray, goals: FloatArray) -> NDArray[np.bool_]:
    """(k,) True where goal row i (k, 7) [rad] is in the other shoulder branch than
    ``q_start`` (7,) (:func:`..kinematics.branches.shoulder_branch`)."""
    return shoulder_branch(goals) != shoulder_branch(q_start)[0]


def shoulder_can_cross(is_valid: Callable[[FloatArray], bool], q_lower: FloatArray,
                       q_upper: FloatArray, rng: np.random.Generator, samples: int) -> bool:
    """True as soon as one of ``samples`` configurations with J2 = 0 (the others uniform in
    [q_lower, q_upper] [rad]) is valid; False if none is (module doc: the branches are then
    taken as disconnected). ``is_valid`` is the query's own check (its hand, its object pose).
    Draws all samples from ``rng`` up front, so the answer does not depend on where it stops."""
    lo, hi = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    if not lo[SHOULDER_JOINT] <= 0.0 <= hi[SHOULDER_JOINT]:
        return False  # J2 cannot be 0: the limits alone keep the branches apart
    Q = rng.uniform(lo, hi, size=(int(samples), len(lo)))
    Q[:, SHOULDER_JOINT] = 0.0
    return any(is_valid(q) for q in Q)
