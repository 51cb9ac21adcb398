"""Idle cost of the graph: start every node, let it settle, sample each node's CPU from /proc.

    scripts/idle_cpu [--scene S] [--settle S] [--window S] [--domain-id N]

Starts the graph with `pregrasp_planner.nodes.supervisor.Graph` (one process per node, in a
ROS domain of its own), waits until every node is ready and then `--settle` seconds (10), reads
each process's utime + stime from ``/proc/PID/stat`` at the start and the end of a `--window`
(20 s) with nothing asked of the graph, and prints per node and in total the CPU used as % of
one core, with the load average (the machine's other work inflates every figure). Issue 14's
target: an idle graph under 10 % of one core in total.
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
from pathlib import Path

from pregrasp_planner.nodes.supervisor import Graph

CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) of a process so far, from /proc/PID/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S   # utime, stime


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", default="kettle_counter")
    parser.add_argument("--settle", type=float, default=10.0, help="s after ready (10)")
    parser.add_argument("--window", type=float, default=20.0, help="sampling window, s (20)")
    parser.add_argument("--domain-id", type=int, default=random.randint(150, 230),
                        help="ROS_DOMAIN_ID of the graph (default: a random one of its own)")
    args = parser.parse_args(argv)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    graph = Graph(args.scene, Path(tempfile.mkdtemp(prefix="idle_cpu_")), env=env,
                  extra_args={"recorder": ["-p", f"output_dir:={tempfile.mkdtemp()}"]})
    graph.start()
    try:
        graph.wait_ready(timeout_s=180.0)
        time.sleep(args.settle)
        pids = {name: proc.pid for name, proc in graph.procs.items()}
        before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        t0 = time.monotonic()
        time.sleep(args.window)
        elapsed = time.monotonic() - t0
        after = {name: cpu_seconds(pid) for name, pid in pids.items()}
        load = os.getloadavg()
    finally:
        graph.stop()
    share = {name: 100.0 * (after[name] - before[name]) / elapsed for name in pids}
    for name, pct in sorted(share.items(), key=lambda kv: -kv[1]):
        print(f"{name:20s} {pct:6.1f} % of one core")
    print(f"{'total':20s} {sum(share.values()):6.1f} % of one core over {elapsed:.1f} s; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
