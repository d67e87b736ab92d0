"""`vuf node list`: ros2node's list verb (sorted full names, one a line), without ros2cli."""
from __future__ import annotations

import argparse
import sys

from ..cli_node import DEFAULT_SPIN_TIME, CliNode, verb


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="node_verb", metavar="VERB")
    sub.required = True
    p = sub.add_parser("list", help="Output a list of available nodes")
    p.add_argument("-a", "--all", action="store_true", help="Display all nodes even hidden ones")
    p.add_argument("-c", "--count-nodes", "--count", action="store_true",
                   help="Only display the number of nodes discovered")
    p.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                   help="Spin time to wait for discovery (in seconds, default %(default)s)")
    p.set_defaults(func=node_list)


@verb
def node_list(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        cli.spin_for(args.spin_time)
        names = cli.node_names(include_hidden=args.all)
    if args.count_nodes:
        print(len(names))
    elif names:
        if len(set(names)) != len(names):
            print("WARNING: Be aware that there are nodes in the graph that share an exact name, "
                  "which can have unintended side effects.", file=sys.stderr)
        print(*names, sep="\n")
    return 0
