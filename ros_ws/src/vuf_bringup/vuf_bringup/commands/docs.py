"""`vuf docs`: regenerate docs/parameters.md from the parameter declarations and
docs/foxglove/vuf-force.json from the topic and state-layout contract."""
from __future__ import annotations

import argparse
from pathlib import Path

from .. import docs_gen, foxglove_layout


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("docs/parameters.md"), help="parameters file to write")
    parser.add_argument("--layout", type=Path, default=foxglove_layout.PATH, help="Foxglove layout file to write")
    parser.add_argument("--check", action="store_true", help="exit 1 if a file is stale instead of writing it")
    parser.set_defaults(func=main)


def main(args) -> int:
    targets = ((args.out, docs_gen.render, docs_gen.write), (args.layout, foxglove_layout.render, foxglove_layout.write))
    if args.check:
        stale = [path for path, render, _write in targets if (path.read_text() if path.exists() else "") != render()]
        for path, _render, _write in targets:
            print(f"{path} is {'stale: run `vuf docs`' if path in stale else 'current'}")
        return 1 if stale else 0
    for path, _render, write in targets:
        print(f"wrote {write(path)}")
    return 0
