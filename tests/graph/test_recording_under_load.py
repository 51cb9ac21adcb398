"""A fetch on a loaded machine still ends with a complete, finalized recording (issue 13,
item 6): two busy processes beside the graph on this 2-core machine, one executed kettle
fetch, and the file must hold everything the run published, through the final result.

The recorder's CPU during the fetch and its receive lag (log time minus publish time of each
/joint_states message) are printed for the note, not asserted: the machine is shared."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from action_msgs.msg import GoalStatus
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from pregrasp_msgs.action import FetchObject

from graph_utils import start_graph
from pregrasp_planner.nodes.client import GraphClient
from pregrasp_referee.recorded_contact import (HELD_CLEARANCE_M, finger_sweep_contacts,
                                               hand_in_free_object, held_clearance)
from pregrasp_referee.recorded_fetch import check_recorded_fetch

pytestmark = pytest.mark.graph
BUSY_PROCESSES = 2
CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    """User + system CPU time [s] of process `pid` (its threads included)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S


@pytest.mark.slow
def test_a_fetch_beside_two_busy_processes_is_recorded_whole(tmp_path: Path) -> None:
    graph = start_graph("kettle_counter", tmp_path)
    client = GraphClient()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(BUSY_PROCESSES)]
    try:
        recorder_pid = graph.procs["recorder"].pid
        idle_cpu0, idle_t0 = _cpu_s(recorder_pid), time.monotonic()
        time.sleep(5.0)
        idle_pct = 100 * (_cpu_s(recorder_pid) - idle_cpu0) / (time.monotonic() - idle_t0)
        client.wait_for_server(FetchObject, "/fetch_object", 30.0)
        cpu0, t0 = _cpu_s(recorder_pid), time.monotonic()
        status, result = client.call(FetchObject, "/fetch_object",
                                     FetchObject.Goal(object_name="kettle", seed=3), 600.0)
        fetch_pct = 100 * (_cpu_s(recorder_pid) - cpu0) / (time.monotonic() - t0)
        load = os.getloadavg()
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
        client.close()
        graph.stop()
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.recording_status == "complete", result.recording_status
    with open(result.mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()   # a finalized file has its summary
    assert summary is not None and summary.statistics is not None
    runs = [m.ros_msg for m in read_ros2_messages(result.mcap_path,
                                                  topics=["/fetch_object/runs"])]
    assert [r.event for r in runs] == ["goal", "result"]
    assert runs[1].success and runs[1].transport_path_cost == result.transport_path_cost
    stages = [m for m in read_ros2_messages(result.mcap_path,
                                            topics=["/fetch_object/stage_results"])]
    assert [m.ros_msg.stage for m in stages][-2:] == ["release", "fetch"]
    # The arm's states run to the end of the release: the transport's last point was
    # reached, and recorded (issue 13 item 6: a file once ended 0.05 rad short of it).
    transport = next(m.ros_msg for m in stages if m.ros_msg.stage == "transport")
    joints = list(read_ros2_messages(result.mcap_path, topics=["/joint_states"]))
    last = joints[-1].ros_msg
    end = transport.trajectory.points[-1].positions
    arm = list(transport.trajectory.joint_names)
    by_name = dict(zip(last.name, last.position))
    assert max(abs(by_name[n] - q) for n, q in zip(arm, end)) < 1e-6
    # The referee that reads the file alone: limits, finger speeds, rotation end, records.
    assert check_recorded_fetch(Path(result.mcap_path)) == []
    # Item 1: no hand link inside the free kettle while the fingers are still.
    assert [str(f) for f in hand_in_free_object(Path(result.mcap_path))] == []
    # Item 4: the carried kettle keeps 5 mm from the world after the lift.
    held = held_clearance(Path(result.mcap_path))
    assert held.violations == () and HELD_CLEARANCE_M <= held.min_clearance_m < 1.0, held
    print(f"held kettle: min clearance {1000 * held.min_clearance_m:.2f} mm ({held.closest})")
    # Item 2's world half: no finger sweeps into the furniture or the free kettle.
    assert [str(f) for f in finger_sweep_contacts(Path(result.mcap_path))] == []
    lags_s = sorted((m.log_time_ns - m.publish_time_ns) / 1e9 for m in joints)
    print(f"recorder: {idle_pct:.1f} % of a core idle (before the fetch), {fetch_pct:.1f} % "
          f"during the fetch; /joint_states receive lag median {lags_s[len(lags_s) // 2]:.4f} s, "
          f"max {lags_s[-1]:.4f} s over {len(lags_s)} messages; load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} with {BUSY_PROCESSES} busy processes")
