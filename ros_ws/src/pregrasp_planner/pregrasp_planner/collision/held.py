"""The object fixtured in the hand, as the collision checks see it.

After the hand closes, the object moves with the grasp frame: its pose is
``T_world_grasp(q) @ T_grasp_object``, with ``T_grasp_object`` fixed at the grasp. The transport
planner checks every configuration with it, and the reach planner checks that the hand can
close at a sampled grasp without the held object (or the closed fingers) hitting anything.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from wam_description.models import WamModel
from wam_description.scene import ObjectModel, Scene

from pregrasp_planner.collision.model import HeldObject
from pregrasp_planner.kinematics.forward import GraspFrameFK

__all__ = ["held_object", "held_object_in_grasp"]


def held_object(wam: WamModel, scene: Scene, obj: ObjectModel, q_grasp: ArrayLike,
                T_world_object: ArrayLike) -> HeldObject:
    """``obj`` fixtured in the hand at q_grasp (7,) [rad], its pose then being T_world_object
    (4x4): ``T_grasp_object = inv(T_world_grasp(q_grasp)) @ T_world_object``."""
    T_world_grasp = GraspFrameFK(wam.model).T_world_grasp(q_grasp)
    return held_object_in_grasp(scene, obj,
                                np.linalg.inv(T_world_grasp) @ np.asarray(T_world_object,
                                                                          dtype=float))


def held_object_in_grasp(scene: Scene, obj: ObjectModel, T_grasp_object: ArrayLike) -> HeldObject:
    """``obj`` fixtured in the hand at the grasp ``T_grasp_object`` (4x4, the object frame in
    the grasp frame), whatever the arm's configuration."""
    prims = tuple((p.kind, tuple(p.dims), np.asarray(p.T_object_prim)) for p in obj.geometry)
    return HeldObject(obj.name, prims, np.asarray(T_grasp_object, dtype=float),
                      scene.box(obj.support).top_z)
