"""`vuf param list|get|set|describe|dump|load`: ros2param's verbs and texts, without ros2cli.

A refused `set` prints ``Setting parameter failed: <the node's reason>`` on stderr and exits 1
(ros2cli exits 0); `load` exits 1 if any parameter was refused. `dump` prints the YAML that
``--ros-args --params-file`` reads, or writes ``<node>.yaml`` into --output-dir.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from ..cli_node import DEFAULT_SPIN_TIME, CliError, CliNode, absolute_node_name, verb
from ..param_client import (TYPE_STRINGS, ParamClient, dump_text, dump_tree, get_text,
                            load_parameters, parameter)

NODE_TIMEOUT = 5.0  # s to wait for the node to join the graph (ros2cli: 1 s, with its daemon)
SERVICE_TIMEOUT = 5.0  # s to wait for each parameter service and its response


def _node_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("node_name", help="Name of the ROS node")
    p.add_argument("--include-hidden-nodes", action="store_true", help="Consider hidden nodes as well")
    p.add_argument("--timeout", metavar="N", type=float, default=NODE_TIMEOUT,
                   help="Wait for N seconds until node becomes available (default %(default)s sec)")
    p.add_argument("--service-timeout", metavar="N", type=float, default=SERVICE_TIMEOUT,
                   help="Maximum time to wait for each service and its response (default %(default)s sec)")


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="param_verb", metavar="VERB")
    sub.required = True

    p = sub.add_parser("list", help="Output a list of available parameters")
    p.add_argument("node_name", nargs="?", help="Name of the ROS node (default: every node)")
    p.add_argument("--include-hidden-nodes", action="store_true", help="Consider hidden nodes as well")
    p.add_argument("--param-prefixes", nargs="+", default=[],
                   help="Only list parameters with the provided prefixes")
    p.add_argument("--param-type", action="store_true", help="Print parameter types with parameter names")
    p.add_argument("--timeout", metavar="N", type=float, default=NODE_TIMEOUT,
                   help="Wait for N seconds until the named node becomes available")
    p.add_argument("--service-timeout", metavar="N", type=float, default=SERVICE_TIMEOUT,
                   help="Maximum time to wait for each service and its response")
    p.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                   help="Spin time to wait for discovery without a node name (default %(default)s)")
    p.set_defaults(func=param_list)

    p = sub.add_parser("get", help="Get parameter")
    _node_arguments(p)
    p.add_argument("parameter_name", help="Name of the parameter")
    p.add_argument("--hide-type", action="store_true", help="Hide the type information")
    p.set_defaults(func=param_get)

    p = sub.add_parser("set", help="Set parameter")
    _node_arguments(p)
    p.add_argument("parameter_name", help="Name of the parameter")
    p.add_argument("value", help="Value of the parameter, read as YAML (1.0 is a double, 1 an integer)")
    p.set_defaults(func=param_set)

    p = sub.add_parser("describe", help="Show descriptive information about declared parameters")
    _node_arguments(p)
    p.add_argument("parameter_names", nargs="+", help="Names of the parameters")
    p.set_defaults(func=param_describe)

    p = sub.add_parser("dump", help="Show all of the parameters of a node in a YAML file format")
    _node_arguments(p)
    p.add_argument("--output-dir", metavar="DIR", default=None,
                   help="Write <node>.yaml into DIR instead of printing it")
    p.set_defaults(func=param_dump)

    p = sub.add_parser("load", help="Load parameter file for a node")
    _node_arguments(p)
    p.add_argument("parameter_file", help="Parameter file (the format `vuf param dump` writes)")
    p.add_argument("--use-wildcard", action="store_true",
                   help="Load parameters in the '/**' namespace into the node")
    p.set_defaults(func=param_load)


def _client(cli: CliNode, args: argparse.Namespace) -> ParamClient:
    cli.wait_for_node(args.node_name, args.timeout)
    return ParamClient(cli, args.node_name, args.service_timeout)


@verb
def param_list(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        if args.node_name:
            cli.wait_for_node(args.node_name, args.timeout)
            nodes = [absolute_node_name(args.node_name)]
        else:
            cli.spin_for(args.spin_time)
            services = {name for name, _types in cli.node.get_service_names_and_types()}
            nodes = [n for n in cli.node_names(include_hidden=args.include_hidden_nodes)
                     if f"{n}/list_parameters" in services]
        for node_name in nodes:
            client = ParamClient(cli, node_name, args.service_timeout)
            try:
                names = client.list(args.param_prefixes)
            except CliError as exc:
                print(f"Exception while calling service of node '{node_name}': {exc}", file=sys.stderr)
                continue
            types = ({d.name: TYPE_STRINGS.get(d.type, str(d.type)) for d in client.describe(names)}
                     if args.param_type else {})
            if not args.node_name:
                print(f"{node_name}:")
            for name in names:
                print(f"  {name} (type: {types[name]})" if args.param_type else f"  {name}")
    return 0


@verb
def param_get(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        values = _client(cli, args).get([args.parameter_name])
    if not values:
        raise CliError("Parameter not set")
    print(get_text(values[0], args.hide_type))
    return 0


def _result_line(prefix: str, result: Any) -> str:
    return prefix + (": " + result.reason if result.reason else "")


def widen_to_declared(param, declared_type: int):
    """`60` for a double parameter is 60.0 (an integer is exactly representable): ros2cli would
    refuse it with "Wrong parameter type"; nothing else is converted."""
    from rcl_interfaces.msg import ParameterType

    v = param.value
    if declared_type == ParameterType.PARAMETER_DOUBLE and v.type == ParameterType.PARAMETER_INTEGER:
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, float(v.integer_value)
    elif declared_type == ParameterType.PARAMETER_DOUBLE_ARRAY and v.type == ParameterType.PARAMETER_INTEGER_ARRAY:
        v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(x) for x in v.integer_array_value]
    return param


@verb
def param_set(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        client = _client(cli, args)
        value = parameter(args.parameter_name, args.value)
        (descriptor,) = client.describe([args.parameter_name])
        (result,) = client.set([widen_to_declared(value, descriptor.type)])
    if result.successful:
        print(_result_line("Set parameter successful", result))
        return 0
    print(_result_line("Setting parameter failed", result), file=sys.stderr)
    return 1


def _print_descriptor(d: Any) -> None:
    print("Parameter name:", d.name)
    print("  Type:", TYPE_STRINGS.get(d.type, str(d.type)))
    if d.description:
        print("  Description:", d.description)
    ranges = list(d.floating_point_range) + list(d.integer_range)
    if d.read_only or ranges or d.additional_constraints:
        print("  Constraints:")
        if d.read_only:
            print("    Read only: true")
        if ranges:
            print("    Min value:", ranges[0].from_value)
            print("    Max value:", ranges[0].to_value)
            if ranges[0].step:
                print("    Step:", ranges[0].step)
        if d.additional_constraints:
            print("    Additional constraints:", d.additional_constraints)


@verb
def param_describe(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        descriptors = _client(cli, args).describe(args.parameter_names)
    for d in descriptors:
        _print_descriptor(d)
    return 0


def dump_file_name(node_name: str) -> str:
    """``/ns/node`` -> ``ns__node.yaml`` (the name older ros2 param dump wrote)."""
    return absolute_node_name(node_name).lstrip("/").replace("/", "__") + ".yaml"


@verb
def param_dump(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        client = _client(cli, args)
        names = client.list()
        values = client.get(names)
    if len(values) != len(names):
        raise CliError(f"{client.node_name}/get_parameters answered {len(values)} values "
                       f"for {len(names)} names")
    text = dump_text(dump_tree(client.node_name, names, values))
    if args.output_dir is None:
        print(text)
        return 0
    os.makedirs(args.output_dir, exist_ok=True)
    path = os.path.join(args.output_dir, dump_file_name(client.node_name))
    with open(path, "w") as handle:
        handle.write(text)
    print(path)
    return 0


@verb
def param_load(args: argparse.Namespace) -> int:
    parameters = load_parameters(args.parameter_file, args.node_name, args.use_wildcard)
    with CliNode() as cli:
        results = _client(cli, args).set(parameters)
    failed = 0
    for p, result in zip(parameters, results):
        if result.successful:
            print(_result_line(f"Set parameter {p.name} successful", result))
        else:
            failed += 1
            print(_result_line(f"Set parameter {p.name} failed", result), file=sys.stderr)
    return 1 if failed else 0
