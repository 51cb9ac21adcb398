"""The provided `ros2` command against the live graph: echo a joint state, send a fetch."""
from __future__ import annotations

import subprocess

import pytest
import yaml

from graph_utils import REPO_ROOT, ros_env, start_graph

pytestmark = pytest.mark.graph
ROS2 = str(REPO_ROOT / "scripts" / "bin" / "ros2")


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli_graph")
    g = start_graph("kettle_counter", tmp)
    try:
        yield g
    finally:
        g.stop()


def _ros2(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([ROS2, *args], env=ros_env(), capture_output=True, text=True,
                          timeout=timeout_s, cwd=REPO_ROOT)


def test_topic_echo_once_joint_states(graph) -> None:
    out = _ros2("topic", "echo", "--once", "/joint_states")
    assert out.returncode == 0, out.stderr
    msg = yaml.safe_load(out.stdout.split("\n---")[0])
    assert msg["name"][:7] == [f"wam_j{i}" for i in range(1, 8)]
    assert len(msg["name"]) == len(msg["position"]) == len(msg["velocity"]) == 15
    assert set(msg["header"]["stamp"]) == {"sec", "nanosec"}


def test_action_send_goal_fetch_object(graph) -> None:
    out = _ros2("action", "send_goal", "/fetch_object", "pregrasp_msgs/action/FetchObject",
                "{object_name: kettle, plan_only: true, seed: 3}", "--feedback")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "Goal accepted with ID:" in text and "Feedback:" in text
    assert "Goal finished with status: SUCCEEDED" in text
    # As ros2cli prints it: "Result:\n    <yaml>", only the first line indented.
    block = text.split("Result:\n")[1].split("\nGoal finished")[0].splitlines()
    result = yaml.safe_load("\n".join([block[0].strip(), *block[1:]]))
    assert result["success"] is True and result["error_code"] == 0
