"""``ros2 action list | send_goal`` with ros2cli (Jazzy) syntax and output.

send_goal prints exactly ros2cli's lines::

    Waiting for an action server to become available...
    Sending goal:
         <goal YAML>
    Goal accepted with ID: <32 hex digits>

    Feedback:                      (with --feedback, per feedback message)
        <feedback YAML>
    Result:
        <result YAML>
    Goal finished with status: SUCCEEDED | ABORTED | CANCELED

Feedback the server sends before its accept response has been processed is printed after the
"Goal accepted" line (ros2cli can print such a block above it). On Ctrl-C while the goal is
active it prints ``Canceling goal...``, cancels it, waits for the server's answer, prints
``Goal canceled.`` and exits like ros2cli on an interrupt (status 2).
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

import yaml
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient, get_action_names_and_types

from ros2cli_lite.cli_node import CliNode, add_spin_time_argument
from ros2cli_lite.msg_types import InterfaceTypeError, get_action
from ros2cli_lite.msg_yaml import message_to_yaml, set_message_fields

__all__ = ["add_action_verbs", "goal_status_to_string"]

CANCEL_TIMEOUT_S = 10.0  # a server that never answers a cancel must not hang the shell
_STATUS_NAMES = {
    GoalStatus.STATUS_ACCEPTED: "ACCEPTED",
    GoalStatus.STATUS_EXECUTING: "EXECUTING",
    GoalStatus.STATUS_CANCELING: "CANCELING",
    GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED",
    GoalStatus.STATUS_CANCELED: "CANCELED",
    GoalStatus.STATUS_ABORTED: "ABORTED",
}


def goal_status_to_string(status: int) -> str:
    """``SUCCEEDED`` etc. for an action_msgs/GoalStatus value; ``UNKNOWN`` otherwise."""
    return _STATUS_NAMES.get(status, "UNKNOWN")


def _print(text: str) -> None:
    print(text, flush=True)


def _list(args: argparse.Namespace) -> str | None:
    with CliNode() as cli:
        cli.spin_for(args.spin_time)
        names_and_types = get_action_names_and_types(cli.node)
    if args.count_actions:
        _print(str(len(names_and_types)))
        return None
    for name, types in names_and_types:
        _print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return None


class _FeedbackPrinter:
    """Prints feedback as ros2cli does, but never before the "Goal accepted" line.

    The server may publish feedback before its accept response is processed here (ros2cli
    then prints a Feedback block above "Goal accepted"); such early feedback is held back.
    """

    def __init__(self) -> None:
        self._held: list[Any] | None = []

    def __call__(self, feedback: Any) -> None:
        if self._held is not None:
            self._held.append(feedback)
        else:
            _print(f"Feedback:\n    {message_to_yaml(feedback.feedback)}")

    def release(self) -> None:
        held, self._held = self._held or [], None
        for feedback in held:
            self(feedback)


def _send_goal(args: argparse.Namespace) -> str | None:
    try:
        action_class = get_action(args.action_type)
    except InterfaceTypeError:
        raise RuntimeError("The passed action type is invalid") from None
    text = sys.stdin.read() if args.stdin else args.goal
    try:
        values = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        return f"Failed to parse the goal as YAML: {exc}"
    goal = action_class.Goal()
    try:
        set_message_fields(goal, values)
    except Exception as exc:  # noqa: BLE001 - ros2cli reports any failure the same way
        return f"Failed to populate message fields: {exc!r}"

    suffix = f"send_goal_{args.action_type.replace('/', '_')}"
    with CliNode(suffix) as cli:
        client = ActionClient(cli.node, action_class, args.action_name)
        goal_handle = None
        try:
            _print("Waiting for an action server to become available...")
            cli.spin_until(client.server_is_ready, None)
            _print(f"Sending goal:\n     {message_to_yaml(goal)}")
            printer = _FeedbackPrinter()
            goal_future = client.send_goal_async(
                goal, feedback_callback=printer if args.feedback else None)
            cli.spin_until(goal_future.done, None)
            goal_handle = goal_future.result()
            if goal_handle is None:
                raise RuntimeError(f"Exception while sending goal: {goal_future.exception()!r}")
            if not goal_handle.accepted:
                _print("Goal was rejected.")
                goal_handle = None
                return None
            _print(f"Goal accepted with ID: {bytes(goal_handle.goal_id.uuid).hex()}\n")
            printer.release()
            result_future = goal_handle.get_result_async()
            cli.spin_until(result_future.done, None)
            result = result_future.result()
            if result is None:
                raise RuntimeError(
                    f"Exception while getting result: {result_future.exception()!r}")
            goal_handle = None  # finished: nothing to cancel any more
            _print(f"Result:\n    {message_to_yaml(result.result)}")
            _print(f"Goal finished with status: {goal_status_to_string(result.status)}")
            return None
        finally:
            # Reached with an active goal only on Ctrl-C or an error: cancel it, as ros2cli.
            if goal_handle is not None and goal_handle.status in (
                    GoalStatus.STATUS_UNKNOWN, GoalStatus.STATUS_ACCEPTED,
                    GoalStatus.STATUS_EXECUTING):
                _cancel(cli, goal_handle)
            client.destroy()


def _cancel(cli: CliNode, goal_handle: Any) -> None:
    _print("Canceling goal...")
    future = goal_handle.cancel_goal_async()
    if not cli.spin_until(future.done, CANCEL_TIMEOUT_S):
        raise RuntimeError(f"No answer to the cancel request within {CANCEL_TIMEOUT_S:g} s")
    response = future.result()
    if response is None:
        raise RuntimeError(f"Exception while canceling goal: {future.exception()!r}")
    if len(response.goals_canceling) == 0:
        raise RuntimeError("Failed to cancel goal")
    if len(response.goals_canceling) > 1:
        raise RuntimeError("More than one goal canceled")
    if response.goals_canceling[0].goal_id != goal_handle.goal_id:
        raise RuntimeError("Canceled goal with incorrect goal ID")
    _print("Goal canceled.")


def add_action_verbs(subparsers: Any) -> None:
    """Add the ``action`` command and its verbs to the top-level subparsers."""
    action = subparsers.add_parser("action", help="Various action related sub-commands")
    verbs = action.add_subparsers(title="Commands", metavar="<verb>", dest="verb")
    action.set_defaults(_help=action.print_help)

    p = verbs.add_parser("list", help="Output a list of action names")
    p.add_argument("-t", "--show-types", action="store_true",
                   help="Additionally show the action type")
    p.add_argument("-c", "--count-actions", action="store_true",
                   help="Only display the number of actions discovered")
    add_spin_time_argument(p)
    p.set_defaults(_main=_list)

    p = verbs.add_parser("send_goal", help="Send an action goal")
    p.add_argument("action_name", help="Name of the ROS action (e.g. '/fibonacci')")
    p.add_argument("action_type",
                   help="Type of the ROS action (e.g. 'example_interfaces/action/Fibonacci')")
    group = p.add_mutually_exclusive_group()
    group.add_argument("goal", nargs="?", default="{}",
                       help="Goal request values in YAML format (e.g. '{order: 10}')")
    group.add_argument("--stdin", action="store_true", help="Read goal from standard input")
    p.add_argument("-f", "--feedback", action="store_true",
                   help="Echo feedback messages for the goal")
    p.set_defaults(_main=_send_goal)
