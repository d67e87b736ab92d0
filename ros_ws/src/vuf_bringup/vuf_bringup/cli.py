"""The `vuf` command line: run, compare, paper, sweep, map, tune; topic, node, param, service, interface and bag verbs.

Each verb group lives in its own module under `vuf_bringup.commands` and registers its
subcommands here; the topic/node/param/bag verbs mirror ros2cli's verbs, flags and output
formats so that users of `ros2 topic echo` or `ros2 param set` feel at home on machines
without ros2cli.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import List, Optional

# (verb, module under vuf_bringup.commands, one-line help)
VERBS = (
    ("run", "run", "run one scenario through the node graph or the core backend"),
    ("compare", "compare", "run one scenario with several strategies and overlay the results"),
    ("paper", "paper", "reproduce the paper's Section 5 (plane, incline, sine)"),
    ("sweep", "sweep", "run scenarios over a grid of parameter values (Dask), resumable, with maps"),
    ("map", "map", "heatmaps of a sweep's metrics over two grid keys, strategies side by side"),
    ("tune", "tune", "tune scenario parameters with Optuna on the sweep engine"),
    ("topic", "topic", "list, echo, measure and inspect topics (like ros2 topic)"),
    ("node", "node", "list nodes and show what one offers (like ros2 node)"),
    ("service", "service", "list and call services (like ros2 service)"),
    ("interface", "interface", "show message and service definitions (like ros2 interface)"),
    ("param", "param", "list, get, set, dump and load parameters (like ros2 param)"),
    ("bag", "bag", "info, play, plot, metrics and recover bags (like ros2 bag)"),
    ("docs", "docs", "regenerate docs/parameters.md and the Foxglove layout docs/foxglove/vuf-force.json"),
)


def build_parser(verb: Optional[str] = None) -> argparse.ArgumentParser:
    """The parser; only the chosen verb's module is imported (so `vuf topic echo` does not load
    matplotlib and Pinocchio, and one broken verb cannot break the others)."""
    parser = argparse.ArgumentParser(prog="vuf", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for name, module_name, help_text in VERBS:
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name != verb:
            continue
        try:
            module = importlib.import_module(f"vuf_bringup.commands.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"vuf_bringup.commands.{module_name}":
                raise
            p.set_defaults(func=_not_yet(name))
            continue
        module.register(p)
    return parser


def _not_yet(verb: str):
    def run(_args) -> int:
        print(f"vuf {verb}: not implemented yet in this version of vuf-force", file=sys.stderr)
        return 3
    return run


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    verb = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(verb if verb in {v for v, _m, _h in VERBS} else None)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (ValueError, FileNotFoundError, FileExistsError, KeyError, TimeoutError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"vuf {args.verb}: error: {message}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a node died, a run failed: say which and why
        print(f"vuf {args.verb}: failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
