"""Everything the planners need about one scene, built once: robot model, collision checker,
IK solver and payload model."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Mapping, TypeVar

from wam_description.models import WamModel, load_wam
from wam_description.scene import Scene, load_scene
from wam_description.scene.model import ObjectModel, Destination

from pregrasp_planner.collision.checker import CollisionChecker, HandShape, shape_key
from pregrasp_planner.collision.finger_closure import FingerClosure
from pregrasp_planner.collision.hand_sweep import HandSweep
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.kinematics.ik import IkSolver, WamIkParameters
from pregrasp_planner.kinematics.payload import PayloadConfig, PayloadModel
from pregrasp_planner.selection.cache import SelectionCache


#: How many hand shapes' holding checkers a context keeps (each ~30 ms to build, a few MB).
HOLDING_CHECKERS_KEPT = 4


@dataclass(frozen=True, eq=False)
class PlanningContext:
    """Robot, scene and the per-scene solvers. Not thread-safe (the checker keeps state)."""

    scene: Scene
    wam: WamModel
    checker: CollisionChecker
    ik: IkSolver
    payload: PayloadModel

    @classmethod
    def from_scene(cls, scene: Scene | str | None = None,
                   payload_config: PayloadConfig | None = None) -> "PlanningContext":
        """Build the context for a scene object, a packaged scene name or a YAML path
        (None = the default scene)."""
        if not isinstance(scene, Scene):
            scene = load_scene(scene)
        wam = load_wam(scene.robot_base_pose)
        ik = IkSolver(WamIkParameters.from_model(wam, tool_frame=WamModel.GRASP_FRAME))
        return cls(scene=scene, wam=wam, checker=CollisionChecker(wam, scene), ik=ik,
                   payload=PayloadModel(wam, payload_config or PayloadConfig()))

    @functools.cached_property
    def holding_checker(self) -> CollisionChecker:
        """A second checker, with the hand 'closed' around a held object (the reach's quick
        test that the hand can close at a sampled grasp), made on first use, so that
        ``checker``'s preshape is left alone."""
        return CollisionChecker(self.wam, self.scene, "closed")

    @functools.cached_property
    def _holding_checkers(self) -> dict:
        return {}

    def holding_checker_for(self, hand_shape: HandShape) -> CollisionChecker:
        """A checker with the hand in ``hand_shape`` (a grasp's fingers where they stopped on
        the object, :class:`.GraspClosure`): the transport's. Made on first use (~30 ms); the
        last :data:`HOLDING_CHECKERS_KEPT` shapes are kept."""
        key = shape_key(hand_shape)
        checkers = self._holding_checkers
        if key not in checkers:
            while len(checkers) >= HOLDING_CHECKERS_KEPT:
                checkers.pop(next(iter(checkers)))
            checkers[key] = CollisionChecker(self.wam, self.scene, dict(hand_shape) if
                                             not isinstance(hand_shape, str) else hand_shape)
        return checkers[key]

    @functools.cached_property
    def finger_closure(self) -> FingerClosure:
        """The fingers' closing and opening sweeps (:mod:`.collision.finger_closure`): where a
        grasp's fingers stop on the object and whether they can close and open there."""
        return FingerClosure(self.wam, self.scene)

    @functools.cached_property
    def selection_cache(self) -> SelectionCache:
        """What transition selection keeps between queries on this context (orientation
        evaluations, grasp frames, destination solutions; :mod:`.selection.cache` lists what
        its keys hold), made on first use."""
        return SelectionCache()

    @functools.cached_property
    def _hand_sweeps(self) -> dict[tuple[str, str], HandSweep]:
        return {}

    def hand_sweep(self, start: str, end: str) -> HandSweep:
        """The check of the hand moving between preshapes ``start`` and ``end`` (either way),
        made on first use and kept (its shapes take ~30 ms each to build)."""
        key = (start, end) if start <= end else (end, start)
        if key not in self._hand_sweeps:
            self._hand_sweeps[key] = HandSweep(self.wam, self.scene, *key)
        return self._hand_sweeps[key]

    def object(self, name: str, stage: str = "goal") -> ObjectModel:
        """The scene object ``name``; a typed error listing the valid names otherwise."""
        return _lookup(self.scene.objects, name, stage, ErrorCode.UNKNOWN_OBJECT, "object",
                       self.scene.name)

    def destination(self, name: str, stage: str = "goal") -> Destination:
        """The scene destination ``name`` ('' = the default task's); typed error otherwise."""
        return _lookup(self.scene.destinations, name or self.scene.default_task.destination,
                       stage, ErrorCode.UNKNOWN_DESTINATION, "destination", self.scene.name)


T = TypeVar("T")


def _lookup(items: Mapping[str, T], name: str, stage: str, code: ErrorCode, what: str,
            scene_name: str) -> T:
    """``items[name]``, or a ``PlanningError(stage, code)`` that lists the valid names."""
    try:
        return items[name]
    except KeyError:
        raise PlanningError(stage, code, f"unknown {what} {name!r}; scene {scene_name!r} has "
                                         f"{sorted(items)}") from None
