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


def test_servers_offer_the_status_liveliness_every_client_accepts() -> None:
    from rclpy.qos import (LivelinessPolicy, QoSCompatibility, qos_check_compatible,
                           qos_profile_action_status_default)

    from pregrasp_runtime.action_qos import action_server_qos
    from pregrasp_runtime.server_liveliness import LIVELINESS_LEASE_S, STATUS_QOS

    kwargs = action_server_qos()
    parameters = inspect.signature(ActionServer.__init__).parameters
    assert set(kwargs) <= set(parameters)
    offered = kwargs["status_pub_qos_profile"]
    assert offered.liveliness == LivelinessPolicy.AUTOMATIC
    assert offered.liveliness_lease_duration.nanoseconds == round(LIVELINESS_LEASE_S * 1e9)
    assert qos_check_compatible(offered, STATUS_QOS)[0] == QoSCompatibility.OK  # our watch
    # rclpy's (and ros2cli's) action clients request the status default, whose liveliness is
    # "system default": rclpy can only warn, since the rmw decides (Fast DDS: automatic with an
    # infinite lease, which accepts any offer; tests/graph/test_server_liveliness.py has such a
    # client match a server).
    compatibility, reason = qos_check_compatible(offered, qos_profile_action_status_default)
    assert compatibility != QoSCompatibility.ERROR, reason
    # the rest is the status default: a client sees the same status history as before
    for policy in ("history", "depth", "reliability", "durability"):
        assert getattr(offered, policy) == getattr(qos_profile_action_status_default, policy)
