"""`vuf bag info|play|plot|metrics|recover`: ros2bag's verbs where it has them, without ros2cli.

info: `ros2 bag info`'s text. play: every message's recorded bytes at the recorded pace and
QoS (`bag.player`), after waiting (bounded) for subscribers, like `ros2 bag play`. plot and
metrics: the figures and metrics.json numbers of a run's bag. recover: a truncated MCAP file
(or one-file bag directory) streamed into a new indexed one, like `mcap recover`.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, Dict, Mapping, Tuple

from ..cli_node import CliError, verb

DEFAULT_F_R = 5.0  # N, the scenario default of task.f_r (DESIGN §7)
STRATEGIES = ("vuf_mraic", "constant", "ftsmc")
WAIT_TIMEOUT = 5.0  # s to wait for subscribers before playing anyway
ACK_TIMEOUT_MS = 5000  # ms to wait at the end for reliable subscribers to acknowledge everything


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"value must be a non-negative number, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _non_negative_float(text)
    if value == 0.0:
        raise argparse.ArgumentTypeError("value must be positive, got 0")
    return value


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_verb", metavar="VERB")
    sub.required = True

    p = sub.add_parser("info", help="Print information about a bag to the screen")
    p.add_argument("bag_path", help="Bag to open (a rosbag2 directory or an .mcap file)")
    p.add_argument("--topic-name", action="store_true", help="Only display topic names.")
    p.set_defaults(func=bag_info_verb)

    p = sub.add_parser("play", help="Play back ROS data from a bag")
    p.add_argument("bag_path", help="Bag to open (a rosbag2 directory or an .mcap file)")
    p.add_argument("-r", "--rate", type=_positive_float, default=1.0,
                   help="rate at which to play back messages. Valid range > 0.0.")
    p.add_argument("-l", "--loop", action="store_true", help="enables loop playback when playing a bagfile")
    p.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                   help="topics to replay, separated by space (default: every topic of the bag)")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC",
                   help="topics not to replay, separated by space")
    p.add_argument("--clock", type=_positive_float, nargs="?", const=40.0, default=0.0, metavar="HZ",
                   help="Publish to /clock at a specific frequency in Hz, to act as a ROS Time Source "
                        "(default when given: %(const)s Hz); the bag's own /clock is then not played")
    p.add_argument("-d", "--delay", type=_non_negative_float, default=None, metavar="S",
                   help="Sleep duration before play, in seconds (default: 0, or three clock periods with "
                        "--clock, /clock holding the bag's start meanwhile)")
    p.add_argument("--wait-for-subscribers", type=int, default=1, metavar="N",
                   help="before the first message, wait until every played topic (and /clock with "
                        "--clock) has N matched subscriptions, at most --wait-timeout s (0 = don't wait; "
                        "default %(default)s)")
    p.add_argument("--wait-timeout", type=_non_negative_float, default=WAIT_TIMEOUT, metavar="S",
                   help="longest wait for subscribers, then play anyway (default %(default)s s)")
    p.add_argument("--wait-for-all-acked", type=int, default=ACK_TIMEOUT_MS, metavar="TIMEOUT",
                   help="at the end, wait up to TIMEOUT ms until reliable subscribers acknowledged every "
                        "message (default %(default)s; negative = don't wait)")
    p.add_argument("--progress-interval", type=_non_negative_float, default=1.0, metavar="S",
                   help="print a progress line every S s of wall time (0 = never; default %(default)s)")
    p.set_defaults(func=bag_play)

    p = sub.add_parser("plot", help="Write the force, position and impedance figures of a run's bag")
    p.add_argument("bag_path", help="Bag to open (a rosbag2 directory or an .mcap file)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="directory for the PNG files (default: <bag>_figures next to the bag)")
    _run_arguments(p)
    p.set_defaults(func=bag_plot)

    p = sub.add_parser("metrics", help="Print the force-tracking metrics of a run's bag as JSON")
    p.add_argument("bag_path", help="Bag to open (a rosbag2 directory or an .mcap file)")
    _run_arguments(p)
    p.set_defaults(func=bag_metrics)

    p = sub.add_parser("recover", help="Recover a truncated MCAP file (or one-file bag) into a new indexed one")
    p.add_argument("path", help="The truncated .mcap file, or a bag directory holding one")
    p.add_argument("-o", "--output", default=None, metavar="OUT",
                   help="file (or bag directory) to create (default: <name>.recovered.mcap, "
                        "or <dir>_recovered for a directory)")
    p.set_defaults(func=bag_recover)


def _run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--f-r", dest="f_r", type=float, default=None, metavar="N",
                   help=f"desired force f_r in N (default: the bag's custom_data f_r, else {DEFAULT_F_R})")
    p.add_argument("--scenario", default=None, help="scenario name (default: from the bag's custom_data "
                                                     "or its folder name)")
    p.add_argument("--strategy", default=None, help="strategy name (default: as --scenario)")


# -- info -----------------------------------------------------------------------------------

@verb
def bag_info_verb(args: argparse.Namespace) -> int:
    from ..bag import bag_info, format_bag_info

    info = bag_info(args.bag_path)
    if args.topic_name:
        for topic in info["topics"]:
            print(topic["name"])
    else:
        print(format_bag_info(info), end="")
    return 0


# -- play -----------------------------------------------------------------------------------

@verb
def bag_play(args: argparse.Namespace) -> int:
    from ..bag.player import BagPlayer, PlayParams

    params = PlayParams(rate=args.rate, loop=args.loop, clock_hz=args.clock, topics=tuple(args.topics),
                        exclude_topics=tuple(args.exclude_topics))
    with BagPlayer(args.bag_path, params, log=lambda line: print(line, flush=True)) as player:
        if not player.topics:
            raise CliError(f"nothing to play: no topic of {args.bag_path} can be published")
        if args.wait_for_subscribers > 0:
            short = player.wait_for_subscribers(args.wait_for_subscribers, args.wait_timeout)
            if short:
                print(f"Warning: after {args.wait_timeout:g} s, fewer than {args.wait_for_subscribers} "
                      f"subscriber(s) on {', '.join(short)}; playing anyway", flush=True)
        print(f"Playing {args.bag_path}: {player.total} messages on {len(player.topics)} topics, "
              f"rate {args.rate:g}{', loop' if args.loop else ''}"
              f"{f', /clock at {args.clock:g} Hz' if args.clock else ''}", flush=True)
        ack_s = args.wait_for_all_acked / 1000.0 if args.wait_for_all_acked >= 0 else 0.0
        result = player.play(args.progress_interval, ack_s, args.delay)
    for name, count in result.counts.items():
        print(f"Topic: {name} | Published: {count}")
    print(f"Done: {sum(result.counts.values())} messages, {result.clock_ticks} clock ticks, "
          f"{result.passes} pass(es) in {result.wall_s:.3f} s; latest publish "
          f"{1e3 * result.max_lateness_s:.1f} ms behind schedule", flush=True)
    if result.interrupted:
        print("Interrupted: playback stopped before the end of the bag", flush=True)
    elif args.wait_for_all_acked >= 0 and not result.all_acked:
        print(f"Warning: not every reliable message was acknowledged within {args.wait_for_all_acked} ms",
              flush=True)
    return 0


# -- plot and metrics -------------------------------------------------------------------------

def run_names(bag_path: Path, custom_data: Mapping[str, Any]) -> Tuple[str, str]:
    """(scenario, strategy) from the bag's custom_data, else from its folder name:
    ``<scenario>_<strategy>`` (``vuf run`` writes ``<out>/bag``, so a folder named ``bag``
    gives its parent's name); an unknown strategy is ``unknown``."""
    scenario, strategy = custom_data.get("scenario"), custom_data.get("strategy")
    if scenario and strategy:
        return str(scenario), str(strategy)
    folder = bag_path if bag_path.is_dir() else bag_path.parent
    folder = folder.resolve()
    if folder.name == "bag" and folder.parent.name:
        folder = folder.parent
    name, guessed = folder.name, "unknown"
    for known in STRATEGIES:
        for sep in ("_", "-"):
            if name.endswith(sep + known) and len(name) > len(known) + 1:
                name, guessed = name[: -len(known) - 1], known
                break
        if guessed != "unknown":
            break
    return str(scenario or name), str(strategy or guessed)


def _run(args: argparse.Namespace) -> Tuple[Dict[str, Any], float, str, str, Dict[str, Any]]:
    from ..bag import bag_info, load_series

    path = Path(args.bag_path)
    info = bag_info(path)
    custom = info.get("custom_data") or {}
    scenario, strategy = run_names(path, custom)
    scenario, strategy = args.scenario or scenario, args.strategy or strategy
    f_r = args.f_r
    if f_r is None:
        try:
            f_r = float(custom.get("f_r", DEFAULT_F_R))
        except (TypeError, ValueError):
            raise CliError(f"custom_data f_r = {custom.get('f_r')!r} of {path} is not a number; "
                           f"give --f-r") from None
    return load_series(path), f_r, scenario, strategy, info


@verb
def bag_plot(args: argparse.Namespace) -> int:
    from ..analysis.figures import run_figures

    series, f_r, scenario, strategy, _info = _run(args)
    path = Path(args.bag_path)
    out = Path(args.out) if args.out else path.with_name((path.stem if path.is_file() else path.name) + "_figures")
    for _name, written in run_figures(series, f_r, scenario, strategy, out).items():
        print(written)
    return 0


@verb
def bag_metrics(args: argparse.Namespace) -> int:
    from ..analysis.metrics import run_force_metrics

    series, f_r, scenario, strategy, info = _run(args)
    if series["t"].size == 0:
        raise CliError(f"{args.bag_path} holds no /ft_sensor/wrench message: no force trace to measure")
    result: Dict[str, Any] = {"bag": str(args.bag_path), "scenario": scenario, "strategy": strategy,
                              "f_r": f_r, "bag_duration_s": info["duration_ns"] * 1e-9}
    result.update(run_force_metrics(series, f_r))
    print(json.dumps(result, indent=2))
    return 0


# -- recover ----------------------------------------------------------------------------------

def recover_text(report: Any) -> str:
    state = "complete (not truncated)" if report.complete else f"truncated: {report.stop_reason or 'no end'}"
    lines = [f"Recovered {report.source} -> {report.destination}",
             f"Source:            {report.source_bytes} B, {report.bytes_used} B used; {state}",
             f"Chunks:            {report.chunks} complete",
             f"Messages:          {report.messages}"]
    lines += [f"Topic: {name} | Count: {count}" for name, count in report.topics.items()]
    return "\n".join(lines) + "\n"


@verb
def bag_recover(args: argparse.Namespace) -> int:
    from ..bag import recover, recover_bag

    src = Path(args.path)
    try:
        if src.is_dir():
            report = recover_bag(src, Path(args.output) if args.output else src.with_name(src.name + "_recovered"))
        elif src.is_file():
            report = recover(src, Path(args.output) if args.output else src.with_name(src.stem + ".recovered.mcap"))
        else:
            raise CliError(f"no MCAP file or bag directory at {src}")
    except FileExistsError as exc:
        raise CliError(str(exc)) from None
    print(recover_text(report), end="")
    return 0
