"""``ros2``: the ROS 2 command line for installs without ros2cli (the PyPI wheels).

    ros2 run PKG EXE [ARGS...]
    ros2 topic list [-t] | echo TOPIC [TYPE] [--once] [--field F] | hz TOPIC | info TOPIC [-v]
    ros2 node list
    ros2 param list [NODE] | get NODE NAME | set NODE NAME VALUE | dump NODE
    ros2 topic pub TOPIC TYPE [YAML] [--once | -t N] [-r HZ]
    ros2 bag info BAG | play BAG [--loop] [--start-offset S] [--playback-duration S]
        [--topics T...] [--remap OLD:=NEW...] [--viz] | record (-a | TOPIC... | -e RE)
        [--exclude-regex RE] [-b BYTES] [-d S] [--start-paused] [-o DIR]
        | convert -i BAG... -o OPTIONS.yaml | reindex BAG

Syntax and output follow ros2cli's for these verbs (other verbs and options are not there; an
unknown one says what exists). Graph verbs start a hidden node, wait for discovery (until the
graph is unchanged for a second, at most ``--spin-time`` seconds) and answer, as
``ros2 ... --no-daemon`` does. scripts/env.sh puts this command on PATH only where no real
``ros2`` exists.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from pdsr_cli import bag, node_cmd, param, run_cmd, topic
from pdsr_cli.graph import DEFAULT_SPIN_TIME_S, CliError

COMMANDS = {
    "bag": ("Various rosbag related sub-commands", bag.add_verbs),
    "node": ("Various node related sub-commands", node_cmd.add_verbs),
    "param": ("Various param related sub-commands", param.add_verbs),
    "topic": ("Various topic related sub-commands", topic.add_verbs),
}


class _ArgumentParser(argparse.ArgumentParser):
    """argparse with a one-line error naming what exists, exit code 2."""

    def error(self, message: str) -> None:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME_S, metavar="S",
                        help="longest wait for discovery [s] (default: %(default)s)")
    parser.add_argument("--no-daemon", action="store_true",
                        help="accepted for ros2cli compatibility (there is no daemon here)")


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="ros2", description="ros2 is an extensible command-line tool for ROS 2 (pdsr's "
        "subset for installs without ros2cli).",
        epilog="Call `ros2 <command> -h` for more detailed usage.")
    commands = parser.add_subparsers(title="Commands", dest="command", metavar="<command>",
                                     parser_class=_ArgumentParser)
    run_parser = commands.add_parser("run", help="Run a package specific executable")
    run_cmd.add_arguments(run_parser)
    run_parser.set_defaults(func=run_cmd.run)
    for name, (help_text, add_verbs) in COMMANDS.items():
        sub = commands.add_parser(name, help=help_text,
                                  epilog=f"Call `ros2 {name} <verb> -h` for more detailed usage.")
        verbs = sub.add_subparsers(title="Commands", dest="verb", metavar="<verb>",
                                   parser_class=_ArgumentParser)
        add_verbs(verbs, _add_common)
        sub.set_defaults(func=None, command_parser=sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if argv[:1] == ["run"]:
        # Everything after PKG EXE belongs to the executable (including --help, --ros-args).
        if len(argv) >= 3 and not argv[1].startswith("-"):
            args = argparse.Namespace(package_name=argv[1], executable_name=argv[2],
                                      argv=argv[3:])
            return _call(run_cmd.run, args)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if getattr(args, "func", None) is None:
        args.command_parser.print_help()
        return 0
    return _call(args.func, args)


def _call(func, args: argparse.Namespace) -> int:
    try:
        return int(func(args) or 0)
    except CliError as error:
        print(error, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:  # e.g. `ros2 param dump NODE | head`: the reader has gone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
