"""QoS of the goal, cancel and result services (and the status topic) of every action server.

rclpy's `ActionServer` and `ActionClient` give each of the three services
`qos_profile_services_default`: reliable, volatile, KEEP_LAST with depth 10. Both ends need more:
the server's request queue (of 50 goals sent at once it took 17, the rest were overwritten), and
every client's response queue, because Fast DDS delivers each response to every client's reader
and filters out the others' only when the client takes it, so 50 answers at once overwrite a
client's own. Measured with 50 clients (tests/graph/test_goal_burst.py): both depths 10, 10 of
50 answered; server 1000 and clients 10, 11-17; server 10 and clients 1000, 25; both 1000, 50.

`ACTION_REQUEST_QUEUE_DEPTH` sizes these queues for the bursts a user can send: every request of
a burst up to that size is answered (all but one goal are rejected quickly by the one-at-a-time
servers, so the queues drain in milliseconds). The history grows as samples arrive: an idle
server with depth 1000 takes about 0.1 MiB more than with depth 10 (measured, Fast DDS).
"""
from __future__ import annotations

from pregrasp_runtime.server_liveliness import STATUS_QOS
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["ACTION_REQUEST_QUEUE_DEPTH", "ACTION_SERVICE_QOS", "action_server_qos",
           "action_service_qos"]

#: Requests (and responses) each action service of a server queues before the oldest is
#: dropped: 1000 concurrent goal, cancel or result requests all get an answer.
ACTION_REQUEST_QUEUE_DEPTH = 1000

#: `qos_profile_services_default` (reliable, volatile, keep last) with the depth above.
ACTION_SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                                depth=ACTION_REQUEST_QUEUE_DEPTH,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)


def action_service_qos() -> dict[str, QoSProfile]:
    """Keyword arguments for `rclpy.action.ActionServer` and `ActionClient` (the same names):
    the goal, result and cancel services' QoS profiles."""
    return {"goal_service_qos_profile": ACTION_SERVICE_QOS,
            "result_service_qos_profile": ACTION_SERVICE_QOS,
            "cancel_service_qos_profile": ACTION_SERVICE_QOS}


def action_server_qos() -> dict[str, QoSProfile]:
    """Keyword arguments for `rclpy.action.ActionServer`: the services' profiles above, and a
    status publisher that offers liveliness (`server_liveliness`), so that clients can tell a
    dead server from a busy one."""
    return {**action_service_qos(), "status_pub_qos_profile": STATUS_QOS}
