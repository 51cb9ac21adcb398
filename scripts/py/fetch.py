"""Send a FetchObject goal to a running graph (scripts/start), show live feedback as a
progress line, print the result. Exit code 0 only on success.

    scripts/fetch kettle counter
    scripts/fetch skillet --direct --plan-only
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from action_msgs.msg import GoalStatus
from pregrasp_msgs.action import FetchObject
from pregrasp_runtime.action_qos import action_service_qos
from pregrasp_runtime.server_liveliness import ServerLiveliness
from rclpy.action import ActionClient
from rclpy.node import Node

SERVER_GONE_S = 0.5  # s with /fetch_object not alive before giving up (server_liveliness)
STATUS = {GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED", GoalStatus.STATUS_ABORTED: "ABORTED",
          GoalStatus.STATUS_CANCELED: "CANCELED"}


def send_fetch(node: Node, goal: FetchObject.Goal, *, timeout_s: float = 900.0,
               server_timeout_s: float = 30.0, out=sys.stderr) -> tuple[int, FetchObject.Result]:
    """Send `goal` to /fetch_object, print feedback to `out`, return (status, result).
    Ctrl-C cancels the goal and waits for it to end."""
    client = ActionClient(node, FetchObject, "/fetch_object", **action_service_qos())
    liveliness = ServerLiveliness(node, "/fetch_object")
    found_by = time.monotonic() + server_timeout_s
    while not (client.server_is_ready() and liveliness.alive):
        if time.monotonic() > found_by:
            raise RuntimeError("no /fetch_object action server: start the graph with "
                               "scripts/start")
        rclpy.spin_once(node, timeout_sec=0.1)

    last_stage = [""]

    def on_feedback(msg) -> None:
        fb = msg.feedback
        if out.isatty():
            bar = "#" * int(30 * fb.progress)
            print(f"\r[{bar:30s}] {100 * fb.progress:5.1f}% {fb.stage:10s} "
                  f"{fb.message[:60]:60s}", end="", file=out, flush=True)
        elif fb.stage != last_stage[0]:  # a log, not a terminal: one line per stage
            print(f"{100 * fb.progress:5.1f}% {fb.stage}: {fb.message}", file=out, flush=True)
        last_stage[0] = fb.stage

    send = client.send_goal_async(goal, feedback_callback=on_feedback)
    rclpy.spin_until_future_complete(node, send, timeout_sec=30.0)
    handle = send.result()
    if handle is None or not handle.accepted:
        raise RuntimeError("the orchestrator rejected the goal (another fetch is running?)")
    done = handle.get_result_async()
    deadline = time.monotonic() + timeout_s
    gone_since: float | None = None
    try:
        while not done.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            # The orchestrator is no longer alive (it died, or the graph was stopped): no
            # result will come, so say so instead of waiting out the timeout.
            if client.server_is_ready() and liveliness.alive:
                gone_since = None
            elif gone_since is None:
                gone_since = time.monotonic()
            elif time.monotonic() - gone_since > SERVER_GONE_S and not done.done():
                print(file=out)
                raise RuntimeError("the orchestrator (/fetch_object) is no longer alive (it "
                                   "died or the graph was stopped) during the fetch, so no "
                                   "result will come: see scripts/start's output and the "
                                   "node logs in runs/logs/")
    except KeyboardInterrupt:
        print("\ncanceling... (Ctrl-C again to leave without waiting)", file=out)
        handle.cancel_goal_async()
        try:
            rclpy.spin_until_future_complete(node, done, timeout_sec=10.0)
        except KeyboardInterrupt:
            raise RuntimeError("interrupted; the cancel request was sent") from None
    print(file=out)
    if not done.done():
        handle.cancel_goal_async()
        raise RuntimeError(f"no result within {timeout_s:.0f} s; the goal was canceled")
    response = done.result()
    return response.status, response.result


def format_result(status: int, r: FetchObject.Result) -> str:
    lines = [f"status: {STATUS.get(status, status)}  success: {r.success}"]
    if not r.success:
        lines.append(f"error {r.error_code} in stage '{r.failed_stage}': {r.error_message}")
    lines.append(f"theta_i = {math.degrees(r.theta_initial_rad):.1f} deg, "
                 f"theta_t = {math.degrees(r.theta_target_rad):.1f} deg, rotation used: "
                 f"{r.rotation_used}, fell back to direct grasp: {r.rotation_fell_back}")
    if r.reach_widened:
        lines.append("the reach to the planned grasps failed; it was retried to the whole grasp "
                     "region")
    if r.transport_refusal:
        lines.append(f"the transport refused the first grasp reached ({r.transport_refusal}); "
                     "the reach was re-planned without it")
    for t in r.timings:
        lines.append(f"  {t.stage:10s} planning {t.planning_time_s:6.2f} s   "
                     f"execution {t.execution_time_s:6.2f} s")
    if r.success:
        lines.append(f"transport path cost: {r.transport_path_cost:.4f} rad/N")
    lines.append(f"recording: {r.mcap_path or '(none)'} ({r.recording_status or 'unknown'})")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("object", help="object in the graph's scene, e.g. kettle")
    parser.add_argument("destination", nargs="?", default="",
                        help="destination in the scene (default: the scene's)")
    parser.add_argument("--direct", action="store_true",
                        help="the paper's baseline: no pre-grasp rotation")
    parser.add_argument("--plan-only", action="store_true", help="plan but do not move")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planning-timeout", type=float, default=0.0,
                        help="s per planning stage (0 = default 60)")
    args = parser.parse_args()
    goal = FetchObject.Goal(object_name=args.object, destination=args.destination,
                            method="direct" if args.direct else "pregrasp",
                            plan_only=args.plan_only, seed=args.seed,
                            planning_timeout_s=args.planning_timeout)
    rclpy.init()
    node = Node("fetch_client")
    try:
        status, result = send_fetch(node, goal)
    except RuntimeError as err:
        print(f"fetch: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before the goal was accepted: nothing to cancel
        print("\nfetch: interrupted", file=sys.stderr)
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(format_result(status, result))
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
