"""``ros2 node list``."""

from __future__ import annotations

import argparse

from pdsr_cli.graph import cli_node, node_names, wait_for_discovery


def add_verbs(subparsers, add_common) -> None:
    parser = subparsers.add_parser("list", help="Output a list of available nodes")
    add_common(parser)
    parser.add_argument("-a", "--all", action="store_true",
                        help="Display all nodes even hidden ones")
    parser.add_argument("-c", "--count-nodes", action="store_true",
                        help="Only display the number of nodes discovered")
    parser.set_defaults(func=list_nodes)


def list_nodes(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        wait_for_discovery(node, executor, args.spin_time)
        names = node_names(node, include_hidden=args.all)
    if args.count_nodes:
        print(len(names))
    else:
        for name in names:
            print(name)
    return 0
