"""The hand closing or opening at a fixed arm configuration, as the collision checks see it.

The BarrettHand (and our simulator, ``wam_sim.sim_state``) moves its fingers from one preshape
to the next along a straight line in joint space, at the finger speed limit. The fingers sweep
through everything between the two shapes, so a grasp whose closing fingers pass through the
table is no grasp, and an open hand that releases into a cabinet wall cannot let go there
(issue 13: closing skillet grasps went 25-27 mm into the table top, releases 15-26 mm into the
cabinet base and the counter, because only the two end shapes were ever checked).

:class:`HandSweep` checks the hand at shapes every ``step_rad`` of the largest finger joint's
motion and, next to shapes that come within ``NEAR_FURNITURE_M`` of the furniture or HERB's
body, ``REFINE`` times finer (:mod:`.dense_check`, as the planners' arm paths). Each shape is a
:class:`.CollisionChecker` of its own (about 30 ms to build, 45 us per check), built when a
check first needs it and kept, so the finer shapes are built only where a hand skims something.

Why not one checker switched between shapes: switching rebuilds its geometry (30 ms) on every
call, and a sweep is asked of hundreds of configurations.
"""
from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from wam_description.models import WamModel, wam_parameters
from wam_description.scene import Scene

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.collision.dense_check import REFINE, segment_clear, segment_samples

__all__ = ["SWEEP_STEP_RAD", "HandSweep", "hand_shape_between"]

#: Largest finger joint motion [rad] between two checked hand shapes of a sweep (refined
#: REFINE times next to near-obstacle shapes): at 0.05 rad a fingertip, 0.12 m from its
#: knuckle, moves 6 mm; at the refined 0.0125 rad, 1.5 mm.
SWEEP_STEP_RAD = 0.05


def hand_shape_between(start: str, end: str, s: float) -> dict[str, float]:
    """Finger joint angles [rad] a fraction ``s`` in [0, 1] of the way from preshape ``start``
    to preshape ``end`` (straight in joint space)."""
    a, b = wam_parameters.HAND_PRESHAPES[start], wam_parameters.HAND_PRESHAPES[end]
    return {name: a[name] + s * (b[name] - a[name]) for name in a}


class HandSweep:
    """Collision checks of the hand moving between preshapes ``start`` and ``end`` (either
    way: the sweep is the same) at an arm configuration, against the world and HERB's body.

    Not thread-safe (its checkers keep state), like :class:`.CollisionChecker`.
    """

    def __init__(self, wam: WamModel, scene: Scene, start: str, end: str,
                 step_rad: float = SWEEP_STEP_RAD) -> None:
        for name in (start, end):
            if name not in wam_parameters.HAND_PRESHAPES:
                raise KeyError(f"unknown hand preshape {name!r}; valid: "
                               f"{sorted(wam_parameters.HAND_PRESHAPES)}")
        if not (math.isfinite(step_rad) and step_rad > 0.0):
            raise ValueError(f"step_rad must be > 0, got {step_rad}")
        self.wam, self.scene, self.start, self.end = wam, scene, start, end
        a, b = wam_parameters.HAND_PRESHAPES[start], wam_parameters.HAND_PRESHAPES[end]
        travel_rad = max(abs(b[n] - a[n]) for n in a)
        #: Coarse intervals of the sweep (the shapes at i / n are checked, i = 0..n).
        self.intervals = segment_samples(travel_rad, step_rad)
        self._checkers: dict[int, CollisionChecker] = {}  # index on the refined grid
        self._object_poses: dict[str, np.ndarray] = {}
        self._last: CollisionChecker | None = None

    def _index(self, s: float) -> int:
        """The shape at fraction s, as an index on the grid of 1 / (intervals * REFINE)."""
        return round(s * self.intervals * REFINE)

    def _checker(self, s: float) -> CollisionChecker:
        """The checker of the shape at fraction s (on the grid of 1 / (intervals * REFINE))."""
        k = self._index(s)
        chk = self._checkers.get(k)
        if chk is None:
            f = k / (self.intervals * REFINE)
            shape = self.start if k == 0 else self.end if f == 1.0 else \
                hand_shape_between(self.start, self.end, f)
            chk = CollisionChecker(self.wam, self.scene, shape)
            for name, T in self._object_poses.items():
                chk.set_object_pose(name, T)
            self._checkers[k] = chk
        return chk

    def build_coarse_shapes(self) -> int:
        """Build the checkers of the sweep's coarse shapes (every check asks them; the finer
        ones are built where a hand skims something) now instead of on first use, e.g. at a
        node's start-up; returns how many were built."""
        built = len(self._checkers)
        for i in range(self.intervals + 1):
            self._checker(i / self.intervals)
        return len(self._checkers) - built

    def set_object_pose(self, name: str, T_world_object: np.ndarray) -> None:
        """Move scene object ``name`` to ``T_world_object`` (4x4) for the following checks."""
        T = np.array(T_world_object, dtype=float)
        if name in self._object_poses and np.array_equal(self._object_poses[name], T):
            return
        self._object_poses[name] = T
        for chk in self._checkers.values():
            chk.set_object_pose(name, T)

    def clear(self, q: np.ndarray, ignore_objects: Iterable[str] = ()) -> bool:
        """True if the hand can move between the two preshapes at arm configuration q (7, rad)
        touching nothing but ``ignore_objects``: every checked shape, both ends included,
        collision-free with the contact margin."""
        ignore = tuple(ignore_objects)
        # Each shape is checked once per call: the quick pass below and segment_clear ask for
        # the same coarse shapes (5 of a passing sweep's checks were repeats). A repeat still
        # makes that shape's checker the last one, which is placed at q, for near_now.
        answers: dict[int, bool] = {}

        def valid_at(s: float) -> bool:
            self._last = self._checker(s)
            k = self._index(s)
            if k not in answers:
                answers[k] = self._last.is_valid(q, ignore_objects=ignore)
            return answers[k]

        def near_now() -> bool:
            return self._last is not None and self._last.near_obstacle()

        # Most sweeps that fail do so at an end or in their middle: the ends and a few coarse
        # shapes in bisection order first reject those without the whole pass (a rotation's
        # start search asks this of thousands of caging configurations).
        n = self.intervals
        if not all(valid_at(i / n) for i in dict.fromkeys((n, 0, n // 2, n // 4, 3 * n // 4))):
            return False
        return segment_clear(valid_at, near_now, n)

    def hand_blocked(self, T_world_grasp: np.ndarray, ignore_objects: Iterable[str] = ()
                     ) -> bool:
        """True if the hand alone, its grasp frame at ``T_world_grasp`` (4x4), hits the world
        at one of a few coarse shapes of the sweep (python-fcl, exact contact): then no arm
        configuration there can pass :meth:`clear` (which keeps a margin), so a caller can
        skip its IK. The hand's shapes hang rigidly off the grasp frame, so this needs no q."""
        n = self.intervals
        return any(self._checker(i / n).hand_collides(T_world_grasp, tuple(ignore_objects))
                   for i in dict.fromkeys((n // 2, n // 4, 3 * n // 4)))

    def first_collision(self, q: np.ndarray, ignore_objects: Iterable[str] = ()
                        ) -> tuple[float, tuple[str, str]] | None:
        """(fraction of the sweep, colliding shape pair) of the first coarse shape in contact
        at q (python-fcl, exact contact), or None: for error messages and tests."""
        for i in range(self.intervals + 1):
            pair = self._checker(i / self.intervals).first_collision(
                q, ignore_objects=tuple(ignore_objects))
            if pair is not None:
                return i / self.intervals, pair
        return None

