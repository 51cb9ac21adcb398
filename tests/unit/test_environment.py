"""The environment scripts/_env.sh makes (every script and the tests run in it): the ament
index finds the ROS wheels' packages as well as the workspace's (issue 16: a real
`ros2 interface show std_srvs/srv/Trigger` said "Unknown package"), and a dead node leaves
the DDS graph quickly (issue 14: the participant lease profile is exported)."""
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


def test_the_fastdds_profile_is_exported_and_sets_a_short_lease() -> None:
    profile = Path(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"])
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    participant = ET.parse(profile).getroot().find("f:participant", ns)
    assert participant is not None and participant.get("is_default_profile") == "true"
    lease = participant.find(".//f:leaseDuration", ns)
    announce = participant.find(".//f:leaseAnnouncement", ns)

    def seconds(element: ET.Element) -> float:
        return (float(element.findtext("f:sec", "0", ns))
                + 1e-9 * float(element.findtext("f:nanosec", "0", ns)))

    assert seconds(lease) <= 1.5 and seconds(lease) / seconds(announce) >= 4
