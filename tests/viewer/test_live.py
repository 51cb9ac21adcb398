"""`scripts/view` live: the LiveView node draws what the graph publishes. The graph here is
the synthetic recording republished by the project's replay (ros2cli_lite.replay, a
separate process, with the recording's timing and QoS) in this test's private ROS domain."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import synthetic_recording as sr
from pregrasp_viewer.fetch_view import FetchView

WAIT_S = 30.0   # for the replay to start and play its 2 s


def test_the_live_view_follows_a_fetch_on_the_graph(synthetic_mcap: Path) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from pregrasp_viewer.live import LiveView

    view = FetchView(port=0, title="live test")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = LiveView(view, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    replay = subprocess.Popen(
        [sys.executable, "-m", "ros2cli_lite.replay", str(synthetic_mcap),
         "--wait-for-subscribers", "10"],
        env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and replay.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):        # what the replay sent last
            executor.spin_once(timeout_sec=0.05)
        out = replay.stdout.read() if replay.stdout else ""
        assert replay.returncode == 0, out[-2000:]
        assert view.robot is not None, "no /robot_description reached the view"
        q = view.robot.configuration(view._joints)                 # noqa: SLF001 (test)
        arm = [view.robot.joint_names.index(n) for n in sr.ARM]
        np.testing.assert_allclose(q[arm], sr.Q_B, atol=1e-9)     # the last joint state
        names = sorted(h.name for h in view._path_nodes)          # noqa: SLF001 (test)
        assert "/paths/1_rotation" in names and "/paths/2_transport" in names
        assert view.markers is not None and any(
            m.ns.startswith("object/kettle/") for m in view.markers.markers)
        assert "success" in view.status_md.content
        deadline = time.monotonic() + WAIT_S     # the s(theta) plot, computed in a thread
        while view.plot_image is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert view.plot_image is not None, view.plot_md.content
        assert "the recorded θt" in view.plot_md.content
    finally:
        if replay.poll() is None:
            replay.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        view.stop()
