"""Launch-free start of the whole graph: one process per node (or all in one), supervised.

`Graph.start()` spawns every node as `python -m MODULE --ros-args -p scene:=S`, each in its own
process group with its output in `<log_dir>/<node>.log`; `wait_ready()` waits until every
node has printed `READY_LINE` to its log and its action server is discovered; `dead()` reports
a node that died and `restart()` starts it again while the rest keep running; `stop()` sends
SIGINT, waits, then kills what is left. Used by scripts/start, scripts/demo and the graph
tests.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from pregrasp_runtime.child_process import terminate_with_parent
from pregrasp_runtime.node_runtime import READY_LINE


@dataclass(frozen=True)
class NodeSpec:
    name: str
    module: str             # run as `python -m module` (one process per node)
    node_class: str         # the Node subclass in `module` (all nodes in one process)
    ready_service: str      # a service the node provides once it is up (readiness check)


NODES: tuple[NodeSpec, ...] = (
    NodeSpec("wam_sim", "wam_sim.sim_node", "WamSimNode",
             "/wam/execute_trajectory/_action/send_goal"),
    NodeSpec("recorder", "wam_sim.recorder_node", "RecorderNode", "/recorder/start"),
    NodeSpec("transition_selector", "pregrasp_planner.nodes.transition_selector",
             "TransitionSelectorNode", "/select_transition/_action/send_goal"),
    NodeSpec("rotation_planner", "pregrasp_planner.nodes.rotation_planner",
             "RotationPlannerNode", "/plan_rotation/_action/send_goal"),
    NodeSpec("reach_planner", "pregrasp_planner.nodes.reach_planner", "ReachPlannerNode",
             "/plan_reach/_action/send_goal"),
    NodeSpec("transport_planner", "pregrasp_planner.nodes.transport_planner",
             "TransportPlannerNode", "/plan_transport/_action/send_goal"),
    NodeSpec("orchestrator", "pregrasp_planner.nodes.orchestrator", "OrchestratorNode",
             "/fetch_object/_action/send_goal"),
)


class Graph:
    """The node processes of one graph."""

    def __init__(self, scene: str, log_dir: Path, *, nodes: Sequence[NodeSpec] = NODES,
                 env: dict[str, str] | None = None, extra_args: dict[str, list[str]] | None = None
                 ) -> None:
        self.scene = scene
        self.log_dir = Path(log_dir)
        self.nodes = tuple(nodes)
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("PYTHONUNBUFFERED", "1")
        self.extra_args = extra_args or {}
        self.procs: dict[str, subprocess.Popen] = {}
        self.log_paths: dict[str, Path] = {}   # node -> its current log file
        self.restarts: dict[str, int] = {}     # node -> times restarted

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for spec in self.nodes:
            self._spawn(spec, self.log_dir / f"{spec.name}.log")

    def _spawn(self, spec: NodeSpec, log_path: Path) -> None:
        # The recorder is scene-independent; every other node loads the scene.
        scene_args = [] if spec.name == "recorder" else ["-p", f"scene:={self.scene}"]
        args = [sys.executable, "-m", spec.module, "--ros-args", *scene_args,
                *self.extra_args.get(spec.name, [])]
        with open(log_path, "wb") as log:
            self.procs[spec.name] = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                                     env=self.env, start_new_session=True,
                                                     preexec_fn=terminate_with_parent)
        self.log_paths[spec.name] = log_path

    def dead(self) -> list[tuple[str, int]]:
        """(node, exit code) of every node process that has exited."""
        return [(n, p.returncode) for n, p in self.procs.items() if p.poll() is not None]

    def restart(self, name: str) -> int:
        """Start the exited node `name` again, its output in ``<name>.restart<k>.log``; returns
        k, its restart count. The other nodes keep running: a goal the dead node was serving
        is answered NODE_UNAVAILABLE by its caller (see nodes/async_calls), not lost."""
        spec = next(s for s in self.nodes if s.name == name)
        if self.procs[name].poll() is None:
            raise RuntimeError(f"node {name} is still running")
        self.restarts[name] = self.restarts.get(name, 0) + 1
        self._spawn(spec, self.log_dir / f"{name}.restart{self.restarts[name]}.log")
        return self.restarts[name]

    def log_tail(self, name: str, lines: int = 15) -> str:
        path = self.log_paths.get(name, self.log_dir / f"{name}.log")
        text = path.read_text(errors="replace") if path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])

    def said_ready(self, name: str) -> bool:
        """Whether node `name`'s current process has printed `READY_LINE` (its nodes built,
        warm-ups done, spinning) to its log."""
        path = self.log_paths.get(name)
        return path is not None and path.exists() and \
            READY_LINE in path.read_text(errors="replace")

    def wait_ready(self, timeout_s: float = 60.0, report=None) -> None:
        """Wait until every node has said it is ready (`said_ready`) and its readiness service
        is discovered; raise RuntimeError naming the missing ones (or a node that died, with
        its log tail)."""
        import rclpy
        from rclpy.node import Node

        # A context of its own, in the graph's domain (which may differ from this process's).
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(self.env.get("ROS_DOMAIN_ID", "0")))
        probe = Node("graph_probe", context=context)
        try:
            wanted = {s.ready_service: s.name for s in self.nodes}
            deadline = time.monotonic() + timeout_s
            seen: set[str] = set()
            while True:
                died = self.dead()
                if died:
                    name, code = died[0]
                    raise RuntimeError(f"node {name} exited with code {code} during start-up:\n"
                                       f"{self.log_tail(name)}")
                names = {n for n, _ in probe.get_service_names_and_types()}
                for service, node in wanted.items():
                    if service in names and service not in seen and self.said_ready(node):
                        seen.add(service)
                        if report:
                            report(f"  {node:20s} ready ({service.split('/_action')[0]})")
                if seen == set(wanted):
                    return
                if time.monotonic() > deadline:
                    missing = sorted(set(wanted) - seen)
                    raise RuntimeError(f"timed out after {timeout_s:.0f} s waiting for {missing}")
                time.sleep(0.2)
        finally:
            probe.destroy_node()
            rclpy.try_shutdown(context=context)

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGINT every node, wait up to grace_s, then SIGKILL what is left."""
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for p in self.procs.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(timeout=grace_s)
