"""The one process loop of every node of the graph: spin, signals, shutdown, exit codes.

It is a ROS package of its own because both `pregrasp_planner`'s nodes and `wam_sim` run in it
and neither may depend on the other (`wam_description`, which both depend on, is ROS-free).

`run_nodes` initializes rclpy with its own SIGINT/SIGTERM handlers instead of rclpy's (rclpy's
would invalidate the context at once, before a running goal could be ended, leaving its client
without a result), creates the nodes, spins them on one MultiThreadedExecutor in a background
thread until a signal arrives (or the executor stops), then calls every node's
`prepare_shutdown()` (if it has one: the simulator ends its running goal, the recorder
finalizes its file) while the graph still works, and only then shuts the executor down.

Exit codes: `EXIT_OK` (0) on a clean stop, `EXIT_BAD_CONFIG` (2) when a node's constructor
raises a configuration error (a bad parameter or scene) or rclpy rejects the arguments.
"""
from __future__ import annotations

import signal
import sys
import threading
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

__all__ = ["EXIT_BAD_CONFIG", "EXIT_OK", "RESULT_TIMEOUT_S", "ConfigError", "READY_LINE",
           "SCENE_DESCRIPTION", "declare_start_up_parameter", "print_error", "run_nodes"]

EXIT_OK = 0
EXIT_BAD_CONFIG = 2
#: How long [s] an action server keeps a finished goal (its request and result, trajectories
#: included) for late result requests. rclpy's default is 900 s, i.e. ~75 goals' results during
#: a busy soak; every client of this graph asks for each result at once.
RESULT_TIMEOUT_S = 60
EXECUTOR_SHUTDOWN_S = 2.0   # how long the executor may take to stop at the end
SIGNAL_POLL_S = 0.1         # a timed wait lets the signal handler run promptly
#: The `scene` parameter every scene-loading node declares.
SCENE_DESCRIPTION = "the scene: a name from wam_description's scenes, or a scene .yaml path"


class ConfigError(Exception):
    """A node parameter (or the scene it names) is invalid; the node process exits with
    `EXIT_BAD_CONFIG` and this message."""


def declare_start_up_parameter(node: Node, name: str, default: Any, description: str, *,
                               dynamic_typing: bool = False) -> Any:
    """Declare and return a parameter the node reads once, when it starts (the scene, the
    simulator's rate): read-only, so `ros2 param set` is refused with "read-only" instead of
    succeeding with no effect. Set it with ``--ros-args -p`` or a params file."""
    descriptor = ParameterDescriptor(description=f"{description} (read at start-up)",
                                     read_only=True, dynamic_typing=dynamic_typing)
    return node.declare_parameter(name, default, descriptor).value


def print_error(prefix: str) -> Callable[[BaseException], None]:
    """A reporter for `run_nodes` that prints ``<prefix><error>`` to stderr."""
    def report(err: BaseException) -> None:
        print(f"{prefix}{err}", file=sys.stderr, flush=True)
    return report


#: What every process prints (stdout) once its nodes are built and spinning, unless the caller
#: gives its own `ready_message`. The supervisor's readiness check reads it in the node's own
#: log: a service in the DDS graph can be a previous graph's, whose participants linger in
#: discovery after they stopped (a test's graph started on the same domain once found the
#: last one's /plan_rotation and sent its first goal 5 s before its own was warmed up).
READY_LINE = "node_runtime: nodes spinning"


def run_nodes(factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None, *,
              report_bad_config: Callable[[BaseException], None],
              report_bad_args: Callable[[BaseException], None] | None = None,
              config_errors: tuple[type[BaseException], ...] = (ConfigError,),
              num_threads: int = 4, ready_message: str | None = None) -> int:
    """Create the nodes and spin them until SIGINT/SIGTERM; returns the process exit code.

    `report_bad_config` tells the user about a `config_errors` exception from a constructor
    (the nodes created so far are destroyed); `report_bad_args` about arguments rclpy cannot
    parse (None: let rclpy's exception propagate). `ready_message` (default `READY_LINE`) is
    printed once all nodes spin."""
    try:
        rclpy.init(args=list(args) if args is not None else None,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # rcl's argument parser raises its own error types
        if report_bad_args is None:
            raise
        report_bad_args(err)
        return EXIT_BAD_CONFIG
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    nodes: list[Node] = []
    try:
        for factory in factories:
            nodes.append(factory())
        _spin_until_stopped(nodes, stop, num_threads, ready_message)
    except config_errors as err:
        report_bad_config(err)
        return EXIT_BAD_CONFIG
    except KeyboardInterrupt:   # a signal before our handlers were installed
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return EXIT_OK


def _spin_until_stopped(nodes: Sequence[Node], stop: threading.Event, num_threads: int,
                        ready_message: str | None) -> None:
    executor = MultiThreadedExecutor(num_threads=num_threads)
    for node in nodes:
        executor.add_node(node)
    spinner = threading.Thread(target=_spin, args=(executor,), name="node_runtime_spin",
                               daemon=True)
    spinner.start()
    print(ready_message or READY_LINE, flush=True)
    try:
        while not stop.wait(SIGNAL_POLL_S):
            if not spinner.is_alive():
                break
        for node in nodes:
            prepare = getattr(node, "prepare_shutdown", None)
            if prepare is not None:
                prepare()
    finally:
        executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_S)
        # rclpy 7.1's shutdown does not wait for running callbacks (it checks the flag it has
        # just set); join its worker pool so none of them outlives the nodes.
        pool = getattr(executor, "_executor", None)
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        spinner.join(timeout=1.0)


def _spin(executor: MultiThreadedExecutor) -> None:
    try:
        executor.spin()
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
