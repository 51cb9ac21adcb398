"""Start the whole graph without launch files: one process per node, supervised.

    scripts/start [--scene kettle_counter] [--single-process] [--params-file FILE.yaml]

Waits until every action server is up and says so. A node that dies is reported (with its last
log lines) and restarted, up to MAX_RESTARTS times per node, while the rest keep running: the
fetch it was serving ends with NODE_UNAVAILABLE naming it (the orchestrator sees it leave the
graph), the next fetch finds it back. Ctrl-C stops everything. Node logs: runs/logs/<time>/<node>.log.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from pregrasp_planner.nodes.supervisor import NODES, Graph
from wam_description.scene import SceneError, available_scenes, load_scene

MAX_RESTARTS = 3  # per node: a node that keeps dying is a bug to read about, not to hide
ROOT = Path(os.environ.get("PREGRASP_ROOT", Path(__file__).resolve().parents[2]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="kettle_counter",
                        help=f"one of {', '.join(available_scenes())} or a YAML path")
    parser.add_argument("--single-process", action="store_true",
                        help="run every node in this process (one executor)")
    parser.add_argument("--params-file", type=Path, metavar="FILE.yaml",
                        help="ROS parameters for every node (--ros-args --params-file; each "
                             "node reads its own section), e.g. a copy of "
                             "ros_ws/src/pregrasp_planner/config/params.yaml")
    args = parser.parse_args()
    params_args: list[str] = []
    if args.params_file is not None:
        if not args.params_file.is_file():
            print(f"start: --params-file {args.params_file}: no such file", file=sys.stderr)
            return 2
        params_args = ["--params-file", str(args.params_file.resolve())]
    try:
        load_scene(args.scene)
    except SceneError as err:
        print(f"start: {err}", file=sys.stderr)
        return 2
    if args.single_process:
        from pregrasp_planner.nodes.single_process import run_all
        return run_all(args.scene, params_args)
    log_dir = ROOT / "runs" / "logs" / time.strftime("%Y%m%dT%H%M%S")
    graph = Graph(args.scene, log_dir,
                  extra_args={spec.name: params_args for spec in NODES} if params_args else None)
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
            for name, code in graph.dead():
                print(f"start: node {name} died (exit code {code}); its last log lines:\n"
                      f"{graph.log_tail(name)}", file=sys.stderr, flush=True)
                if graph.restarts.get(name, 0) >= MAX_RESTARTS:
                    print(f"start: {name} was restarted {MAX_RESTARTS} times already; "
                          "stopping the graph", file=sys.stderr)
                    return 1
                k = graph.restart(name)
                print(f"start: restarted {name} ({k} of {MAX_RESTARTS}); the other nodes kept "
                      "running, a fetch it was serving ends with NODE_UNAVAILABLE",
                      file=sys.stderr, flush=True)
            time.sleep(0.2)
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
