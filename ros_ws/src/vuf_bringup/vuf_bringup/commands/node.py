"""`vuf node list|info`: ros2node's verbs and output text, without ros2cli.

list: sorted full names, one a line. info: the node's name, then its Subscribers, Publishers,
Service Servers, Service Clients, Action Servers and Action Clients, each entry indented as
``    /topic: pkg/msg/Type`` (an empty section prints an empty line, as ros2 node info does).
"""
from __future__ import annotations

import argparse
import sys
from typing import Any, List, Tuple

from ..cli_node import DEFAULT_SPIN_TIME, CliError, CliNode, absolute_node_name, is_hidden, verb

NODE_TIMEOUT = 5.0  # s to wait for the node to join the graph (ros2cli asks its daemon instead)
NONUNIQUE_WARNING = ('There are {n} nodes in the graph with the exact name "{name}". '
                     'You are seeing information about only one of them.')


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

    p = sub.add_parser("info", help="Output information about a node")
    p.add_argument("node_name", help="Node name to request information")
    p.add_argument("--include-hidden", action="store_true",
                   help="Display hidden topics, services, and actions as well")
    p.add_argument("--timeout", type=float, default=NODE_TIMEOUT,
                   help="Seconds to wait for the node to join the graph (default %(default)s)")
    p.set_defaults(func=node_info)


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


Section = List[Tuple[str, List[str]]]


def node_sections(cli: CliNode, full_name: str, include_hidden: bool) -> List[Tuple[str, Section]]:
    """The six sections of `ros2 node info`, each [(name, [types])] in the graph's order."""
    from rclpy.action import (get_action_client_names_and_types_by_node,
                              get_action_server_names_and_types_by_node)

    namespace, _, name = full_name.rpartition("/")
    namespace = namespace or "/"
    node = cli.node
    sections = (("Subscribers", node.get_subscriber_names_and_types_by_node(name, namespace)),
                ("Publishers", node.get_publisher_names_and_types_by_node(name, namespace)),
                ("Service Servers", node.get_service_names_and_types_by_node(name, namespace)),
                ("Service Clients", node.get_client_names_and_types_by_node(name, namespace)),
                ("Action Servers", get_action_server_names_and_types_by_node(node, name, namespace)),
                ("Action Clients", get_action_client_names_and_types_by_node(node, name, namespace)))
    return [(title, [(n, list(t)) for n, t in entries if include_hidden or not is_hidden(n)])
            for title, entries in sections]


def node_info_text(full_name: str, sections: List[Tuple[str, Section]]) -> str:
    lines = [full_name]
    for title, entries in sections:
        lines.append(f"  {title}:")
        lines.append("\n".join(f"    {n}: {', '.join(types)}" for n, types in entries))
    return "\n".join(lines)


@verb
def node_info(args: argparse.Namespace) -> int:
    full = absolute_node_name(args.node_name)
    with CliNode() as cli:
        try:
            cli.wait_for_node(full, args.timeout)
        except CliError:
            raise CliError(f"Unable to find node '{args.node_name}'") from None
        count = cli.node_names(include_hidden=True).count(full)
        sections = cli.spin_until_stable(lambda: node_sections(cli, full, args.include_hidden))
    if count > 1:
        print(NONUNIQUE_WARNING.format(n=count, name=full), file=sys.stderr)
    print(node_info_text(full, sections))
    return 0
