"""What the collision check tests against what: self-collision groups, the held object.

Both implementations of the arm check (:mod:`.arm_geometry` in C++, :mod:`.fcl_checker` in
python-fcl) test the same pairs, defined here:

- arm vs world: every arm shape against furniture and each scene object (an "owner"), so a
  query can leave out the object being grasped or turned;
- self: the short list :data:`SELF_QUERIES` of group-vs-groups pairs, groups by physical link
  (:data:`SELF_GROUPS`); no group pair contains a link pair that may touch
  (``WamModel.allowed_collision_pairs``). HERB's body (chassis, wheels, torso, head, the resting
  left arm: ``WamModel.body_primitives``) is the group "body": part of the robot, so checked
  with self-collision, and static (:data:`STATIC_GROUPS`), so never against the world;
- held object: shapes rigid with the grasp frame, against the world and the robot groups away
  from the hand, the body included (:data:`HELD_OBJECT_VS_ARM`). Two rules for the world:
  *resting* (the grasp, the vertical lift off the support): its own support lowered by
  :data:`SUPPORT_CLEARANCE_M`, contact margin only; *carried* (everything after the lift, the
  destination goals and the final descent included): its support is furniture like any other
  and every held-vs-world pair keeps :data:`HELD_CLEARANCE_M`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from wam_description.models import BODY_LINKS, CollisionPrimitive

__all__ = ["SELF_GROUPS", "SELF_QUERIES", "STATIC_GROUPS", "HELD_OBJECT_VS_ARM",
           "SUPPORT_CLEARANCE_M", "HELD_CLEARANCE_M", "HeldObject", "group_of"]

#: Self-collision groups by physical link. Links within a group, and groups not paired in
#: SELF_QUERIES, are adjacent or mechanically unable to meet.
SELF_GROUPS: Mapping[str, frozenset[str]] = {
    "base": frozenset({"wam_base"}),
    "shoulder": frozenset({"wam_link1", "wam_link2"}),
    "upper_arm": frozenset({"wam_link3"}),
    "forearm": frozenset({"wam_link4"}),
    # HERB's body and resting left arm, fixed to herb_base.
    "body": frozenset(BODY_LINKS),
    # Everything from the wrist on: links 5-7, F/T spacer, palm and fingers.
    "wrist_hand": frozenset(),  # filled with whatever is not in another group
}
#: (group, groups it is checked against) for self-collision. The body is checked against the
#: moving links from the upper arm on. Not against "base" (the right wam_base housing sits in the
#: torso: static vs static) nor "shoulder": the J1 housing always reaches into the torso box and
#: meets the left mount's boxes at their corners (allowed pairs, see collision_geometry), and the
#: J2 housing stays inside 0.131 m of the shoulder centre, >= 4 mm from every body shape at any
#: J1/J2 (tests/unit/pregrasp_planner/test_body_collision.py sweeps both).
SELF_QUERIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("wrist_hand", ("base", "shoulder", "upper_arm", "body")),
    ("forearm", ("base", "shoulder", "body")),
    ("upper_arm", ("base", "body")),
)
#: Groups fixed to the robot's base (HERB's body, the arm's wam_base housing): checked in self
#: queries and against a held object only, never against the world (static against static; the
#: scene tests check them clear of the furniture and above the floor).
STATIC_GROUPS: frozenset[str] = frozenset({"body", "base"})
#: Robot groups the held object is checked against (the hand holds it; the wrist is next to it).
HELD_OBJECT_VS_ARM: tuple[str, ...] = ("base", "shoulder", "upper_arm", "forearm", "body")
#: How far below its real top the support of a held object is checked [m]: the object starts
#: resting on it, so resting and lifting off are allowed, while a tilted rim dipping into the
#: surface or the object hitting its edge are not.
SUPPORT_CLEARANCE_M = 0.002
#: Clearance [m] the carried object keeps from furniture and the other scene objects once it is
#: lifted off its support (its support included), to the end of the transport: a tilted pan
#: rim 0.56 mm into the table top and a watering can 0.87 mm into the plant stand passed the
#: resting rule above, which applied to the whole carry. The destination goals keep it too, so
#: the object is set down this far above the destination surface and the release drops it
#: from there. A constant of the collision model, as the arm's margins are, not a planner
#: setting: the holding checker (shared by the reach and the transport) builds its coal pairs
#: with it, and the referee checks the same figure on its own.
HELD_CLEARANCE_M = 0.005


def group_of(prim: CollisionPrimitive) -> str:
    """Self-collision group (SELF_GROUPS) of a shape's link."""
    return next((g for g, links in SELF_GROUPS.items() if prim.link in links), "wrist_hand")


@dataclass(frozen=True)
class HeldObject:
    """An object fixtured in the hand.

    Attributes:
        name: scene object name (its world copy is left out of the checks while held).
        primitives: (kind, dims, T_object_shape) of each shape in the object frame.
        T_grasp_object: 4x4 pose of the object frame in the grasp frame ``bh_grasp``.
        support_top_z_m: height of the surface it was lifted from [m] (informational; the
            checker treats that surface as lowered by SUPPORT_CLEARANCE_M).
    """

    name: str
    primitives: tuple[tuple[str, tuple[float, ...], np.ndarray], ...]
    T_grasp_object: np.ndarray
    support_top_z_m: float
