"""Every node of the graph in one process and one MultiThreadedExecutor (scripts/start
--single-process): handy for debugging with one log and one debugger."""
from __future__ import annotations

import importlib
from typing import Callable, Sequence

from pregrasp_runtime.node_runtime import ConfigError, print_error, run_nodes
from rclpy.node import Node

from pregrasp_planner.nodes.supervisor import NODES


def run_all(scene: str, ros_args: Sequence[str] = ()) -> int:
    """Spin all nodes until SIGINT/SIGTERM; returns the exit code (2 if a node cannot be
    created, whatever the reason). `ros_args` (e.g. ``--params-file F``) go to every node."""
    return run_nodes([_factory(spec.module, spec.node_class) for spec in NODES],
                     ["single_process", "--ros-args", "-p", f"scene:={scene}", *ros_args],
                     report_bad_config=print_error("start: "), num_threads=8,
                     ready_message="start: all nodes running in one process; Ctrl-C stops")


def _factory(module: str, cls: str) -> Callable[[], Node]:
    def create() -> Node:
        try:
            return getattr(importlib.import_module(module), cls)()
        except Exception as err:  # noqa: BLE001 - report which node failed to start
            raise ConfigError(f"cannot create {module}.{cls}: {err}") from None
    return create
