"""`vuf run SCENARIO`: one scenario through the node graph (or the core backend)."""
from __future__ import annotations

import argparse
from pathlib import Path

from .. import domain as domains
from .. import scenario as scenarios
from ..foxglove_layout import DEFAULT_PORT  # not the bridge module: it imports rclpy (1.7 s on a loaded machine)
from ..runner import BACKENDS, ProgressBar, run_scenario, summary


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help=f"a shipped scenario ({', '.join(scenarios.shipped())}) or a YAML file")
    parser.add_argument("--backend", choices=BACKENDS, default="ros",
                        help="ros: the node graph as processes (default); core: the same objects in one process")
    parser.add_argument("--duration", type=float, help="override the scenario's sim duration (s)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a scenario value (repeatable), e.g. --set controller.d=350")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty output directory")
    parser.add_argument("--composed", action="store_true",
                        help="ros backend, lockstep: the four nodes composed in one process (vuf_container), "
                             "1.5-1.7x faster than four processes here; a failing node takes the others with it")


def register(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--strategy", choices=("constant", "vuf_mraic", "ftsmc"),
                        help="impedance strategy (default: the scenario's)")
    parser.add_argument("--out", type=Path, help="output directory (default out/<scenario>-<strategy>-<backend>)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--domain", type=int, metavar="N",
                       help="ROS_DOMAIN_ID of the graph (default: the environment's ROS_DOMAIN_ID, else 0, as ROS)")
    where.add_argument("--isolated", action="store_true",
                       help="run the graph in a free ROS domain of its own (tests, parallel runs); printed at start")
    parser.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_PORT, metavar="PORT",
                        help=f"serve the running graph live to Foxglove over its WebSocket protocol "
                             f"(default port {DEFAULT_PORT}; ros backend)")
    parser.set_defaults(func=main)


def check_port_free(port: int) -> None:
    """ValueError naming the port when it is out of range or taken (before any node starts)."""
    import socket

    if not 0 < port < 65536:
        raise ValueError(f"--foxglove {port}: expected a TCP port in 1..65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            raise ValueError(f"--foxglove {port}: the port is taken ({exc.strerror}); choose another") from None


def check_composed(args, scenario) -> None:
    """ValueError before anything starts: --composed needs the node graph, in lockstep (the
    graph checks the mode again: `orchestrator.GraphRun`)."""
    if not args.composed:
        return
    if args.backend != "ros":
        raise ValueError("--composed composes the node graph's nodes: it needs --backend ros")
    if scenario.run.mode != "lockstep":
        raise ValueError(f"--composed runs lockstep only; this scenario runs {scenario.run.mode} "
                         f"(orchestrator.GraphRun says why): leave out --composed")


def main(args) -> int:
    scenario = scenarios.load(args.scenario, args.overrides, strategy=args.strategy, duration=args.duration)
    out = args.out or Path("out") / f"{scenario.name}-{scenario.controller.strategy}-{args.backend}"
    if args.foxglove is not None:
        if args.backend != "ros":
            raise ValueError("--foxglove serves the node graph: it needs --backend ros")
        check_port_free(args.foxglove)
    check_composed(args, scenario)
    where = domains.choose(args.domain, args.isolated) if args.backend == "ros" else None
    note = f"node graph in {where.describe()}" if where else "core backend (no ROS graph)"
    bar = ProgressBar(f"{scenario.name}/{scenario.controller.strategy}/{args.backend}", scenario.run.duration,
                      note=note)
    bar(0.0)  # the domain, before the nodes start: a second terminal can join at once
    try:
        outcome = run_scenario(scenario, args.backend, out, overwrite=args.overwrite, progress=bar, domain=where,
                               foxglove_port=args.foxglove, composed=args.composed)
    finally:
        if where is not None:
            where.release()
    print(summary(outcome))
    return 1 if outcome.metrics.get("failed") else 0  # a run that needed a protective stop failed
