"""A planner node's ROS parameters on a running node (issue 16, item 3): started as `ros2 run`
starts it (the installed console script, found through the ament index) with the installed
default parameters file and an override file after it; the next goal uses a parameter set
over the parameter services; a set the config refuses comes back with the config's message;
a goal's own non-zero setting still wins; a params file the config refuses ends the node with
exit code 2 and that message."""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path
from typing import Iterator

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from pregrasp_msgs.action import SelectTransition
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter

from graph_utils import REPO_ROOT, ros_env
from pregrasp_planner.nodes.client import GraphClient
from pregrasp_runtime.child_process import terminate_with_parent

pytestmark = pytest.mark.graph
NODE = "transition_selector"
SCENE = "kettle_counter"
SELECTION_S = 120.0  # a selection over 12 orientations takes seconds; generous under load


def _console_script(package: str, name: str) -> Path:
    """Where `ros2 run package name` finds the executable (<prefix>/lib/<package>/<name>)."""
    return Path(get_package_prefix(package)) / "lib" / package / name


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen([str(_console_script("pregrasp_planner", NODE)), "--ros-args",
                                 "-p", f"scene:={SCENE}", *args], stdout=out,
                                stderr=subprocess.STDOUT, env=ros_env(), cwd=REPO_ROOT,
                                start_new_session=True, preexec_fn=terminate_with_parent)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)


@pytest.fixture(scope="module")
def selector(tmp_path_factory) -> Iterator[tuple[subprocess.Popen, Path]]:
    tmp = tmp_path_factory.mktemp("node_params")
    override = tmp / "override.yaml"
    override.write_text(f"{NODE}:\n  ros__parameters:\n    selection:\n"
                        "      theta_step_deg: 30.0\n")
    default = Path(get_package_share_directory("pregrasp_planner")) / "config" / "params.yaml"
    log = tmp / f"{NODE}.log"
    # The later file wins: the installed defaults, then the override.
    proc = _start(["--params-file", str(default), "--params-file", str(override)], log)
    yield proc, log
    _stop(proc)


@pytest.fixture(scope="module")
def client(selector) -> Iterator[GraphClient]:
    c = GraphClient("node_params_test_client", domain_id=int(ros_env()["ROS_DOMAIN_ID"]))
    try:
        c.wait_for_server(SelectTransition, "/select_transition", timeout_s=60.0)
    except AssertionError:
        proc, log = selector
        c.close()
        raise AssertionError(f"{NODE} not up (exit code {proc.poll()}):\n{log.read_text()}")
    yield c
    c.close()


def _orientations(client: GraphClient, **goal_fields) -> int:
    status, result = client.call(SelectTransition, "/select_transition", SelectTransition.Goal(
        object_name="kettle", theta_initial_rad=0.0, **goal_fields), timeout_s=SELECTION_S)
    assert result.error_code == 0, result.error_message
    return len(result.candidates)


def _set(client: GraphClient, name: str, value: float) -> tuple[bool, str]:
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    response = client.call_service(SetParameters, f"/{NODE}/set_parameters", request)
    return response.results[0].successful, response.results[0].reason


def test_params_file_then_set_between_goals(client: GraphClient) -> None:
    response = client.call_service(GetParameters, f"/{NODE}/get_parameters",
                                   GetParameters.Request(names=["selection.theta_step_deg",
                                                                "selection.percentile"]))
    assert [v.double_value for v in response.values] == [30.0, 10.0]  # override, default
    assert _orientations(client) == 12  # 360 / 30 from the params file

    ok, reason = _set(client, "selection.percentile", 0.0)
    assert not ok and reason == "selection: percentile must be in (0, 100], got 0.0"
    ok, reason = _set(client, "selection.theta_step_deg", 45.0)
    assert ok, reason
    assert _orientations(client) == 8  # the next goal takes the new value
    assert _orientations(client, theta_step_deg=90.0) == 4  # a goal's own value still wins


def test_a_refused_params_file_exits_with_code_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{NODE}:\n  ros__parameters:\n    selection:\n      percentile: 0.0\n")
    proc = _start(["--params-file", str(bad)], tmp_path / "bad.log")
    try:
        assert proc.wait(timeout=60.0) == 2
    finally:
        _stop(proc)
    assert "selection: percentile must be in (0, 100], got 0.0" in (
        tmp_path / "bad.log").read_text()



def test_the_scene_is_read_only(client: GraphClient) -> None:
    """The scene is loaded once at start-up: a set is refused, not accepted with no effect."""
    request = SetParameters.Request(
        parameters=[Parameter("scene", value="skillet_counter").to_parameter_msg()])
    response = client.call_service(SetParameters, f"/{NODE}/set_parameters", request)
    assert not response.results[0].successful
    assert "read-only" in response.results[0].reason
    value = client.call_service(GetParameters, f"/{NODE}/get_parameters",
                                GetParameters.Request(names=["scene"])).values[0]
    assert value.string_value == SCENE
