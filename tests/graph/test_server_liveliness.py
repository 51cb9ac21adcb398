"""Dead or stalled action servers, told by writer liveliness (pregrasp_runtime.server_liveliness).

The property the graph relies on: a server that stops asserting (SIGSTOP, SIGKILL) lapses
within a couple of seconds while its endpoints stay matched, so graph presence cannot tell a
dead server from a live one; a stalled server that resumes is alive again at once, with no
rediscovery, however long it was silent (longer than the old 1.2 s participant lease here).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from action_msgs.msg import GoalStatus
from pregrasp_msgs.action import PlanReach

from graph_utils import REPO_ROOT, ros_env, wait_until
from pregrasp_planner.nodes.client import GraphClient
from pregrasp_runtime.child_process import terminate_with_parent
from pregrasp_runtime.server_liveliness import ServerLiveliness

pytestmark = pytest.mark.graph
ACTION = "/liveliness_probe"

# A bare action server with the graph's server QoS; each goal succeeds at once.
SERVER = f"""
import rclpy
from rclpy.action import ActionServer
from pregrasp_msgs.action import PlanReach
from pregrasp_runtime.action_qos import action_server_qos

def execute(goal_handle):
    goal_handle.succeed()
    return PlanReach.Result()

rclpy.init()
node = rclpy.create_node("liveliness_probe_server")
ActionServer(node, PlanReach, "{ACTION}", execute, **action_server_qos())
rclpy.spin(node)
"""


@pytest.fixture
def client():
    c = GraphClient("liveliness_test_client")
    yield c
    c.close()


def _start_server() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", SERVER], env=ros_env(), cwd=REPO_ROOT,
                            stdout=subprocess.DEVNULL, start_new_session=True,
                            preexec_fn=terminate_with_parent)


def test_a_stalled_server_lapses_and_recovers_and_a_killed_one_lapses(client) -> None:
    server = _start_server()
    try:
        watch = client._in_executor(lambda: ServerLiveliness(client.node, ACTION))
        action = client.action(PlanReach, ACTION)
        wait_until(lambda: watch.alive and action.server_is_ready(), 60.0,
                   what="the server alive")

        os.kill(server.pid, signal.SIGSTOP)
        wait_until(lambda: watch.lost, 10.0, what="the stopped server's liveliness to lapse")
        time.sleep(2.0)   # silent past the old participant lease, 1.2 s
        assert action.server_is_ready()  # still matched: presence says nothing of life
        os.kill(server.pid, signal.SIGCONT)
        wait_until(lambda: watch.alive, 5.0, what="the resumed server alive again")
        status, _ = client.call(PlanReach, ACTION, PlanReach.Goal(), 30.0)
        assert status == GoalStatus.STATUS_SUCCEEDED  # it answers: nothing to rediscover

        os.killpg(server.pid, signal.SIGKILL)
        server.wait(timeout=10.0)
        wait_until(lambda: watch.lost, 10.0, what="the killed server's liveliness to lapse")
        # Its endpoints outlive it until the participant lease (10 s) runs out.
        assert client.node.count_publishers(f"{ACTION}/_action/status") == 1
    finally:
        if server.poll() is None:
            os.kill(server.pid, signal.SIGCONT)
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(timeout=10.0)
