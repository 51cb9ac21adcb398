"""Awaiting child actions and services from inside an async action server, with timeouts.

rclpy futures can be awaited in a coroutine run by the executor, but there is no
`asyncio.wait_for`: `AsyncCalls.wait` polls the future at a short period (a one-shot timer
per poll) and gives up on its deadline, on a cancel request of the parent goal, or when the
server behind the future is no longer alive (its status writer's DDS liveliness,
`pregrasp_runtime.server_liveliness`: a killed server keeps its endpoints in the graph until
the participant lease, 10 s, runs out, but stops asserting liveliness at once).
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

from rclpy.action import ActionClient
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from pregrasp_runtime.server_liveliness import ServerLiveliness

from pregrasp_planner.errors import ErrorCode, PlanningError

POLL_PERIOD_S = 0.05
# A server not alive this long is dead. Its liveliness lapses LIVELINESS_LEASE_S (1 s) after
# its last assertion, so a killed server is reported about 1.1-1.6 s after it died; the grace
# lets a server whose assertions were late on a loaded machine carry on.
SERVER_GONE_GRACE_S = 0.5
SERVER_WAIT_S = 5.0  # a stage's server never seen alive this long is reported missing
# s a dead server may take to come back before it is reported: a restarted node's endpoints
# reach a long-running node's graph up to about 2 s after a new node sees them (measured).
RESTART_GRACE_S = 2.0
CHILD_STOP_WAIT_S = 1.0  # after canceling a child goal, wait this long for it to end
# s a ready server may take to be named in the graph. Until its node's name has arrived, its
# participant may not yet have matched our response readers either: a goal sent then can
# be accepted with the acceptance lost (a fresh clone's run waited out the 10 s for a
# restarted selector). The name, not matching, is what the graph lets a client observe.
SERVER_NAME_WAIT_S = 5.0
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"  # rmw_dds_common's name for a node not yet named


class ParentCanceled(Exception):
    """The parent goal was asked to cancel while waiting."""


class AsyncCalls:
    """Awaitable helpers bound to one node and callback group."""

    def __init__(self, node: Node, group: CallbackGroup) -> None:
        self._node = node
        self._group = group
        self._server_nodes: dict[str, tuple[str, ...]] = {}  # action -> nodes last serving it
        self._liveliness: dict[str, ServerLiveliness] = {}

    def watch(self, action_name: str) -> ServerLiveliness:
        """The liveliness watch of `action_name`'s servers. Call it for every action the node
        uses when the node starts, so that the watch has matched by the first goal."""
        if action_name not in self._liveliness:
            self._liveliness[action_name] = ServerLiveliness(self._node, action_name,
                                                             self._group)
        return self._liveliness[action_name]

    def server_alive(self, client: ActionClient, action_name: str) -> bool:
        """The server is matched (`server_is_ready`) and asserts its liveliness."""
        return client.server_is_ready() and self.watch(action_name).alive

    async def sleep(self, seconds: float) -> None:
        """Yield to the executor for `seconds` (s)."""
        done = Future()
        timer = self._node.create_timer(max(seconds, 1e-3), lambda: done.done() or
                                        done.set_result(None), callback_group=self._group)
        try:
            await done
        finally:
            timer.cancel()
            self._node.destroy_timer(timer)

    async def wait(self, future: Future, timeout_s: float, stage: str, what: str,
                   is_canceled: Callable[[], bool] = lambda: False,
                   server_ready: Callable[[], bool] | None = None,
                   server_node: str = "") -> Any:
        """Result of `future`; ParentCanceled on cancel; NODE_UNAVAILABLE when there is no
        answer within `timeout_s` or the server (`server_node`, for the message) has been gone
        from the graph for SERVER_GONE_GRACE_S.
        (TIMEOUT is left to mean a planner's own time limit, which the fetch falls back on.)"""
        deadline = time.monotonic() + timeout_s
        gone_since: float | None = None
        while not future.done():
            if is_canceled():
                raise ParentCanceled()
            now = time.monotonic()
            if now > deadline:
                raise PlanningError(stage, ErrorCode.NODE_UNAVAILABLE,
                                    f"{what} did not answer within {timeout_s:.1f} s")
            if server_ready is not None:
                if server_ready():
                    gone_since = None
                elif gone_since is None:
                    gone_since = now
                elif now - gone_since > SERVER_GONE_GRACE_S:
                    raise PlanningError(stage, ErrorCode.NODE_UNAVAILABLE,
                                        f"{what}: {server_node or 'its server'} is no longer "
                                        "alive while working on the goal (the node died or "
                                        "hangs)")
            await self.sleep(POLL_PERIOD_S)
        return future.result()

    async def wait_for_server(self, client: ActionClient, timeout_s: float, stage: str,
                              name: str) -> str:
        """Wait until an action server is matched and alive; NODE_UNAVAILABLE after
        `timeout_s`, or after RESTART_GRACE_S when the server seen before is still not alive.
        Returns the server's node ("the reach_planner node"), named in later errors."""
        start = time.monotonic()
        earlier = self._server_nodes.get(name, ())
        liveliness = self.watch(name)
        while not self.server_alive(client, name):
            # A server seen before that is still not alive after the grace died: say so then
            # rather than wait out the timeout. A restarted server is alive before all its
            # endpoints are matched, so it is waited for.
            now = time.monotonic()
            gone = bool(earlier) and now - start > RESTART_GRACE_S and not liveliness.alive
            if gone or now - start > timeout_s:
                if gone:
                    who = f"{_describe(earlier)}, which served it before, is gone: it died"
                elif client.server_is_ready():
                    who = "its node is in the graph but not alive: it died or hangs"
                else:
                    who = "its node is not running or died"
                raise PlanningError(stage, ErrorCode.NODE_UNAVAILABLE,
                                    f"action server {name} is not available ({who}; "
                                    "scripts/start restarts a node that died)")
            await self.sleep(0.1)
        named_by_s = time.monotonic() + SERVER_NAME_WAIT_S
        nodes = self.server_nodes(name)
        while (not nodes or UNKNOWN_NODE_NAME in nodes) and time.monotonic() < named_by_s:
            await self.sleep(POLL_PERIOD_S)
            nodes = self.server_nodes(name)
        nodes = tuple(n for n in nodes if n != UNKNOWN_NODE_NAME)
        if nodes:
            self._server_nodes[name] = nodes
        return _describe(nodes)

    def server_nodes(self, action_name: str) -> tuple[str, ...]:
        """The nodes serving `action_name`, from the graph (its status publishers)."""
        return tuple(sorted({info.node_name for info in self._node.get_publishers_info_by_topic(
            f"{action_name}/_action/status")}))

    async def run_action(self, client: ActionClient, name: str, goal: Any, stage: str,
                         timeout_s: float, is_canceled: Callable[[], bool],
                         feedback: Callable[[Any], None] | None = None) -> Any:
        """Send `goal`, await the result; cancel the child goal if the parent is canceled or
        the wait times out. Returns the action's Result (any status); raises PlanningError
        when the goal is rejected or the server does not answer."""
        def alive() -> bool:
            return self.server_alive(client, name)

        server_node = await self.wait_for_server(client, SERVER_WAIT_S, stage, name)
        send = client.send_goal_async(goal, feedback_callback=feedback)
        # Not cancelable while the answer is pending: a goal canceled now would still be
        # accepted and run unsupervised. Acceptance takes milliseconds.
        child = await self.wait(send, 10.0, stage, f"{name} (goal acceptance)",
                                server_ready=alive, server_node=server_node)
        if not child.accepted:
            raise PlanningError(stage, ErrorCode.BUSY,
                                f"{name} rejected the goal (busy with another goal)")
        result_future = child.get_result_async()
        try:
            response = await self.wait(result_future, timeout_s, stage, name, is_canceled,
                                       server_ready=alive, server_node=server_node)
        except (ParentCanceled, PlanningError):
            child.cancel_goal_async()
            # Give the child a moment to end, so the next goal does not find it still busy.
            deadline = time.monotonic() + CHILD_STOP_WAIT_S
            while not result_future.done() and time.monotonic() < deadline and alive():
                await self.sleep(POLL_PERIOD_S)
            raise
        return response.result


def _describe(nodes: tuple[str, ...]) -> str:
    """("reach_planner",) -> "the reach_planner node" ("" for none)."""
    return f"the {' / '.join(nodes)} node" if nodes else ""


class SafeActionClient(ActionClient):
    """ActionClient whose request bookkeeping cannot race its response handling.

    rclpy 7.1.6 sends a goal/cancel/result request and only then records it as pending; with a
    MultiThreadedExecutor the response can be handled in between by another thread and is
    dropped ("Ignoring unexpected goal response"), leaving the caller waiting forever. One lock
    around sending-and-recording and around response handling closes that window.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._bookkeeping = threading.RLock()

    def send_goal_async(self, *args: Any, **kwargs: Any) -> Future:
        with self._bookkeeping:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, goal_handle: Any) -> Future:
        with self._bookkeeping:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle: Any) -> Future:
        with self._bookkeeping:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data: Any) -> None:
        with self._bookkeeping:
            await super().execute(taken_data)
