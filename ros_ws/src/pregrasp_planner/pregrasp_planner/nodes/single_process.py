"""Every node of the graph in one process and one MultiThreadedExecutor (scripts/start
--single-process): handy for debugging with one log and one debugger."""
from __future__ import annotations

import importlib
import signal
import sys
import threading

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.signals import SignalHandlerOptions

# (module, class) of every node; the same set as supervisor.NODES.
NODE_CLASSES = (
    ("wam_sim.sim_node", "WamSimNode"),
    ("wam_sim.recorder_node", "RecorderNode"),
    ("pregrasp_planner.nodes.transition_selector", "TransitionSelectorNode"),
    ("pregrasp_planner.nodes.rotation_planner", "RotationPlannerNode"),
    ("pregrasp_planner.nodes.reach_planner", "ReachPlannerNode"),
    ("pregrasp_planner.nodes.transport_planner", "TransportPlannerNode"),
    ("pregrasp_planner.nodes.orchestrator", "OrchestratorNode"),
)


def run_all(scene: str) -> int:
    """Spin all nodes until SIGINT/SIGTERM; returns the exit code."""
    rclpy.init(args=["single_process", "--ros-args", "-p", f"scene:={scene}"],
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    nodes = []
    try:
        for module, cls in NODE_CLASSES:
            nodes.append(getattr(importlib.import_module(module), cls)())
    except Exception as err:  # noqa: BLE001 - report which node failed to start
        print(f"start: cannot create {module}.{cls}: {err}", file=sys.stderr)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=8)
    for n in nodes:
        executor.add_node(n)
    print("start: all nodes running in one process; Ctrl-C stops", flush=True)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        for n in nodes:
            if hasattr(n, "stop_recording"):
                n.stop_recording()
        executor.shutdown(timeout_sec=2.0)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return 0
