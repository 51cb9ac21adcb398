"""Soak test (not part of scripts/test): N consecutive fetches with random valid goals and
random cancels against one graph; checks that every goal ends in a terminal state and that
no node's memory (RSS) or thread count grows beyond a bound.

    scripts/soak [--fetches 100] [--scene kettle_counter] [--cancel-probability 0.3]
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import time
from pathlib import Path

from action_msgs.msg import GoalStatus
from pregrasp_msgs.action import FetchObject
from std_srvs.srv import Trigger

from pregrasp_planner.nodes.client import GraphClient
from pregrasp_planner.nodes.supervisor import Graph
from wam_description.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
TERMINAL = {GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED, GoalStatus.STATUS_CANCELED}


def _usage(pid: int) -> tuple[float, int]:
    """(RSS in MiB, thread count) of a process, from /proc."""
    fields = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text()
                  .splitlines() if ":" in line)
    return int(fields["VmRSS"].split()[0]) / 1024.0, int(fields["Threads"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fetches", type=int, default=100)
    parser.add_argument("--scene", default="kettle_counter")
    parser.add_argument("--cancel-probability", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rss-growth-mib", type=float, default=150.0,
                        help="allowed RSS growth per node after the warm-up fetches")
    parser.add_argument("--thread-growth", type=int, default=8)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    graph = Graph(args.scene, ROOT / "runs" / "logs" / time.strftime("soak_%Y%m%dT%H%M%S"))
    graph.start()
    client = GraphClient("soak_client")
    failures: list[str] = []
    try:
        graph.wait_ready()
        object_name = load_scene(args.scene).default_task.object
        baseline: dict[str, tuple[float, int]] = {}
        for i in range(args.fetches):
            client.call_service(Trigger, "/wam_sim/reset", Trigger.Request())
            goal = FetchObject.Goal(object_name=object_name,
                                    method=rng.choice(["pregrasp", "direct"]),
                                    plan_only=rng.random() < 0.5, seed=rng.randrange(1000))
            handle = client.send_goal(FetchObject, "/fetch_object", goal)
            if not handle.accepted:
                failures.append(f"fetch {i}: rejected")
                continue
            if rng.random() < args.cancel_probability:
                time.sleep(rng.uniform(0.0, 5.0))
                client.cancel(handle)
            status, result = client.result(handle, 600.0)
            if status not in TERMINAL:
                failures.append(f"fetch {i}: ended in non-terminal status {status}")
            usage = {n: _usage(p.pid) for n, p in graph.procs.items() if p.poll() is None}
            if len(usage) != len(graph.procs):
                failures.append(f"fetch {i}: a node died: {graph.dead()}")
                break
            if i == min(4, args.fetches - 1):
                baseline = usage
            print(f"fetch {i + 1:3d}/{args.fetches}: status {status} {result.error_code:3d} "
                  f"{result.failed_stage or 'ok':10s} max RSS "
                  f"{max(r for r, _ in usage.values()):6.1f} MiB", flush=True)
        for name, (rss, threads) in usage.items():
            rss0, threads0 = baseline.get(name, (rss, threads))
            print(f"soak: {name:20s} RSS {rss0:6.1f} -> {rss:6.1f} MiB after fetch "
                  f"{min(5, args.fetches)}, threads {threads0} -> {threads}")
            if rss - rss0 > args.rss_growth_mib or threads - threads0 > args.thread_growth:
                failures.append(f"{name}: RSS {rss0:.0f} -> {rss:.0f} MiB, threads "
                                f"{threads0} -> {threads}")
    finally:
        client.close()
        graph.stop()
    for f in failures:
        print(f"soak: FAIL {f}", file=sys.stderr)
    print("soak: " + ("ok" if not failures else f"{len(failures)} failures"))
    return 0 if not failures else 1


if __name__ == "__main__":
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 90 + 10))
    sys.exit(main())
