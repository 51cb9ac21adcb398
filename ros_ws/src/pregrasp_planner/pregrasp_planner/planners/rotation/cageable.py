"""Where a caging rotation cannot go: orientations at which no caging grasp has a valid
configuration, and the stretches of them no step of the search can cross.

The search's nodes hold the hand exactly on a caging grasp (:mod:`.steps`: the IK of
``T_world_object(theta) @ T_object_grasp[k]``), and one step turns the object by at most
``RotationConfig.max_step_deg``. So a turn whose way passes a stretch of orientations
wider than that, at none of which any grasp of the set has a collision-free configuration, is
impossible with that caging set, and the search would only spend its expansion budget on it:
the watering can from 190-260 deg to 330 deg passes 277-290 deg, where no 'spread_cage' grasp
has one (the grid at 30a72e8: 38 such rotations, 1.4-3.1 s each, before the direct fallback).
Like the search's own configurations, "no configuration" is sampled (J3 every
``ik_free_step_rad``, orientations every ``min_theta_step_deg``).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from pregrasp_planner.planners.rotation.steps import RotationSteps

__all__ = ["cageable_at", "uncageable_stretch"]


def cageable_at(steps: RotationSteps, theta: float, q_ref: np.ndarray,
                poll: Callable[[], None], first: int = 0) -> int | None:
    """A caging grasp with a valid configuration at theta [rad], or None: grasp ``first``
    alone, then the others in turn (cyclically), ``_BATCH`` grasps' IK at a time; ``poll`` is
    called per batch."""
    n = len(steps.cs)
    order = [(first + j) % n for j in range(n)]
    for lo, hi in [(0, 1)] + [(a, a + _BATCH) for a in range(1, n, _BATCH)]:
        poll()
        k = steps.first_configured(theta, order[lo:hi], q_ref)
        if k is not None:
            return k
    return None


#: Grasps per IK batch of :func:`cageable_at` (the solver's chunk).
_BATCH = 32


def uncageable_stretch(steps: RotationSteps, theta_i: float, theta_goal: float,
                       q_ref: np.ndarray, poll: Callable[[], None]
                       ) -> tuple[float, float] | None:
    """The first stretch (theta_a, theta_b) [rad] strictly between theta_i and theta_goal,
    in turning order, of orientations sampled every ``min_theta_step_deg`` with no caging
    configuration, wider than one step of the search; None if there is none.

    Probed every half step (any stretch wider than a step holds a probe), each uncageable
    probe widened at the fine step (back to the stretch's start, forward until it is wider
    than a step); a probe tries the grasp the last one found first, so a way that is clear
    costs about one configuration per probe."""
    cfg = steps.cfg
    max_step = math.radians(cfg.max_step_deg)
    fine = math.radians(cfg.min_theta_step_deg)
    total = abs(theta_goal - theta_i)
    sign = 1.0 if theta_goal >= theta_i else -1.0
    n_fine = int(math.ceil(total / fine - 1e-9))  # fine samples 1 .. n_fine - 1 are inside
    per_probe = max(1, int(max_step / 2.0 // fine))
    cache: dict[int, bool] = {}
    last = 0

    def clear(j: int) -> bool:
        nonlocal last
        if j not in cache:
            k = cageable_at(steps, theta_i + sign * j * fine, q_ref, poll, last)
            cache[j] = k is not None
            last = last if k is None else k
        return cache[j]

    for j in range(per_probe, n_fine, per_probe):
        if clear(j):
            continue
        a = b = j
        while a - 1 >= 1 and not clear(a - 1):
            a -= 1
        while b + 1 <= n_fine - 1 and (b - a) * fine < max_step and not clear(b + 1):
            b += 1
        if (b - a) * fine >= max_step - 1e-9:
            return theta_i + sign * a * fine, theta_i + sign * b * fine
    return None
