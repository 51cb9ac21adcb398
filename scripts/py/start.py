"""Start the whole graph without launch files: one process per node, supervised.

    scripts/start [--scene kettle_counter] [--single-process]

Waits until every action server is up and says so; reports a node that dies and shuts the
rest down; Ctrl-C stops everything. Node logs: runs/logs/<time>/<node>.log.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from pregrasp_planner.nodes.supervisor import Graph
from wam_description.scene import SceneError, available_scenes, load_scene

ROOT = Path(os.environ.get("PREGRASP_ROOT", Path(__file__).resolve().parents[2]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="kettle_counter",
                        help=f"one of {', '.join(available_scenes())} or a YAML path")
    parser.add_argument("--single-process", action="store_true",
                        help="run every node in this process (one executor)")
    args = parser.parse_args()
    try:
        load_scene(args.scene)
    except SceneError as err:
        print(f"start: {err}", file=sys.stderr)
        return 2
    if args.single_process:
        from pregrasp_planner.nodes.single_process import run_all
        return run_all(args.scene)
    log_dir = ROOT / "runs" / "logs" / time.strftime("%Y%m%dT%H%M%S")
    graph = Graph(args.scene, log_dir)
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    print(f"start: scene {args.scene}, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, "
          f"logs in {log_dir}", flush=True)
    graph.start()
    try:
        graph.wait_ready(report=lambda line: print(line, flush=True))
        print("start: graph ready; send goals with scripts/fetch OBJECT [DESTINATION]; "
              "Ctrl-C stops", flush=True)
        while not stop["flag"]:
            died = graph.dead()
            if died:
                name, code = died[0]
                print(f"start: node {name} died (exit code {code}); stopping the graph.\n"
                      f"{graph.log_tail(name)}", file=sys.stderr)
                return 1
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nstart: stopping", flush=True)
    except RuntimeError as err:
        print(f"start: {err}", file=sys.stderr)
        return 1
    finally:
        graph.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
