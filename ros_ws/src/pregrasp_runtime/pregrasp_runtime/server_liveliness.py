"""Is an action server alive? DDS writer liveliness on its status topic, not graph presence.

Every action server of the graph offers AUTOMATIC liveliness with a `LIVELINESS_LEASE_S`
lease on ``<action>/_action/status`` (`action_qos.action_server_qos`): Fast DDS asserts it
from the participant's own threads, so a server busy planning stays alive, and a killed one
stops asserting. A `ServerLiveliness` subscribes to that topic requesting the same lease and
counts the writers alive: a killed server is not alive about 0.6-1.0 s after the kill
(measured: 0.63 s after SIGKILL, 0.73 s after SIGSTOP), wherever its endpoints still are.

Why not the graph (DDS participant lease), as before: a participant lease short enough to
report a dead node in 2 s (1.2 s) also expires for a live node whose announcements are late
on a loaded machine, and Fast DDS 2.14 does not recover when only one side expired it. The
side that dropped the other rediscovers the participant at its next announcement, but the
other side never dropped anything, so it does not send its endpoints again: the server stays
out of that node's graph for good (Fast-DDS issues #155 and #457 describe the mechanism;
here, a node announcing every 2 s with a 1.2 s lease was never seen by a running client in
20 s, while one announcing every 0.2 s was seen in 0.1 s). CI once lost /plan_reach that way
for a whole test module. Liveliness has no such failure: a late assertion makes the writer
"not alive" until the next one, its endpoints stay matched, and it is alive again at once
(measured: alive 0.0 s after SIGCONT). So the participant lease is long again
(config/fastdds_profile.xml) and death is detected here.

The lease must be offered: a default-QoS reader (it requests an infinite lease) matches a
server offering 1 s but gets no liveliness events (measured), and by the DDS rules a writer
offering a longer lease than the reader requests does not match it. So this watch requests
exactly the lease the servers offer, and a server outside the project that offers none
(rclpy's default) is never alive to it: give it `action_qos.action_server_qos()`.
"""
from __future__ import annotations

from action_msgs.msg import GoalStatusArray
from rclpy.callback_groups import CallbackGroup
from rclpy.duration import Duration
from rclpy.event_handler import QoSLivelinessChangedInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import LivelinessPolicy, QoSProfile, qos_profile_action_status_default

__all__ = ["LIVELINESS_LEASE_S", "STATUS_QOS", "ServerLiveliness"]

#: s without an assertion after which a server's status writer is not alive. Fast DDS asserts
#: automatic liveliness several times per lease; 1 s lets a killed server be reported within
#: 2 s (issue 14) with a grace for one late assertion.
LIVELINESS_LEASE_S = 1.0

#: The action status topic's default QoS (reliable, transient local, depth 1) with automatic
#: liveliness and the lease above: what servers offer and watchers request.
STATUS_QOS = QoSProfile(history=qos_profile_action_status_default.history,
                        depth=qos_profile_action_status_default.depth,
                        reliability=qos_profile_action_status_default.reliability,
                        durability=qos_profile_action_status_default.durability,
                        liveliness=LivelinessPolicy.AUTOMATIC,
                        liveliness_lease_duration=Duration(seconds=LIVELINESS_LEASE_S))


class ServerLiveliness:
    """The liveliness of the servers of one action, as seen by `node`.

    Create it when the node starts, next to the action client: a watch created just before it
    is read has not yet matched, and reads "not alive".
    """

    def __init__(self, node: Node, action_name: str,
                 callback_group: CallbackGroup | None = None) -> None:
        self.action_name = action_name
        self._alive_count = 0
        self._not_alive_count = 0
        self._subscription = node.create_subscription(
            GoalStatusArray, f"{action_name}/_action/status", lambda _msg: None, STATUS_QOS,
            callback_group=callback_group,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))

    def _on_liveliness(self, info: QoSLivelinessChangedInfo) -> None:
        self._alive_count = info.alive_count
        self._not_alive_count = info.not_alive_count

    @property
    def alive(self) -> bool:
        """At least one server of the action asserts its liveliness."""
        return self._alive_count > 0

    @property
    def lost(self) -> bool:
        """No server is alive, and one that was has stopped asserting (died or hangs)."""
        return self._alive_count == 0 and self._not_alive_count > 0

    def destroy(self, node: Node) -> None:
        node.destroy_subscription(self._subscription)
