"""Validation helpers shared by the planners' settings and inputs (no ROS import).

A planner's config checks its fields in ``__post_init__`` as a list of
``(field name, ok, requirement)`` rules; :func:`check_fields` raises a typed
``PlanningError(stage, INVALID_GOAL, "<name> must be <requirement>, got <value>")`` for the
first rule that fails. The predicates reject ``bool`` where a number is meant (``True`` is an
``int`` in Python, never a sensible step or count).
"""
from __future__ import annotations

import math
from numbers import Real
from typing import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pregrasp_planner.errors import ErrorCode, PlanningError

__all__ = ["in_range", "is_int_in", "check_fields", "finite_vector", "limit_violation"]


def in_range(x: object, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False,
             allow_inf: bool = False) -> bool:
    """True if ``x`` is a real number (not a bool, not NaN) within ``lo``..``hi``.

    Args:
        lo_open / hi_open: exclude that end (``x > lo`` / ``x < hi``) instead of including it.
        allow_inf: also accept +-inf (then within the bounds, e.g. ``hi=math.inf``); by default
            ``x`` must be finite.
    """
    if not isinstance(x, Real) or isinstance(x, bool) or math.isnan(x):
        return False
    if not allow_inf and math.isinf(x):
        return False
    return (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)


def is_int_in(x: object, lo: int, hi: int) -> bool:
    """True if ``x`` is an ``int`` (not a bool) in ``[lo, hi]``."""
    return isinstance(x, int) and not isinstance(x, bool) and lo <= x <= hi


def check_fields(stage: str, config: object, rules: Iterable[tuple[str, bool, str]]) -> None:
    """Raise for the first failing rule of ``config``'s fields.

    Args:
        stage: the planner stage named in the error.
        rules: ``(field name, ok, requirement)``; ``requirement`` completes "<name> must be ..."
            (e.g. ``"in (0, 1]"``). A generator is consumed lazily, so later rules may assume
            the earlier ones passed.
    Raises:
        PlanningError(stage, INVALID_GOAL): "<name> must be <requirement>, got <value!r>".
    """
    for name, ok, requirement in rules:
        if not ok:
            raise PlanningError(stage, ErrorCode.INVALID_GOAL,
                                f"{name} must be {requirement}, got {getattr(config, name)!r}")


def finite_vector(value: ArrayLike, name: str, n: int, stage: str,
                  code: ErrorCode = ErrorCode.INVALID_GOAL) -> NDArray[np.float64]:
    """``value`` as a flat float vector of exactly ``n`` finite values.

    Args:
        code: the error code of a bad value (e.g. ``INVALID_JOINTS`` for a joint vector the
            caller measured rather than asked for).
    Raises:
        PlanningError(stage, code): not numeric, the wrong number of values, or a NaN / inf
            among them (the message names ``name``).
    """
    try:
        v = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise PlanningError(stage, code, f"{name} is not numeric: {exc}") from None
    if v.shape != (n,):
        raise PlanningError(stage, code, f"{name} must have {n} values, got {v.size}")
    if not np.all(np.isfinite(v)):
        raise PlanningError(stage, code, f"{name} has non-finite values: {v.tolist()}")
    return v


def limit_violation(q: NDArray[np.float64], lower: ArrayLike, upper: ArrayLike, tol_rad: float,
                    joint_names: Sequence[str]) -> str:
    """'' if every joint of q is within [lower - tol_rad, upper + tol_rad] [rad], else which
    joint is out and where (the first one), for an error message."""
    lo, hi = np.asarray(lower), np.asarray(upper)
    for j in np.flatnonzero((q < lo - tol_rad) | (q > hi + tol_rad)):
        return (f"joint {joint_names[j]} = {q[j]:.6f} rad is outside "
                f"[{lo[j]:.4f}, {hi[j]:.4f}]")
    return ""
