"""Caging grasps on an object's handle (Diankov et al. 2008, as used in paper Section III-A).

Precomputation, per object, in the OBJECT frame and without the arm: candidate hand poses
``T_object_grasp`` (the ``bh_grasp`` frame) are generated from the geometry of the handle bar and
of the hand (:mod:`.caging_candidates`: every position along the bar, a full circle of approach
directions around it, a few standoffs, both hand sides), once per caging preshape
(:data:`.config.CAGING_PRESHAPES`: 'cage', the curled fingers hooked round a bar along the hand's
x axis from both sides of it, and 'spread_cage', F1 and F2 spread to face each other across a bar
along the hand's y axis, F3 open); a candidate is kept if the hand in that preshape

1. does not collide with any primitive of the object at rest (no penetration), and
2. blocks the handle: for every hand perturbation (the nominal pose plus +-``hand_offset_m``
   along and +-``hand_tilt_deg`` about each grasp-frame axis) and both pivot directions, the
   object is swept about its pivot axis in steps of ``sweep_step_deg``; the sweep must hit the
   hand (any object primitive touching any hand shape) while the handle point is still inside
   the cage volume, and the handle point must stay inside the cage volume at every step before.
   A sweep that reaches ``sweep_limit_deg`` untouched counts as an escape. The pivot
   perturbations ``pivot_perturbations_deg`` (2 and 5 deg) are checked explicitly too: at each,
   the handle is either still inside the cage volume or the sweep was blocked before it.

Definitions (grasp frame g = ``bh_grasp``: z out of the palm, x the F1/F2 spread axis, along
which every 'cage' candidate holds the handle bar ('spread_cage': along y); y the closing
direction of the hook, F1/F2 on -y, F3 on +y):

- handle point: the point of the handle's axis nearest to the nominal grasp origin (for a
  sphere or box handle, its centre), a material point of the object tracked through the sweep;
- cage volume: the axis-aligned box between the palm and the tips of the curled fingers (an
  open finger encloses nothing), from the preshape's hand shapes in the cage frame (g turned
  about z so that its x runs along the bar): along the bar within the fingers' outer faces,
  across it between the inner faces of the opposing proximal links, ``z`` from the palm face
  to the highest fingertip point. For 'cage' (cage frame = g): x +-0.041 m, y +-0.034 m, z
  -0.035..+0.062 m; for 'spread_cage': +-0.016 m along the bar (g y; one finger wide), +-0.059 m
  across (g x). A handle point outside it has left the hand: between the fingers and the palm
  is the only place the hand can push it from.

The test lives in :mod:`.caging_tester`. :func:`caging_cache_key` is a sha256 of everything the
result depends on; the disk cache keyed by it is :mod:`.caging_cache`.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from wam_description.models import WamModel
from wam_description.scene import ObjectModel

from pregrasp_planner.planners.rotation.caging_candidates import (CagingSummary, CandidateGrid,
                                                                  KeptCells, caging_candidates,
                                                                  summarize)
from pregrasp_planner.planners.rotation.caging_tester import (CAGE_PRESHAPE, CageVolume,
                                                              CagingTester, cage_volume,
                                                              hand_shapes_in_grasp_frame,
                                                              handle_point)
from pregrasp_planner.planners.rotation.config import CagingConfig

__all__ = ["ALGORITHM_VERSION", "CAGE_PRESHAPE", "CageVolume", "CagingSet", "CagingTester",
           "cage_volume", "caging_cache_key", "candidate_grid", "compute_caging_set",
           "hand_shapes_in_grasp_frame", "handle_point"]

#: Bump when the candidates or the test change, so stale cache files are never read.
ALGORITHM_VERSION = "caging-geometry-v3"


@dataclass(frozen=True, eq=False)
class CagingSet:
    """The caging grasps of one object, in its frame.

    Attributes:
        object_name: scene object name (informative; the key does not depend on it).
        key: sha256 cache key (:func:`caging_cache_key`).
        T_object_grasp: (n, 4, 4) poses of ``bh_grasp`` in the object frame [m].
        grid_index: (n, 4) integer coordinates (bar position, roll, standoff, side) of each
            grasp on ``grid``; :meth:`neighbours` and :meth:`cells` use them.
        contact_angles_rad: (n, 2) pivot angles [rad] at which the object first touches the
            nominal hand turning negative (<= 0) and positive (>= 0): the play of the cage.
        num_candidates: candidates tested (``grid.size``).
        cage_volume: the cage volume used, grasp frame.
        grid: the candidate grid (:mod:`.caging_candidates`).
        preshape: the hand preshape that cages (a key of
            :data:`.config.CAGING_PRESHAPES`).
    """

    object_name: str
    key: str
    T_object_grasp: np.ndarray
    grid_index: np.ndarray
    contact_angles_rad: np.ndarray
    num_candidates: int
    cage_volume: CageVolume
    grid: CandidateGrid
    preshape: str = CAGE_PRESHAPE

    def __len__(self) -> int:
        return int(self.T_object_grasp.shape[0])

    def neighbours(self, i: int) -> np.ndarray:
        """Indices of the grasps next to grasp ``i`` on the grid: the same hand side and at
        most one step away in bar position, roll (around the circle) and standoff, not i."""
        d = np.abs(self.grid_index - self.grid_index[i])
        n_roll = self.grid.shape[1]
        d[:, 1] = np.minimum(d[:, 1], n_roll - d[:, 1])
        near = (d[:, 3] == 0) & (d[:, :3].max(axis=1) == 1)
        return np.flatnonzero(near)

    def cells(self, tol_m: float, tol_rad: float) -> KeptCells:
        """The caged region of this set (:class:`.caging_candidates.KeptCells`) with position
        tolerance ``tol_m`` [m] and angle tolerance ``tol_rad`` [rad]."""
        return KeptCells(self.grid, self.grid_index, tol_m, tol_rad)

    def summary(self) -> CagingSummary:
        """Candidates tested and kept, and where on the handle the kept ones are."""
        return summarize(self.object_name, self.grid, self.grid_index)


# ------------------------------------------------------------------------- the set
def _r(values: object) -> list:
    return [float(f"{v:.12g}") for v in np.asarray(values, dtype=float).ravel()]


def caging_cache_key(wam: WamModel, obj: ObjectModel, config: CagingConfig,
                     preshape: str = CAGE_PRESHAPE) -> str:
    """sha256 of the object geometry and handle (which fix the candidate grid), the hand
    preshape angles and hand shapes, the config and :data:`ALGORITHM_VERSION` (not the
    object's name or pivot: the set lives in the object frame)."""
    payload = {
        "version": ALGORITHM_VERSION,
        "geometry": [[p.name, p.kind, _r(p.dims), _r(p.T_object_prim)] for p in obj.geometry],
        "handle": obj.handle,
        "preshape": sorted((k, float(f"{v:.12g}")) for k, v in wam.hand_q(preshape).items()),
        "hand_shapes": [[n, k, _r(d), _r(T)] for n, k, d, T in
                        hand_shapes_in_grasp_frame(wam, preshape)],
        "config": asdict(config),
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def candidate_grid(tester: CagingTester) -> CandidateGrid:
    """The candidate grid of the tester's object, sized by its hand's cage volume (in the cage
    frame, x along the bar) and turned to its preshape's bar direction."""
    vol = tester.cage_frame_volume
    return caging_candidates(tester.obj, tester.config, vol.hi[0], (vol.lo[2], vol.hi[2]),
                             tester.bar_yaw_rad)


def compute_caging_set(wam: WamModel, obj: ObjectModel, config: CagingConfig | None = None,
                       poll: Callable[[], None] | None = None,
                       preshape: str = CAGE_PRESHAPE) -> CagingSet:
    """Test every candidate of ``obj``'s handle (:mod:`.caging_candidates`; no cache) in the
    hand ``preshape``; ``poll`` is called before each candidate (the planner's cancel check,
    which raises)."""
    config = config or CagingConfig()
    tester = CagingTester(wam, obj, config, preshape)
    grid = candidate_grid(tester)
    index = grid.index()
    poses = grid.poses(index)
    kept, angles = [], []
    for i, T in enumerate(poses):
        if poll is not None:
            poll()
        result = tester.test(T)
        if result is not None:
            kept.append(i)
            angles.append(result)
    key = caging_cache_key(wam, obj, config, preshape)
    return CagingSet(obj.name, key, poses[kept].reshape(-1, 4, 4),
                     index[kept].reshape(-1, 4).astype(np.int64),
                     np.array(angles, dtype=float).reshape(-1, 2), len(poses), tester.volume,
                     grid, preshape)
