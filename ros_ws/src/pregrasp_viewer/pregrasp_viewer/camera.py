"""Where the view's camera starts (world frame, metres).

It looks at the point halfway between the robot's shoulders and the scene's objects, from
the side: turned CAMERA_YAW_RAD counter-clockwise (seen from above) from the robot-to-object
direction, and above the table. In the packaged scenes that is the side away from the wall,
with the arm, the object and the destination in view.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["default_camera"]

SHOULDER_HEIGHT_M = 0.9     # above herb_base
CAMERA_YAW_RAD = math.radians(65.0)
CAMERA_ELEVATION_RAD = math.radians(32.0)


def default_camera(markers: Any | None, robot_base: np.ndarray | None = None,
                   distance_m: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """(look_at, position) [m] framing the robot (herb_base at `robot_base`, default the
    origin) and the objects of a MarkerArray."""
    robot = (np.zeros(3) if robot_base is None else np.asarray(robot_base, float)) \
        + np.array([0.0, 0.0, SHOULDER_HEIGHT_M])
    centres = [np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
               for m in (markers.markers if markers is not None else [])
               if m.ns.startswith("object/")]
    objects = np.mean(centres, axis=0) if centres else robot + np.array([1.0, 0.0, 0.0])
    look_at = 0.5 * (robot + objects)
    heading = math.atan2(objects[1] - robot[1], objects[0] - robot[0]) + CAMERA_YAW_RAD
    direction = np.array([math.cos(heading) * math.cos(CAMERA_ELEVATION_RAD),
                          math.sin(heading) * math.cos(CAMERA_ELEVATION_RAD),
                          math.sin(CAMERA_ELEVATION_RAD)])
    return look_at, look_at + distance_m * direction
