"""`vuf paper --out DIR`: reproduce the paper's Section 5 and check each claim."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis.paper_figures import paper_figures
from ..paper import check_claims, run_all, write_report
from ..runner import BACKENDS


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/paper"), help="output directory (default out/paper)")
    parser.add_argument("--backend", choices=BACKENDS, default="core",
                        help="core (default: the same objects in-process, equal to the graph's traces) or ros")
    parser.add_argument("--workers", type=int, default=0, help="parallel runs (default: one per core)")
    parser.add_argument("--duration", type=float, help="override the 25 s sim duration (for a quick look)")
    parser.set_defaults(func=main)


def main(args) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    results = run_all(args.out, args.backend, args.workers, args.duration)
    figures = paper_figures(results, args.out)
    report = write_report(results, args.out, figures, args.backend)
    claims = check_claims(results)
    for c in claims:
        print(f"{'PASS' if c.passed else 'FAIL'}  {c.text}: {c.numbers}")
    print(f"report {report}")
    return 0 if all(c.passed for c in claims) else 1
