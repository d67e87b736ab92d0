"""`vuf service list|call`: ros2service's verbs and output text, without ros2cli.

list: one service a line (``/impedance_controller/reset [std_srvs/srv/Trigger]`` with -t).
call: ``requester: making request: <repr>`` then ``response:`` and the response's repr, as
`ros2 service call` prints them; the request is filled from YAML (`msg_yaml.set_message_fields`).
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import List, Tuple

import yaml

from ..cli_node import DEFAULT_SPIN_TIME, CliError, CliNode, verb
from ..msg_yaml import set_message_fields


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="service_verb", metavar="VERB")
    sub.required = True

    p = sub.add_parser("list", help="Output a list of available services")
    p.add_argument("-t", "--show-types", action="store_true", help="Additionally show the service type")
    p.add_argument("-c", "--count-services", action="store_true",
                   help="Only display the number of services discovered")
    p.add_argument("--include-hidden-services", action="store_true", help="Consider hidden services as well")
    p.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                   help="Spin time to wait for discovery (in seconds, default %(default)s)")
    p.set_defaults(func=service_list)

    p = sub.add_parser("call", help="Call a service")
    p.add_argument("service_name", help="Name of the ROS service to call to (e.g. '/add_two_ints')")
    p.add_argument("service_type", help="Type of the ROS service (e.g. 'std_srvs/srv/Empty')")
    group = p.add_mutually_exclusive_group()
    group.add_argument("values", nargs="?", default="{}",
                       help="Values to fill the service request with in YAML format (e.g. '{a: 1, b: 2}'), "
                            "otherwise the service request will be published with default values")
    group.add_argument("--stdin", action="store_true", help="Read values from standard input")
    p.add_argument("-r", "--rate", metavar="N", type=float, help="Repeat the call at a specific rate in Hz")
    p.add_argument("--timeout", type=float, default=None,
                   help="Seconds to wait for the service and for each response (default: forever, as ros2)")
    p.set_defaults(func=service_call)


def service_names_and_types(cli: CliNode, include_hidden: bool) -> List[Tuple[str, List[str]]]:
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    return [(name, list(types)) for name, types in cli.node.get_service_names_and_types()
            if include_hidden or not topic_or_service_is_hidden(name)]


@verb
def service_list(args: argparse.Namespace) -> int:
    with CliNode() as cli:
        cli.spin_for(args.spin_time)
        services = service_names_and_types(cli, args.include_hidden_services)
    if args.count_services:
        print(len(services))
    else:
        for name, types in services:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def service_class(type_name: str) -> type:
    """The class of ``pkg/srv/Type`` (or ``pkg/Type``); CliError as ros2 service call words it."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "srv", parts[1]]
    try:
        module = importlib.import_module(".".join(parts[:-1]))
        srv = getattr(module, parts[-1])
    except (AttributeError, ModuleNotFoundError, ValueError):
        raise CliError("The passed service type is invalid") from None
    if not (hasattr(srv, "Request") and hasattr(srv, "Response")):
        raise CliError("The passed type is not a service")
    return srv


def _read_stdin() -> str:
    return sys.stdin.read()


@verb
def service_call(args: argparse.Namespace) -> int:
    if args.rate is not None and args.rate <= 0:
        raise CliError("rate must be greater than zero")
    period = 1.0 / args.rate if args.rate else None
    srv = service_class(args.service_type)
    text = _read_stdin() if args.stdin else args.values
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CliError(f"Failed to populate field: the values are not valid YAML: {exc}") from None
    request = srv.Request()
    try:
        set_message_fields(request, values if values is not None else {})
    except Exception as exc:  # noqa: BLE001 - ros2 service call reports any failure this way
        raise CliError(f"Failed to populate field: {exc}") from None
    with CliNode() as cli:
        client = cli.node.create_client(srv, args.service_name)
        if not client.service_is_ready():
            print("waiting for service to become available...", flush=True)
            if not cli.spin_until(client.service_is_ready, args.timeout):
                raise CliError(f"Wait for service timed out: {args.service_name} not available after "
                               f"{args.timeout:g} s")
        while True:
            print(f"requester: making request: {request!r}\n", flush=True)
            last_call = time.monotonic()
            future = client.call_async(request)
            if not cli.spin_until(future.done, args.timeout):
                raise CliError(f"Service call timed out: no response from {args.service_name} within "
                               f"{args.timeout:g} s")
            if future.result() is None:
                raise CliError(f"Exception while calling service: {future.exception()!r}")
            print(f"response:\n{future.result()!r}\n", flush=True)
            if period is None or not cli.ok():
                break
            cli.spin_until(lambda: time.monotonic() >= last_call + period, None)
    return 0
