"""The environment scripts/_env.sh makes (every script and the tests run in it): the ament
index finds the ROS wheels' packages as well as the workspace's (issue 16: a real
`ros2 interface show std_srvs/srv/Trigger` said "Unknown package"), and the participant
lease profile is exported (config/fastdds_profile.xml: a lease long enough that a loaded
machine never drops a live node; death is told by liveliness, server_liveliness), and a node of
the default, localhost-only graph receives on 127.0.0.1 alone."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory

from proc_sockets import bound_sockets, socket_inodes


@pytest.mark.parametrize("package", ["std_srvs", "sensor_msgs", "action_msgs", "pregrasp_msgs"])
def test_the_ament_index_finds_wheel_and_workspace_packages(package: str) -> None:
    share = Path(get_package_share_directory(package))
    assert (share / "package.xml").is_file()


def test_the_fastdds_profile_is_exported_and_its_lease_outlasts_late_announcements() -> None:
    from pregrasp_runtime.server_liveliness import LIVELINESS_LEASE_S

    profile = Path(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"])
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    participant = ET.parse(profile).getroot().find("f:participant", ns)
    assert participant is not None and participant.get("is_default_profile") == "true"
    lease = participant.find(".//f:leaseDuration", ns)
    announce = participant.find(".//f:leaseAnnouncement", ns)

    def seconds(element: ET.Element) -> float:
        return (float(element.findtext("f:sec", "0", ns))
                + 1e-9 * float(element.findtext("f:nanosec", "0", ns)))

    # A live node is dropped (and, by Fast DDS, possibly never re-sent) only after ten missed
    # announcements; no longer than Fast DDS's own 20 s default, so a dead node's endpoints go.
    assert seconds(lease) / seconds(announce) >= 10 and seconds(lease) <= 20.0
    # Death is told by the servers' liveliness, well before the lease would drop the node.
    assert seconds(lease) >= 5 * LIVELINESS_LEASE_S


_NODE_HOLDING_ITS_SOCKETS = """
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node("socket_probe")
time.sleep(1.0)  # the participant has opened its transports
print("ready", flush=True)
sys.stdin.readline()  # hold the sockets until the test has read them
node.destroy_node()
rclpy.shutdown()
"""


def test_a_node_of_the_localhost_graph_receives_on_loopback_only() -> None:
    """Every UDP port a node binds by choice (its domain's RTPS ports; not the kernel's
    ephemeral ports of its send-only sockets) is on 127.0.0.1, not on every interface."""
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    run = subprocess.Popen([sys.executable, "-c", _NODE_HOLDING_ITS_SOCKETS],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert run.stdout.readline() == "ready\n"
    udp, inodes = bound_sockets(("udp",)), socket_inodes(run.pid)
    run.communicate("\n", timeout=60)
    assert run.returncode == 0
    low, high = map(int, Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    chosen = [udp[i] for i in inodes & udp.keys() if not low <= udp[i].port <= high]
    assert len(chosen) >= 2, chosen  # at least the participant's unicast discovery and data
    assert {s.address for s in chosen} == {"127.0.0.1"}, chosen


REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG = REPO_ROOT / "ros_ws/src/pregrasp_runtime/config"


def _profile_after_sourcing(**env: str) -> str:
    """FASTRTPS_DEFAULT_PROFILES_FILE after `source scripts/_env.sh` with `env` on top of
    this process's environment ("" removes a variable)."""
    child = {**os.environ, **env}
    child = {k: v for k, v in child.items() if v != ""}
    return subprocess.run(["bash", "-c", 'source scripts/_env.sh && '
                           'printf %s "$FASTRTPS_DEFAULT_PROFILES_FILE"'], cwd=REPO_ROOT,
                          env=child, capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("range_, before, after", [
    ("", "", "fastdds_profile.xml"),                                  # the default: LOCALHOST
    ("LOCALHOST", "", "fastdds_profile.xml"),
    ("SUBNET", "", "fastdds_profile_network.xml"),
    # A shell that sourced _env.sh, then asked for the subnet (and back): ours follows.
    ("SUBNET", "fastdds_profile.xml", "fastdds_profile_network.xml"),
    ("LOCALHOST", "fastdds_profile_network.xml", "fastdds_profile.xml"),
])
def test_our_dds_profile_follows_the_discovery_range(range_: str, before: str,
                                                     after: str) -> None:
    assert _profile_after_sourcing(
        ROS_AUTOMATIC_DISCOVERY_RANGE=range_,
        FASTRTPS_DEFAULT_PROFILES_FILE=str(CONFIG / before) if before else "") \
        == str(CONFIG / after)


def test_a_dds_profile_of_the_users_own_is_kept(tmp_path: Path) -> None:
    mine = str(tmp_path / "mine.xml")
    assert _profile_after_sourcing(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                                   FASTRTPS_DEFAULT_PROFILES_FILE=mine) == mine
