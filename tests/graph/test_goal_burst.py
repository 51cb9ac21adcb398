"""A burst of FetchObject goals: every request hears "accepted" or "rejected" (issue 14).

50 client nodes, each with its own action client, send a plan-only fetch at the same moment.
The orchestrator runs one fetch at a time, so exactly one goal is accepted and the other 49
are rejected; with rclpy's default service depth (10) on the servers and the clients, 10 of the
50 were answered (and the one accepted was not among them)."""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Iterator

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from pregrasp_msgs.action import FetchObject
from pregrasp_runtime.action_qos import action_service_qos
from rclpy.action.client import ClientGoalHandle
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from graph_utils import start_graph, wait_until
from pregrasp_planner.nodes.async_calls import SafeActionClient
from pregrasp_planner.nodes.supervisor import Graph

pytestmark = pytest.mark.graph
FETCH = "/fetch_object"
N_CLIENTS = 50
ANSWER_BOUND_S = 30.0      # every goal response within this [s] of the burst
RESULT_BOUND_S = 60.0      # the accepted (then canceled) fetch ends within this [s]
# A domain of its own, away from the other graph modules' (stale discovery of their servers).
DOMAIN_ID = (int(os.environ.get("ROS_DOMAIN_ID", "1")) + 75) % 100 + 1


class BurstClients:
    """`N_CLIENTS` nodes in this process, each with its own FetchObject client, spun by one
    MultiThreadedExecutor in a background thread."""

    def __init__(self, count: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN_ID)
        self.nodes = [Node(f"burst_client_{i}", context=self.context) for i in range(count)]
        # Each client's response queue must hold a burst too (see pregrasp_runtime.action_qos).
        self.clients = [SafeActionClient(node, FetchObject, FETCH, **action_service_qos())
                        for node in self.nodes]
        self.executor = MultiThreadedExecutor(context=self.context)
        for node in self.nodes:
            self.executor.add_node(node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)

    def send_at_once(self, goal: FetchObject.Goal) -> list[Future]:
        """Every client sends `goal` as soon as all are ready to (a barrier); the futures of
        their goal responses, in client order."""
        barrier = threading.Barrier(len(self.clients))
        futures: list[Future | None] = [None] * len(self.clients)

        def send(i: int) -> None:
            barrier.wait()
            futures[i] = self.clients[i].send_goal_async(goal)

        threads = [threading.Thread(target=send, args=(i,)) for i in range(len(self.clients))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=10.0)
        assert all(f is not None for f in futures), "a client could not send its goal"
        return futures  # type: ignore[return-value]


@pytest.fixture
def graph(tmp_path: Path) -> Iterator[Graph]:
    graph = start_graph("kettle_counter", tmp_path, DOMAIN_ID)
    try:
        yield graph
    finally:
        graph.stop()


@pytest.fixture
def burst() -> Iterator[BurstClients]:
    clients = BurstClients(N_CLIENTS)
    yield clients
    clients.close()


def _all_done(futures: list[Future], timeout_s: float) -> None:
    """Wait until every future is done or `timeout_s` [s] has passed (no error: the caller
    counts what was answered)."""
    deadline = time.monotonic() + timeout_s
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        time.sleep(0.05)


def _finish(handle: ClientGoalHandle, timeout_s: float) -> int:
    """Cancel an accepted goal and wait for its result; its final status."""
    handle.cancel_goal_async()
    result: Future = handle.get_result_async()
    wait_until(result.done, timeout_s, what="the accepted fetch's result")
    return result.result().status


def test_every_goal_of_a_burst_is_answered_one_accepted(graph: Graph,
                                                        burst: BurstClients) -> None:
    deadline = time.monotonic() + 30.0
    for client in burst.clients:
        assert client.wait_for_server(timeout_sec=max(0.1, deadline - time.monotonic())), \
            "a burst client never discovered /fetch_object"
    goal = FetchObject.Goal(object_name="kettle", plan_only=True, seed=3)
    futures = burst.send_at_once(goal)
    _all_done(futures, ANSWER_BOUND_S)
    handles = [f.result() for f in futures if f.done()]
    accepted = [h for h in handles if h.accepted]
    counts = (f"{len(handles)}/{N_CLIENTS} answered within {ANSWER_BOUND_S:.0f} s, "
              f"{len(accepted)} accepted, {len(handles) - len(accepted)} rejected")
    print(counts)
    assert len(handles) == N_CLIENTS and len(accepted) == 1, counts
    assert _finish(accepted[0], RESULT_BOUND_S) in (GoalStatus.STATUS_CANCELED,
                                                    GoalStatus.STATUS_SUCCEEDED)
    # The orchestrator is free again: the next goal is accepted (then canceled).
    again: Future = burst.clients[0].send_goal_async(goal)
    wait_until(again.done, 10.0, what="the goal response after the burst")
    assert again.result().accepted, "the orchestrator rejected a goal after the burst"
    assert _finish(again.result(), RESULT_BOUND_S) in (GoalStatus.STATUS_CANCELED,
                                                       GoalStatus.STATUS_SUCCEEDED)
