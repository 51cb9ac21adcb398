"""The one rule for joint-name lists in messages: every name at most once.

A JointState or trajectory that names a joint twice has two values for it, and a ``dict(zip())``
would silently keep the last; the planner's message conversions and the simulator both refuse
such a list (INVALID_JOINTS) with this check, so they cannot disagree. It lives here because both
`pregrasp_planner` and `wam_sim` depend on this package and may not depend on each other.
"""
from __future__ import annotations

from collections import Counter
from typing import Sequence

__all__ = ["duplicated_names"]


def duplicated_names(names: Sequence[str]) -> list[str]:
    """The names that occur more than once in ``names``, sorted (empty when all are unique)."""
    return sorted(n for n, count in Counter(names).items() if count > 1)
