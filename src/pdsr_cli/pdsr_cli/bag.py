"""``ros2 bag info | play | record | reindex`` on the project's bag tools (pdsr_bag)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from pdsr_cli.graph import CliError

STORAGE_PRESETS = {"none": "none", "zstd_fast": "zstd", "zstd_small": "zstd"}
"""``--storage-preset-profile`` of rosbag2's MCAP plugin -> ``bag.compression``."""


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

    parser = subparsers.add_parser("play", help="Play back ROS data from a bag")
    parser.add_argument("bag_path", help="Bag to open")
    parser.add_argument("-r", "--rate", default="1.0", help="rate at which to play back messages")
    parser.add_argument("--topics", nargs="+", default=None, help="topics to replay")
    parser.add_argument("-l", "--loop", action="store_true", help="enables loop playback")
    parser.add_argument("--clock", nargs="?", const="", default=None, metavar="HZ",
                        help="publish /clock from the bag time at HZ (default 100)")
    parser.set_defaults(func=play)

    parser = subparsers.add_parser("record", help="Record ROS data to a bag")
    parser.add_argument("topics", nargs="*", help="List of topics to record")
    parser.add_argument("-a", "--all", action="store_true", help="Record all topics")
    parser.add_argument("-o", "--output", default="",
                        help="Destination of the bag (default rosbag2_YYYY_MM_DD-HH_MM_SS)")
    parser.add_argument("-s", "--storage", default="mcap", help="Storage identifier (only mcap)")
    parser.add_argument("--storage-preset-profile", default="none",
                        choices=tuple(STORAGE_PRESETS),
                        help="MCAP chunk compression: none, zstd_fast or zstd_small (both zstd)")
    parser.add_argument("--use-sim-time", action="store_true",
                        help="Use simulation time (/clock) for the receive times")
    parser.set_defaults(func=record)


def info(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_info

    return bag_info.run([args.bag_path], prog="ros2 bag info")


def reindex(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_reindex

    return bag_reindex.run([args.bag_path, "--compression", args.compression,
                            *(["--keep-corrupt"] if args.keep_corrupt else [])],
                           prog="ros2 bag reindex")


def play(args: argparse.Namespace) -> int:
    from pdsr_bag import bag_player

    argv = [args.bag_path, "--rate", args.rate]
    if args.topics:
        argv += ["--topics", *args.topics]
    if args.loop:
        argv.append("--loop")
    if args.clock is not None:
        argv += ["--clock"] + ([args.clock] if args.clock else [])
    return bag_player.main(argv)


def record(args: argparse.Namespace) -> int:
    if args.storage != "mcap":
        raise CliError(f"storage '{args.storage}' is not available (only mcap)")
    if args.all == bool(args.topics):
        raise CliError("give either -a/--all or a list of topics")
    compression = STORAGE_PRESETS[args.storage_preset_profile]
    ros_args = ["--ros-args", "-p", f"bag.compression:={compression}"]
    if args.output:
        ros_args += ["-p", f"bag.path:={Path(args.output).resolve()}"]
    if args.topics:
        ros_args += ["-p", f"bag.topics:={','.join(args.topics)}"]
    if args.use_sim_time:
        ros_args += ["-p", "use_sim_time:=true"]
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix("pdsr_bag")) / "lib" / "pdsr_bag" / "bag_recorder"
    os.execv(str(path), [str(path), *ros_args])
    return 0  # not reached
