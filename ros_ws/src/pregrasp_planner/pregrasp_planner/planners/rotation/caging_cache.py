"""The disk cache of caging sets (:mod:`.caging`): computing one takes seconds to minutes, and
it depends only on the object's geometry (its handle fixes the candidate grid), the hand and the
settings.

A set is stored as ``<key>.npz`` (arrays + JSON metadata), ``key`` being
:func:`.caging.caging_cache_key`; a file is written atomically. An unreadable or inconsistent
file is logged and recomputed, an unwritable directory is logged and the set returned uncached.
"""
from __future__ import annotations

import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

from wam_description.models import WamModel
from wam_description.scene import ObjectModel

from pregrasp_planner.planners.rotation.caging import (ALGORITHM_VERSION, CAGE_PRESHAPE,
                                                       CageVolume, CagingSet,
                                                       caging_cache_key, compute_caging_set)
from pregrasp_planner.planners.rotation.caging_candidates import CandidateGrid
from pregrasp_planner.planners.rotation.config import CagingConfig

__all__ = ["cache_dir", "load_or_compute_caging_set"]

LOG = logging.getLogger(__name__)


def cache_dir() -> Path:
    """``$PREGRASP_CACHE_DIR``, else ``<repo>/.cache/caging`` (repo = ``$PREGRASP_ROOT`` or the
    source checkout this module sits in)."""
    env = os.environ.get("PREGRASP_CACHE_DIR")
    if env:
        return Path(env)
    root = os.environ.get("PREGRASP_ROOT")
    repo = Path(root) if root else Path(__file__).resolve().parents[6]
    return repo / ".cache" / "caging"


def _save(path: Path, cs: CagingSet) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({"key": cs.key, "version": ALGORITHM_VERSION, "object": cs.object_name,
                       "preshape": cs.preshape,
                       "num_candidates": cs.num_candidates,
                       "cage_volume": [list(cs.cage_volume.lo), list(cs.cage_volume.hi)]})
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            g = cs.grid
            np.savez(f, meta=np.array(meta), T_object_grasp=cs.T_object_grasp,
                     grid_index=cs.grid_index, contact_angles_rad=cs.contact_angles_rad,
                     T_object_bar=g.T_object_bar, positions_m=g.positions_m,
                     rolls_rad=g.rolls_rad, standoffs_m=g.standoffs_m,
                     T_cage_grasp=g.T_cage_grasp)
        os.replace(tmp, path)  # atomic: readers see the old file or the new one, never half
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _load(path: Path, key: str, object_name: str, preshape: str = CAGE_PRESHAPE) -> CagingSet:
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        T, idx, ang, T_bar, u, roll, s, T_cg = (
            np.array(z[k]) for k in ("T_object_grasp", "grid_index", "contact_angles_rad",
                                     "T_object_bar", "positions_m", "rolls_rad", "standoffs_m",
                                     "T_cage_grasp"))
    n = T.shape[0]
    if meta.get("key") != key or meta.get("version") != ALGORITHM_VERSION \
            or meta.get("preshape") != preshape:
        raise ValueError("key, version or preshape mismatch")
    grid = CandidateGrid(T_bar, u, roll, s, T_cg)
    if T.shape != (n, 4, 4) or idx.shape != (n, 4) or ang.shape != (n, 2) \
            or T_bar.shape != (4, 4) or T_cg.shape != (4, 4) \
            or min(len(u), len(roll), len(s)) == 0 \
            or any(a.ndim != 1 for a in (u, roll, s)) \
            or not all(np.all(np.isfinite(a)) for a in (T, ang, T_bar, u, roll, s)) \
            or (n and (idx.min() < 0 or np.any(idx.max(axis=0) >= np.array(grid.shape)))) \
            or int(meta["num_candidates"]) != grid.size:
        raise ValueError("malformed arrays")
    lo, hi = meta["cage_volume"]
    return CagingSet(object_name, key, T, idx.astype(np.int64), ang,
                     int(meta["num_candidates"]), CageVolume(tuple(lo), tuple(hi)), grid,
                     preshape)


def load_or_compute_caging_set(wam: WamModel, obj: ObjectModel,
                               config: CagingConfig | None = None,
                               directory: Path | None = None,
                               poll: Callable[[], None] | None = None,
                               preshape: str = CAGE_PRESHAPE) -> CagingSet:
    """The caging set of ``obj`` in the hand ``preshape`` from the disk cache, computing and
    storing it on a miss (``poll``: called per candidate of the computation, a cancel check
    that raises).

    An unreadable or inconsistent cache file is logged and recomputed; an unwritable cache
    directory is logged and the set is returned uncached. Never raises for cache trouble.
    """
    config = config or CagingConfig()
    key = caging_cache_key(wam, obj, config, preshape)
    path = (directory or cache_dir()) / f"{key}.npz"
    if path.exists():
        try:
            return _load(path, key, obj.name, preshape)
        except Exception as exc:  # noqa: BLE001 - any corruption means: recompute
            LOG.warning("ignoring unreadable caging cache %s (%s); recomputing", path, exc)
    cs = compute_caging_set(wam, obj, config, poll, preshape)
    try:
        _save(path, cs)
    except OSError as exc:
        LOG.warning("could not write caging cache %s (%s)", path, exc)
    return cs
