"""The WAM's IK branches: shoulder (sign of J2), elbow (J4 beyond full stretch), wrist (sign
of J6). Changing branch means passing a singularity (J2 = 0, the arm straight, J6 = 0); with an
object held upright that is a narrow passage (transport) and a predictor of one (selection's
carry-travel filter)."""
from __future__ import annotations

import math

import numpy as np

from pregrasp_planner.kinematics.ik import WamIkParameters

__all__ = ["SHOULDER_JOINT", "elbow_stretch_rad", "ik_branches", "shoulder_branch"]


SHOULDER_JOINT = 1  # index of J2, whose sign is the shoulder branch


def elbow_stretch_rad(params: WamIkParameters) -> float:
    """q4 [rad] of the largest shoulder-wrist distance: |p_w|^2 = K + A cos q4 + B sin q4
    (:mod:`.ik`), largest where tan q4 = B / A."""
    (_, _, _), (_, _, _), (a3, _, d3), (a4, _, _), (_, _, d5), _, _ = params.dh
    return math.atan2(2.0 * (a3 * d5 - d3 * a4), 2.0 * (a3 * a4 + d3 * d5))


def shoulder_branch(Q: np.ndarray) -> np.ndarray:
    """Shoulder branch (k,) bool of configurations (k, 7) [rad]: q2 >= 0."""
    return np.asarray(Q, dtype=float).reshape(-1, 7)[:, SHOULDER_JOINT] >= 0.0


def ik_branches(Q: np.ndarray, stretch_rad: float) -> np.ndarray:
    """IK branch (k, 3) bool of configurations (k, 7) [rad]: shoulder (:func:`shoulder_branch`),
    elbow (q4 >= ``stretch_rad``, :func:`elbow_stretch_rad`), wrist (q6 >= 0)."""
    Q = np.asarray(Q, dtype=float).reshape(-1, 7)
    return np.stack([shoulder_branch(Q), Q[:, 3] >= stretch_rad, Q[:, 5] >= 0.0], axis=1)
