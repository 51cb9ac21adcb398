"""The selection's scores s(theta) over the sampled orientations (paper Section IV-B/C).

A fetch's selection StageResult holds every sampled theta with N(theta) and s(theta)
(`recorded_scores`). Recordings made before it did hold only theta_t: for those the view
recomputes the scores with the planner library on the matched packaged scene, with the
default selection settings and the fetch's destination (`recompute_scores`), and says
whether the recomputed theta_t is the recorded one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pregrasp_planner.context import PlanningContext
from pregrasp_planner.selection.transition import select_transition

__all__ = ["SelectionScores", "recompute_scores", "recorded_scores"]


@dataclass(frozen=True)
class SelectionScores:
    """s(theta) of every sampled orientation of one selection.

    Attributes:
        scene: the packaged scene the scores were recomputed on; "" when recorded.
        object_name: the selected object.
        theta_rad: (M,) sampled object yaws [rad].
        score: (M,) s(theta) = percentile cost / N [1/N^2 per configuration]; +inf where
            no configuration is feasible.
        num_configurations: (M,) N(theta).
        theta_initial_rad: the presented orientation theta_i [rad].
        theta_target_rad: the argmin theta_t [rad] (recomputed, or as recorded).
    """

    scene: str
    object_name: str
    theta_rad: np.ndarray
    score: np.ndarray
    num_configurations: np.ndarray
    theta_initial_rad: float
    theta_target_rad: float

    def agrees_with(self, theta_t_rad: float, tol_rad: float = 1e-6) -> bool:
        """Whether this theta_t is `theta_t_rad` (mod 2 pi)."""
        return abs(math.remainder(self.theta_target_rad - theta_t_rad, 2 * math.pi)) <= tol_rad


def recompute_scores(scene: str, object_name: str, theta_initial_rad: float,
                     destination: str = "") -> SelectionScores:
    """Run the selection of `object_name` presented at `theta_initial_rad` on `scene`
    (about a second on the packaged scenes)."""
    ctx = PlanningContext.from_scene(scene)
    result = select_transition(ctx, object_name, theta_initial_rad, destination=destination)
    cands = result.candidates
    return SelectionScores(
        scene=scene, object_name=object_name,
        theta_rad=np.array([c.theta_rad for c in cands], float),
        score=np.array([c.score for c in cands], float),
        num_configurations=np.array([len(c.configurations) for c in cands], int),
        theta_initial_rad=float(theta_initial_rad),
        theta_target_rad=float(result.theta_target_rad))


def recorded_scores(selection: Any, object_name: str,
                    theta_initial_rad: float) -> SelectionScores | None:
    """The scores a fetch's selection StageResult (`selection`) recorded; None when it holds
    none (a recording made before StageResult had `candidates`)."""
    cands = list(getattr(selection, "candidates", ()))
    if not cands:
        return None
    return SelectionScores(
        scene="", object_name=object_name,
        theta_rad=np.array([c.theta_rad for c in cands], float),
        score=np.array([c.score for c in cands], float),
        num_configurations=np.array([c.num_configurations for c in cands], int),
        theta_initial_rad=float(theta_initial_rad),
        theta_target_rad=float(selection.theta_rad))
