"""`vuf map SWEEP_DIR [--axes KEY1,KEY2] [--metrics EXPR,...]`: heatmaps of a finished (or
interrupted) sweep's runs over two grid keys, one PNG per scenario and metric, strategies side
by side (see vuf_bringup.sweep.maps)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..sweep.maps import DEFAULT_METRICS, STRATEGY_KEY, draw_maps
from ..sweep.grid import SCENARIO_KEY
from ..sweep.tables import grid_keys, read_records


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep_dir", type=Path, help="output directory of vuf sweep (holds sweep.json)")
    parser.add_argument("--axes", metavar="KEY1,KEY2",
                        help="grid keys on x and y (default: the sweep's two keys other than scenario and strategy)")
    parser.add_argument("--metrics", metavar="EXPR,...",
                        help="metrics keys, flattened or by last part, optionally abs(KEY) "
                             f"(default: those of {', '.join(DEFAULT_METRICS)} the runs have)")
    parser.add_argument("--out", type=Path, help="where the PNGs go (default SWEEP_DIR/maps)")
    parser.set_defaults(func=main)


def main(args) -> int:
    if args.axes:
        axes = tuple(k.strip() for k in args.axes.split(","))
    else:
        keys = [k for k in grid_keys(read_records(args.sweep_dir)) if k not in (SCENARIO_KEY, STRATEGY_KEY)]
        if len(keys) != 2:
            raise ValueError(f"the sweep's grid keys are {keys}: name two with --axes KEY1,KEY2")
        axes = tuple(keys)
    for path in draw_maps(args.sweep_dir, axes, args.metrics, args.out):
        print(f"map {path}")
    return 0
