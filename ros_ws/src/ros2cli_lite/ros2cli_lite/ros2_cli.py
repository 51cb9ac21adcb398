"""``ros2``: the ros2cli commands this project needs, for machines without ros2cli.

    python -m ros2cli_lite.ros2_cli <command> <verb> [options]     (scripts/bin/ros2)

    ros2 topic list [-t] [-a] [-c] [-v] [--spin-time S]
    ros2 topic echo TOPIC [TYPE] [--once] [--field F] [--qos-reliability R]
                    [--qos-durability D] [--no-arr] [--no-str] [--truncate-length N] [--timeout S]
    ros2 topic hz TOPIC [--window N]
    ros2 topic info TOPIC [-v]
    ros2 action list [-t] [-c]
    ros2 action send_goal ACTION TYPE 'GOAL_YAML' [--feedback]
    ros2 bag info BAG.mcap [-v] [--topic-name] [--sort name|type|count]
    ros2 bag play BAG.mcap [--rate R] [--loop] [--topics T ...]
    ros2 bag recover BAG.mcap [-o OUT.mcap]     (this project's: repair a killed recording)

Exit status as ros2cli's: 0 on success; 1 with the message on stderr when a verb fails
(RuntimeError, or a returned message); 2 for usage errors (argparse) and, as ros2cli returns
``signal.SIGINT``, after Ctrl-C. ``ros2 bag`` errors about the file are usage errors (2), as
in ``scripts/replay``; ``ros2 bag play`` exits 0 after Ctrl-C, as rosbag2 does.
"""
from __future__ import annotations

import argparse
import signal
import sys
from typing import Any, NoReturn, Sequence

__all__ = ["build_parser", "main"]

SUPPORTED = ("ros2 topic list|echo|hz|info, ros2 action list|send_goal, "
             "ros2 bag info|play|recover")


class _Parser(argparse.ArgumentParser):
    """argparse with a hint on what this stand-in supports in every usage error."""

    def error(self, message: str) -> NoReturn:
        if "invalid choice" in message:
            message += (f"\nThis is the project's ros2cli stand-in (no ros2cli installed); it "
                        f"supports: {SUPPORTED}")
        super().error(message)


def _bag_info(args: argparse.Namespace) -> str | None:
    from ros2cli_lite.bag_info import main_info
    from wam_sim.mcap_reader import RecordingError

    try:
        main_info(args.bag_path, verbose=args.verbose, topic_name=args.topic_name,
                  sort=args.sort)
    except RecordingError as exc:
        args._parser.error(str(exc))
    return None


def _bag_recover(args: argparse.Namespace) -> str | None:
    from wam_sim.mcap_reader import RecordingError
    from wam_sim.mcap_recovery import recover_recording

    try:
        summary = recover_recording(args.bag_path, args.output)
    except RecordingError as exc:
        args._parser.error(str(exc))
    print(f"recovered {summary.message_count} messages of {len(summary.topic_message_counts)} "
          f"topics into {summary.path}")
    return None


def _bag_play(args: argparse.Namespace) -> int:
    from ros2cli_lite.replay import play

    try:
        return play(args, args._parser)
    except KeyboardInterrupt:
        return 0


def _add_bag_verbs(subparsers: Any) -> None:
    from ros2cli_lite.replay import add_play_arguments

    bag = subparsers.add_parser("bag", help="Various rosbag related sub-commands")
    verbs = bag.add_subparsers(title="Commands", metavar="<verb>", dest="verb")
    bag.set_defaults(_help=bag.print_help)

    p = verbs.add_parser("info", help="Print information about a bag to the screen")
    p.add_argument("bag_path", help="Bag to open (an .mcap file or a directory holding one)")
    p.add_argument("-s", "--storage", choices=["mcap"], default="mcap",
                   help="Storage implementation of bag (only mcap)")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="Display request/response information for services and the size "
                        "contribution of each topic")
    p.add_argument("--topic-name", action="store_true",
                   help="Only display topic names")
    p.add_argument("--sort", choices=["name", "type", "count"], default="name",
                   help="Sort the topic list (default: name)")
    p.set_defaults(_main=_bag_info, _parser=p)

    p = verbs.add_parser(
        "recover", help="Rewrite every whole message of a recording (a killed recorder's file "
        "without footer, which mcap and rosbag2 refuse) into a new finalized MCAP",
        description="Read BAG up to its last complete chunk and write those messages, with "
        "their topics and offered QoS, into a new finalized MCAP; BAG is left as it is.")
    p.add_argument("bag_path", help="Recording to repair (an .mcap file or a directory holding "
                   "one)")
    p.add_argument("-o", "--output", default=None,
                   help="Output file (default: NAME.recovered.mcap beside the input; an "
                        "existing file is never overwritten)")
    p.set_defaults(_main=_bag_recover, _parser=p)

    p = verbs.add_parser("play", help="Play back ROS data from a bag")
    add_play_arguments(p)
    p.set_defaults(_main=_bag_play, _parser=p)


def build_parser() -> argparse.ArgumentParser:
    """The ``ros2`` parser: commands topic, action, bag and their verbs."""
    from ros2cli_lite.action_verbs import add_action_verbs
    from ros2cli_lite.topic_verbs import add_topic_verbs

    parser = _Parser(prog="ros2", description="ros2 is an extensible command-line tool for "
                                              "ROS 2.",
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     epilog="Call `ros2 <command> -h` for more detailed usage.")
    commands = parser.add_subparsers(title="Commands", metavar="<command>", dest="command",
                                     parser_class=_Parser)
    add_action_verbs(commands)
    _add_bag_verbs(commands)
    add_topic_verbs(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, run the verb, map its outcome to an exit status (see the module docstring)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    verb_main = getattr(args, "_main", None)
    if verb_main is None:  # `ros2 topic` alone: ros2cli prints the command's help
        args._help()
        return 0
    try:
        rc = verb_main(args)
    except KeyboardInterrupt:
        return int(signal.SIGINT)
    except RuntimeError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    except BrokenPipeError:  # `ros2 topic echo ... | head`: the reader is gone, so are we
        sys.stderr.close()
        return 0
    if isinstance(rc, str):
        print(rc, file=sys.stderr)
        return 1
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
