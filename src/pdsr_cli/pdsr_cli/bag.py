"""``ros2 bag info | play | record | convert | reindex`` on the project's bag tools
(pdsr_bag)."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

from pdsr_common.arguments import non_negative_int

from pdsr_cli.graph import CliError

STORAGE_PRESETS = {"none": "none", "zstd_fast": "zstd", "zstd_small": "zstd"}
"""``--storage-preset-profile`` of rosbag2's MCAP plugin -> ``bag.compression``."""
MAX_RT_PRIORITY = 99
"""Highest SCHED_FIFO priority (Linux)."""
COMPRESSION_MODES = ("none", "file", "message")
"""rosbag2's ``--compression-mode`` choices; with MCAP both compressing modes become zstd chunk
compression (readable by mcap, rosbags and Foxglove, unlike a whole-file .mcap.zstd)."""


def add_verbs(subparsers, add_common) -> None:
    del add_common  # no graph wait for bag verbs
    parser = subparsers.add_parser("info", help="Print information about a bag to the screen")
    parser.add_argument("bag_path", help="Bag to open (rosbag2 directory or .mcap file)")
    parser.set_defaults(func=info)

    parser = subparsers.add_parser("reindex", help="Reconstruct the index, summary and "
                                   "metadata.yaml of a bag whose recording did not close or "
                                   "whose file is damaged (into NAME.reindexed.mcap beside the "
                                   "original, which is not touched)")
    parser.add_argument("bag_path", help="Bag to reindex")
    parser.add_argument("--compression", choices=("keep", "none", "zstd"), default="keep",
                        help="chunk compression of the rewritten file (default: as recorded)")
    parser.add_argument("--keep-corrupt", action="store_true",
                        help="also keep the messages of chunks whose CRC does not match")
    parser.set_defaults(func=reindex)

    parser = subparsers.add_parser("convert", help="Given an input bag, write out a new bag "
                                   "with different settings")
    from pdsr_bag.bag_convert import add_arguments

    add_arguments(parser)
    parser.set_defaults(func=convert)

    parser = subparsers.add_parser("play", help="Play back ROS data from a bag")
    parser.add_argument("bag_path", help="Bag to open")
    parser.add_argument("-r", "--rate", default="1.0", help="rate at which to play back messages")
    parser.add_argument("--topics", nargs="+", default=None, help="topics to replay")
    parser.add_argument("-l", "--loop", action="store_true", help="enables loop playback")
    parser.add_argument("--clock", nargs="?", const="", default=None, metavar="HZ",
                        help="publish /clock from the bag time at HZ (default 100)")
    parser.add_argument("--start-offset", default=None, metavar="S",
                        help="Start the playback player this many seconds into the bag file")
    parser.add_argument("--playback-duration", default=None, metavar="S",
                        help="Playback duration, in seconds. Negative durations mark an "
                        "infinite playback. Default is -1")
    parser.add_argument("-e", "--regex", default="",
                        help="Play only topics matches with regular expression")
    parser.add_argument("-x", "--exclude-regex", default="",
                        help="regular expressions to exclude topics from replay")
    parser.add_argument("-m", "--remap", nargs="+", default=[],
                        help="list of topics to be remapped: in the form "
                        '"old_topic1:=new_topic1 old_topic2:=new_topic2 etc."')
    parser.add_argument("--wait-for-subscribers", default=None, metavar="N",
                        help="(pdsr) before starting, wait until every topic has N subscribers")
    parser.add_argument("--viz", action="store_true",
                        help="(pdsr) replay into the pdsr_viz Foxglove WebSocket server "
                        "(ws://127.0.0.1:8765) instead of onto the ROS graph; with --rate and "
                        "--loop only")
    parser.set_defaults(func=play)

    parser = subparsers.add_parser("record", help="Record ROS data to a bag")
    parser.add_argument("topics_positional", nargs="*", metavar="[Topic ...]",
                        help="Space-delimited list of topics to record (as --topics)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="Topic",
                        help="Space-delimited list of topics to record")
    parser.add_argument("-a", "--all", action="store_true",
                        help="Record all topics (Exclude hidden topic)")
    parser.add_argument("-e", "--regex", default="",
                        help="Record only topics containing provided regular expression "
                        "(Python re search); with topics: those and the matches")
    parser.add_argument("--exclude-regex", default="",
                        help="Exclude topics containing provided regular expression. Works on "
                        "top of --all, --regex or topics")
    parser.add_argument("--include-hidden-topics", action="store_true",
                        help="Discover and record hidden topics as well")
    parser.add_argument("-b", "--max-bag-size", type=int, default=0,
                        help="Maximum size in bytes before the bagfile will be split. Default: "
                        "%(default)d, recording written in single bagfile and splitting is "
                        "disabled")
    parser.add_argument("-d", "--max-bag-duration", type=float, default=0,
                        help="Maximum duration in seconds before the bagfile will be split. "
                        "Default: %(default)d, recording written in single bagfile and "
                        "splitting is disabled. If both splitting by size and duration are "
                        "enabled, the bag will split at whichever threshold is reached first")
    parser.add_argument("--start-paused", action="store_true",
                        help="Start the recorder in a paused state (resume: ros2 param set "
                        "/bag_recorder bag.paused false)")
    parser.add_argument("--compression-mode", default="none", choices=COMPRESSION_MODES,
                        help="Choose mode of compression for the storage. Default: "
                        "%(default)s. With MCAP, file and message are written as zstd chunk "
                        "compression inside each .mcap (docs/bags.md)")
    parser.add_argument("--compression-format", default="", choices=("zstd",),
                        help="Choose the compression format/algorithm (zstd). Has no effect "
                        "if no compression mode is chosen")
    parser.add_argument("-o", "--output", default="",
                        help="Destination of the bag (default rosbag2_YYYY_MM_DD-HH_MM_SS)")
    parser.add_argument("-s", "--storage", default="mcap", help="Storage identifier (only mcap)")
    parser.add_argument("--storage-preset-profile", default="none",
                        choices=tuple(STORAGE_PRESETS),
                        help="MCAP chunk compression: none, zstd_fast or zstd_small (both zstd)")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="Use simulation time (/clock) for the receive times")
    parser.add_argument("--qos-profile-overrides-path", default="", metavar="PATH",
                        help="Path to a yaml file defining overrides of the QoS profile for "
                        "specific topics (history, depth, reliability, durability; "
                        "docs/bags.md)")
    parser.add_argument("--rt-priority", type=non_negative_int, default=0, metavar="N",
                        help="(pdsr) record as the scenario recorder beside a realtime run: "
                        "SCHED_FIFO N for the recorder's process, below the control path's "
                        "(e.g. 40 under its 50), memory locked, messages taken in 5 ms "
                        "batches; refused without privileges: one warning, normal priority "
                        "(docs/reliability.md). Default 0: normal scheduling")
    parser.set_defaults(func=record)


