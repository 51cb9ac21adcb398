"""Everything the planners need about one scene, built once: robot model, collision checker,
IK solver and payload model."""
from __future__ import annotations

from dataclasses import dataclass

from wam_description.models import WamModel, load_wam
from wam_description.scene import Scene, load_scene
from wam_description.scene.model import ObjectModel, Destination

from pregrasp_planner.collision.checker import CollisionChecker
from pregrasp_planner.errors import ErrorCode, PlanningError
from pregrasp_planner.kinematics.ik import IkSolver, WamIkParameters
from pregrasp_planner.kinematics.payload import PayloadConfig, PayloadModel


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

    def object(self, name: str, stage: str = "goal") -> ObjectModel:
        """The scene object ``name``; a typed error listing the valid names otherwise."""
        try:
            return self.scene.objects[name]
        except KeyError:
            raise PlanningError(stage, ErrorCode.UNKNOWN_OBJECT,
                                f"unknown object {name!r}; scene {self.scene.name!r} has "
                                f"{sorted(self.scene.objects)}") from None

    def destination(self, name: str, stage: str = "goal") -> Destination:
        """The scene destination ``name`` ('' = the default task's); typed error otherwise."""
        name = name or self.scene.default_task.destination
        try:
            return self.scene.destinations[name]
        except KeyError:
            raise PlanningError(stage, ErrorCode.UNKNOWN_DESTINATION,
                                f"unknown destination {name!r}; scene {self.scene.name!r} has "
                                f"{sorted(self.scene.destinations)}") from None
