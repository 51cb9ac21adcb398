"""The environment scripts/_env.sh makes (every script and the tests run in it): the ament
index finds the ROS wheels' packages as well as the workspace's (issue 16: a real
`ros2 interface show std_srvs/srv/Trigger` said "Unknown package"), and the participant
lease profile is exported (config/fastdds_profile.xml: a lease long enough that a loaded
machine never drops a live node; death is told by liveliness, server_liveliness)."""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory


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