def info(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_info

    return bag_info.run([args.bag_path], prog="ros2 bag info")


def convert(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_convert

    return bag_convert.run(args, prog="ros2 bag convert")


def reindex(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_reindex

    return bag_reindex.run([args.bag_path, "--compression", args.compression,
                            *(["--keep-corrupt"] if args.keep_corrupt else [])],
                           prog="ros2 bag reindex")


REMAP_RULE = re.compile(r"^[^:=\s]+:=[^:=\s]+$")
"""``old:=new`` of ``ros2 bag play --remap``."""
VIZ_ONLY = ("topics", "clock", "start_offset", "playback_duration", "regex", "exclude_regex",
            "remap", "wait_for_subscribers")
"""Play options that ``--viz`` (pdsr_viz --bag) does not take."""


def play(args: argparse.Namespace) -> int:
    if args.viz:
        return play_viz(args)
    from pdsr_bag import bag_player

    argv = [args.bag_path, "--rate", args.rate]
    if args.topics:
        argv += ["--topics", *args.topics]
    if args.loop:
        argv.append("--loop")
    if args.clock is not None:
        argv += ["--clock"] + ([args.clock] if args.clock else [])
    for option in ("start_offset", "playback_duration", "wait_for_subscribers"):
        if getattr(args, option) is not None:
            argv += [f"--{option.replace('_', '-')}", getattr(args, option)]
    if args.regex:
        argv += ["--regex", args.regex]
    if args.exclude_regex:
        argv += ["--exclude-regex", args.exclude_regex]
    bad = [rule for rule in args.remap if not REMAP_RULE.match(rule)]
    if bad:
        raise CliError(f"--remap: '{bad[0]}' is not of the form old_topic:=new_topic")
    if args.remap:
        argv += ["--ros-args", *[item for rule in args.remap for item in ("-r", rule)]]
    return bag_player.main(argv)


def play_viz(args: argparse.Namespace) -> int:
    """``--viz``: the bag replayed into pdsr_viz's WebSocket server (``pdsr_viz --bag``)."""
    given = [option for option in VIZ_ONLY if getattr(args, option) not in (None, "", [])]
    if given:
        raise CliError(f"--viz takes --rate and --loop only, not --{given[0].replace('_', '-')}")
    from pdsr_viz import viz_node

    return viz_node.main(["--bag", args.bag_path, "--rate", args.rate,
                          *(["--loop"] if args.loop else [])])


def record_parameters(args: argparse.Namespace) -> list[str]:
    """The recorder's ``-p NAME:=VALUE`` overrides of the record options; CliError (one line)
    for a bad or contradictory option."""
    if args.storage != "mcap":
        raise CliError(f"storage '{args.storage}' is not available (only mcap)")
    topics = list(args.topics_positional) + list(args.topics)
    if not (args.all or topics or args.regex):
        raise CliError("Need to specify at least one option out of --all, --topics (or topic "
                       "names) or --regex")
    if args.all and (topics or args.regex):
        raise CliError("give either -a/--all or topics and/or -e/--regex, not both")
    if args.exclude_regex and not (args.all or args.regex):
        raise CliError("--exclude-regex argument requires either --all or --regex")
    for option, pattern in (("--regex", args.regex), ("--exclude-regex", args.exclude_regex)):
        try:
            re.compile(pattern)
        except re.error as error:
            raise CliError(f"{option}: bad regular expression {pattern!r} ({error})") from None
    if args.max_bag_size < 0:
        raise CliError(f"--max-bag-size must be >= 0 bytes, got {args.max_bag_size}")
    if not 0 <= args.max_bag_duration < float("inf"):
        raise CliError(f"--max-bag-duration must be >= 0 s, got {args.max_bag_duration:g}")
    if args.compression_format and args.compression_mode == "none":
        raise CliError("Invalid choice: Cannot specify compression format without a "
                       "compression mode.")
    if args.output and Path(args.output).exists():
        raise CliError(f"Output folder '{args.output}' already exists.")
    compression = STORAGE_PRESETS[args.storage_preset_profile]
    if args.compression_mode != "none":
        compression = "zstd"
    params = [f"bag.compression:={compression}"]
    if args.output:
        params.append(f"bag.path:={Path(args.output).resolve()}")
    if topics:
        params.append(f"bag.topics:={','.join(topics)}")
    for name, value in (("regex", args.regex), ("exclude_regex", args.exclude_regex)):
        if value:
            params.append(f"bag.{name}:={yaml_string(value)}")
    if args.include_hidden_topics:
        params.append("bag.include_hidden:=true")
    if args.max_bag_size:
        params.append(f"bag.max_bag_size:={args.max_bag_size}")
    if args.max_bag_duration:
        params.append(f"bag.max_bag_duration:={float(args.max_bag_duration)!r}")
    if args.start_paused:
        params.append("bag.paused:=true")
    if args.use_sim_time:
        params.append("use_sim_time:=true")
    if args.qos_profile_overrides_path:
        overrides = Path(args.qos_profile_overrides_path)
        if not overrides.is_file():
            raise CliError(f"--qos-profile-overrides-path: no such file: {overrides}")
        params.append(f"bag.qos_overrides_path:={yaml_string(str(overrides.resolve()))}")
    if args.rt_priority:
        if args.rt_priority > MAX_RT_PRIORITY:
            raise CliError(f"--rt-priority must be 0..{MAX_RT_PRIORITY} (0: normal "
                           f"scheduling), got {args.rt_priority}")
        # The recorder's realtime mode at exactly N: priority_below 0 under realtime.priority N.
        params += ["mode:=realtime", f"realtime.priority:={args.rt_priority}",
                   "bag.priority_below:=0"]
    return [item for param in params for item in ("-p", param)]


def yaml_string(text: str) -> str:
    """``text`` as a YAML string for a ``-p name:=value`` override (rcl parses the value as
    YAML: a regex like ``^/a|b`` or ``[0-9]`` must stay a string)."""
    return "'" + text.replace("'", "''") + "'"


def record(args: argparse.Namespace) -> int:
    ros_args = ["--ros-args", *record_parameters(args)]
    if args.compression_mode != "none":
        print(f"ros2 bag record: note: --compression-mode {args.compression_mode} with MCAP "
              "storage: zstd chunk compression inside each .mcap", file=sys.stderr)
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix("pdsr_bag")) / "lib" / "pdsr_bag" / "bag_recorder"
    os.execv(str(path), [str(path), *ros_args])
    return 0  # not reached
