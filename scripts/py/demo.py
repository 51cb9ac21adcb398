"""The main job: start the graph on the default scene, fetch the kettle to the counter with
pre-grasp rotation, print the result and the MCAP recording, shut down."""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import rclpy
from pregrasp_msgs.action import FetchObject
from rclpy.node import Node

from fetch import format_result, send_fetch
from pregrasp_planner.nodes.supervisor import Graph

ROOT = Path(os.environ.get("PREGRASP_ROOT", Path(__file__).resolve().parents[2]))


def main() -> int:
    # A private domain unless the user chose one, so the demo never meets another graph.
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 90 + 10))
    log_dir = ROOT / "runs" / "logs" / time.strftime("demo_%Y%m%dT%H%M%S")
    graph = Graph("kettle_counter", log_dir)
    print(f"demo: starting the graph (logs in {log_dir})", flush=True)
    graph.start()
    rclpy.init()
    node = Node("demo_client")
    try:
        graph.wait_ready(report=lambda line: print(line, flush=True))
        print("demo: fetching the kettle to the counter with pre-grasp rotation", flush=True)
        status, result = send_fetch(node, FetchObject.Goal(object_name="kettle",
                                                           destination="counter",
                                                           method="pregrasp"))
    except RuntimeError as err:
        print(f"demo: {err}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        graph.stop()
    print(format_result(status, result))
    if result.mcap_path:
        print(f"demo: recording written to {result.mcap_path}")
        print(f"      inspect: scripts/bin/ros2 bag info {result.mcap_path}")
        print(f"      replay:  scripts/replay {result.mcap_path}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
