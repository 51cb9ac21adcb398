"""What transition selection keeps between queries on one planning context.

Selection samples orientations theta_i + k * step: a presented orientation on the same grid as
an earlier one (the scene's own theta_i again, or a sweep of presented orientations 10 deg
apart) asks for orientations already evaluated. The evaluation of one orientation (object and
hand collision, IK, the arm's collision check, the payload cost c(q)) does not depend on the
presented orientation, nor on the percentile, the destination or the J1-travel slack, which are
applied afterwards; so it is kept here, keyed on everything it does depend on:

- the context: the holder is an attribute of one ``PlanningContext``, whose scene, robot model,
  collision checker, IK solver and payload model are fixed (frozen fields), so entries never
  meet another scene or robot;
- the object's name, the orientation theta [rad] by its exact bits (orientations that differ
  in the last bit, or 0.0 and -0.0, are different keys: a hit returns exactly what evaluating
  would compute);
- the config fields the evaluation reads: ``grasps_per_region`` and ``ik_free_step_rad``;
- the mutable state the evaluation reads: the checker's hand preshape and the poses of the
  other scene objects (selecting one object leaves it where it was presented), the IK solver's
  tolerances and the payload model's ``PayloadConfig``. The caller builds that part of the key
  (:func:`.orientations.world_key`).

Entries are evicted least recently used past a byte budget (1000 grasps per region at 0.1 deg
steps would otherwise keep gigabytes). This module imports nothing of the planner, so that the
context can own a holder without an import cycle.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable, TypeVar

__all__ = ["DEFAULT_BUDGET_BYTES", "SelectionCache"]

#: Default byte budget [bytes]: ~50 full 36-orientation grids of the packaged scenes (0.5-0.6 MB
#: each, plus ~0.6 MB of destination solutions per object and destination); a grid of 1000
#: grasps per region (~60 MB) is only partly kept. A node's RSS may grow this much (scripts/soak
#: allows 150 MiB).
DEFAULT_BUDGET_BYTES = 32 * 2**20

V = TypeVar("V")


class SelectionCache:
    """Values selection computed for one planning context, least recently used evicted past a
    byte budget: orientation evaluations and the theta-independent tables (grasp frames per
    object, destination IK solutions per grasp set). Not thread-safe, like the context.

    Attributes:
        budget_bytes: largest total size of the kept values [bytes].
        hits, misses: lookups answered from the cache / computed (tests and the benchmark
            read them).
    """

    def __init__(self, budget_bytes: int = DEFAULT_BUDGET_BYTES) -> None:
        self.budget_bytes = int(budget_bytes)
        self.hits = 0
        self.misses = 0
        self._entries: OrderedDict[Hashable, tuple[object, int]] = OrderedDict()
        self._bytes = 0

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def nbytes(self) -> int:
        """Bytes held, as declared by ``put`` [bytes]."""
        return self._bytes

    def get(self, key: Hashable) -> object | None:
        """The value stored under ``key`` (now the most recently used), or None."""
        item = self._entries.get(key)
        if item is None:
            self.misses += 1
            return None
        self.hits += 1
        self._entries.move_to_end(key)
        return item[0]

    def put(self, key: Hashable, value: V, nbytes: int) -> V:
        """Store ``value`` (holding ``nbytes`` bytes) under ``key``, evicting the least recently
        used past the budget (a value larger than the whole budget is not kept); returns it."""
        old = self._entries.pop(key, None)
        if old is not None:
            self._bytes -= old[1]
        if nbytes > self.budget_bytes:
            return value
        self._entries[key] = (value, int(nbytes))
        self._bytes += int(nbytes)
        while self._bytes > self.budget_bytes:
            _, (_, evicted) = self._entries.popitem(last=False)
            self._bytes -= evicted
        return value

    def get_or_make(self, key: Hashable, make: Callable[[], tuple[V, int]]) -> V:
        """The value under ``key``, or ``make()`` -> (value, nbytes) stored and returned
        (``make`` raising, e.g. a cancel, stores nothing)."""
        value = self.get(key)
        if value is None:
            value = self.put(key, *make())
        return value  # type: ignore[return-value]

    def clear(self) -> None:
        """Forget everything (the counters too)."""
        self._entries.clear()
        self._bytes = self.hits = self.misses = 0
