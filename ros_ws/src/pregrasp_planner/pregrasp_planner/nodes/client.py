"""An rclpy client for a running graph, for scripts (scripts/soak) and the graph tests: one
node, one single-threaded executor spun in a background thread, every call made from inside
that executor (rclpy 7.1.6's ActionClient drops responses to requests issued from other
threads), so a caller's thread may block on results while feedback keeps arriving."""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

import rclpy
from pregrasp_runtime.action_qos import action_service_qos
from pregrasp_runtime.server_liveliness import ServerLiveliness
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future


class GraphClient:
    """Send goals, call services and collect topic messages from outside the graph."""

    def __init__(self, name: str = "graph_test_client", domain_id: int | None = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[str, ActionClient] = {}
        self._liveliness: dict[str, ServerLiveliness] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def _in_executor(self, fn: Callable[[], Any], timeout_s: float = 10.0) -> Any:
        """Run fn() inside the executor thread and return its result."""
        done = threading.Event()
        box: dict[str, Any] = {}

        async def task() -> None:
            try:
                box["value"] = fn()
            except Exception as err:  # noqa: BLE001
                box["error"] = err
            done.set()

        self.executor.create_task(task)
        if not done.wait(timeout_s):
            raise TimeoutError("executor task did not run")
        if "error" in box:
            raise box["error"]
        return box["value"]

    def action(self, action_type: Any, name: str) -> ActionClient:
        if name not in self._clients:
            self._clients[name] = self._in_executor(
                lambda: ActionClient(self.node, action_type, name, **action_service_qos()))
        return self._clients[name]

    def wait_for_server(self, action_type: Any, name: str, timeout_s: float = 30.0) -> None:
        client = self.action(action_type, name)
        deadline = time.monotonic() + timeout_s
        while not client.server_is_ready():
            if time.monotonic() > deadline:
                raise AssertionError(f"action server {name} not available")
            time.sleep(0.1)

    def wait_alive(self, name: str, timeout_s: float = 30.0) -> None:
        """Wait until a server of action `name` asserts its liveliness (server_liveliness):
        a restarted node is alive again, where its name alone may be the dead one's."""
        if name not in self._liveliness:
            self._liveliness[name] = self._in_executor(
                lambda: ServerLiveliness(self.node, name))
        deadline = time.monotonic() + timeout_s
        while not self._liveliness[name].alive:
            if time.monotonic() > deadline:
                raise AssertionError(f"no live server of {name} within {timeout_s:.0f} s")
            time.sleep(0.05)

    def send_goal(self, action_type: Any, name: str, goal: Any,
                  feedback: list | None = None) -> Any:
        """Send a goal; returns the goal handle (accepted or not)."""
        client = self.action(action_type, name)
        cb = None if feedback is None else (lambda msg: feedback.append(msg.feedback))
        future: Future = self._in_executor(lambda: client.send_goal_async(goal,
                                                                          feedback_callback=cb))
        return self.wait_future(future, 15.0, "goal response")

    def result(self, handle: Any, timeout_s: float) -> Any:
        """(status, result) of an accepted goal."""
        future = self._in_executor(handle.get_result_async)
        response = self.wait_future(future, timeout_s, "result")
        return response.status, response.result

    def cancel(self, handle: Any) -> Any:
        future = self._in_executor(handle.cancel_goal_async)
        return self.wait_future(future, 10.0, "cancel response")

    def call(self, action_type: Any, name: str, goal: Any, timeout_s: float = 300.0,
             feedback: list | None = None) -> tuple[int, Any]:
        handle = self.send_goal(action_type, name, goal, feedback)
        assert handle.accepted, f"{name} rejected the goal"
        return self.result(handle, timeout_s)

    @staticmethod
    def wait_future(future: Future, timeout_s: float, what: str) -> Any:
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
            time.sleep(0.02)
        return future.result()

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 10) -> list:
        """Collect every message on `topic` into the returned list."""
        received: list = []
        self._in_executor(lambda: self.node.create_subscription(msg_type, topic,
                                                                received.append, qos))
        return received

    def call_service(self, srv_type: Any, name: str, request: Any, timeout_s: float = 10.0) -> Any:
        client = self._in_executor(lambda: self.node.create_client(srv_type, name))
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise AssertionError(f"service {name} not available")
            time.sleep(0.05)
        future = self._in_executor(lambda: client.call_async(request))
        return self.wait_future(future, timeout_s, name)
