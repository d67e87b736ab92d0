"""`vuf docs`: regenerate docs/parameters.md from the parameter declarations."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..docs_gen import render, write


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("docs/parameters.md"), help="file to write")
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is stale instead of writing it")
    parser.set_defaults(func=main)


def main(args) -> int:
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != render():
            print(f"{args.out} is stale: run `vuf docs`")
            return 1
        print(f"{args.out} is current")
        return 0
    print(f"wrote {write(args.out)}")
    return 0
