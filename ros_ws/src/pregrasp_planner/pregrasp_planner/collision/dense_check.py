"""Final dense check of a straight path segment, refined where the robot skims furniture.

Planners and validators both test discrete samples. A link that skims a surface (the palm over
a table top, a fingertip under a handle) penetrates it only on a band of the segment narrower
than a fixed step, so a fixed step alone misses some of them. These grazes happen where the
robot is close to furniture anyway, so each sample also asks the cheap "within about
``NEAR_FURNITURE_M``?" question (:meth:`.collision.CollisionChecker.near_obstacle`) and only
the intervals next to such samples are re-checked ``refine`` times finer. Seen before this: 5 of
212 experiment plans had a one-sample graze that the validators' own samples happened to hit.
"""
from __future__ import annotations

import math
from typing import Callable

__all__ = ["REFINE", "segment_clear", "segment_samples"]

#: Sub-samples per interval next to a near-furniture sample.
REFINE = 4


def segment_samples(length: float, step: float) -> int:
    """Number of intervals that split a segment of ``length`` into pieces of at most ``step``
    (same unit; at least 1)."""
    return max(1, math.ceil(length / step - 1e-9))


def segment_clear(valid_at: Callable[[float], bool], near_now: Callable[[], bool], n: int,
                  refine: int = REFINE) -> bool:
    """True if the segment is valid at every fraction ``s = i / n`` (i = 0..n) and, next to
    every sample where ``near_now()`` is True, at every ``1 / (n * refine)``.

    Args:
        valid_at: validity of the state at fraction s in [0, 1] of the segment; it must leave
            the robot placed there for ``near_now``.
        near_now: whether the robot, as ``valid_at`` just placed it, is close to furniture.
        n: coarse intervals (see :func:`segment_samples`).
        refine: sub-intervals per coarse interval where refined.
    """
    near = []
    for i in range(n + 1):
        if not valid_at(i / n):
            return False
        near.append(near_now())
    for j in range(n):  # interval j is [j/n, (j+1)/n]
        if near[j] or near[j + 1]:
            if not all(valid_at((j + r / refine) / n) for r in range(1, refine)):
                return False
    return True
