"""The action services' QoS: rclpy's service default with a queue sized for goal bursts."""
from __future__ import annotations

import inspect

from rclpy.action import ActionClient, ActionServer
from rclpy.qos import qos_profile_services_default

from pregrasp_runtime.action_qos import (ACTION_REQUEST_QUEUE_DEPTH, ACTION_SERVICE_QOS,
                                         action_service_qos)


def test_keywords_are_the_service_profiles_of_both_ends() -> None:
    kwargs = action_service_qos()
    for end in (ActionServer, ActionClient):
        parameters = inspect.signature(end.__init__).parameters
        assert sorted(kwargs) == sorted(p for p in parameters if p.endswith("_service_qos_profile"))
    assert all(profile is ACTION_SERVICE_QOS for profile in kwargs.values())


def test_only_the_depth_differs_from_rclpys_service_default() -> None:
    assert ACTION_SERVICE_QOS.depth == ACTION_REQUEST_QUEUE_DEPTH
    assert ACTION_REQUEST_QUEUE_DEPTH > qos_profile_services_default.depth
    for policy in ("history", "reliability", "durability", "deadline", "lifespan", "liveliness"):
        assert getattr(ACTION_SERVICE_QOS, policy) == getattr(qos_profile_services_default, policy)
