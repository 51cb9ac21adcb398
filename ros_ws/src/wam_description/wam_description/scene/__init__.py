"""Scenes of the transport tasks: furniture, pivoting objects, grasp and destination regions.

    from wam_description.scene import load_scene
    scene = load_scene("kettle_counter")          # or load_scene() for the default scene
    kettle = scene.objects["kettle"]
    T_world_kettle = kettle.T_world_object(kettle.theta_initial_rad)
    grasps = kettle.grasp_regions[0].grid((1, 1, 1, 3, 1, 1))   # (3, 4, 4) T_object_grasp

No ROS imports: usable from plain Python and from the planning library.
"""
from . import geometry
from .loader import SCENES_DIR, available_scenes, default_scene_name, load_scene, scene_path
from .model import Box, Destination, ObjectModel, Primitive, Scene, Task, TaskSpaceRegion
from .yaml_file import MAX_SCENE_BYTES, MAX_SCENE_DEPTH, SceneError

__all__ = [
    "Box", "Destination", "MAX_SCENE_BYTES", "MAX_SCENE_DEPTH", "ObjectModel", "Primitive",
    "SCENES_DIR", "Scene", "SceneError", "Task",
    "TaskSpaceRegion", "available_scenes", "default_scene_name", "geometry", "load_scene",
    "scene_path",
]
