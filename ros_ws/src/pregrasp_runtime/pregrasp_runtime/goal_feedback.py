"""Every action server's feedback, also on a plain topic that every MCAP reader decodes.

An action's feedback travels on ``<action>/_action/feedback`` as
``pkg/action/X_FeedbackMessage``. That action-internal type name is outside the ``.msg``
grammar `mcap_ros2` (mcap-ros2-support 0.6.0) parses: its rosidl parser accepts a message name
``^[A-Z][A-Za-z0-9]*$`` after stripping one of ``_Request``, ``_Response``, ``_Goal``,
``_Result``, ``_Feedback``, and ``X_FeedbackMessage`` ends in none of them, so it raises
``InvalidResourceName`` whatever the schema text (and it decodes no ``ros2idl`` schema at all).
The recorder therefore leaves that topic out (`wam_sim.recorder_topics`), and each server
publishes the same content here: ``<action>/feedback`` of type ``pkg/msg/XGoalFeedback``, the
goal id followed by the feedback's fields (the same CDR layout as the feedback message).
"""
from __future__ import annotations

import importlib
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile

__all__ = ["GoalFeedbackPublisher", "goal_feedback_type"]

# rclpy's ActionServer publishes feedback with QoSProfile(depth=10) (reliable, volatile):
# the same offer, so a recorder requests the same QoS on both topics.
FEEDBACK_QOS = QoSProfile(depth=10)


def goal_feedback_type(action_type: type) -> type:
    """``pkg.action.X`` -> the message class ``pkg.msg.XGoalFeedback``."""
    package = action_type.__module__.split(".")[0]
    return getattr(importlib.import_module(f"{package}.msg"), f"{action_type.__name__}GoalFeedback")


class GoalFeedbackPublisher:
    """Publishes a goal's feedback on the action and on ``<action_name>/feedback``."""

    def __init__(self, node: Node, action_type: type, action_name: str) -> None:
        self.msg_type = goal_feedback_type(action_type)
        self.topic = f"{action_name.rstrip('/')}/feedback"
        self._fields = list(action_type.Feedback.get_fields_and_field_types())
        self._publisher = node.create_publisher(self.msg_type, self.topic, FEEDBACK_QOS)

    def publish(self, goal_handle: Any, feedback: Any) -> None:
        """`goal_handle.publish_feedback(feedback)`, then the same on the plain topic."""
        goal_handle.publish_feedback(feedback)
        message = self.msg_type()
        message.goal_id = goal_handle.goal_id
        for name in self._fields:
            setattr(message, name, getattr(feedback, name))
        self._publisher.publish(message)
