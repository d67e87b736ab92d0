"""Reading a run's bag back: `load_series` and the message iteration against mcap's own reader.

A core-backend run (default: incline, VUF-MRAIC, 25 s: ~125,000 messages) is recorded once; then
each figure is the best of `--repeat` reads of that bag. One JSON line.

    python bench/bench_bag_read.py [--scenario incline] [--duration 25] [--repeat 3]
"""
import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from mcap.reader import SeekingReader

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag import series
from vuf_bringup.bag.reader import BagReader, bag_files
from vuf_bringup.core_backend import run_core


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def count(iterable) -> int:
    return sum(1 for _ in iterable)


def mcap_iter(path: Path, ordered: bool) -> int:
    with path.open("rb") as handle:
        return count(SeekingReader(handle).iter_messages(log_time_order=ordered))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="incline")
    parser.add_argument("--duration", type=float, default=25.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sc = scenarios.load(args.scenario, strategy="vuf_mraic", duration=args.duration)
        bag = run_core(sc, Path(tmp)).bag_dir
        (mcap,) = bag_files(bag)
        messages = count(BagReader(bag).raw_messages(ordered=False))
        out = {"bench": "bag_read", "scenario": args.scenario, "sim_s": args.duration, "messages": messages,
               "mcap_bytes": mcap.stat().st_size, "machine": platform.node(), "python": platform.python_version(),
               "load_avg_1min": round(os.getloadavg()[0], 2)}
        out["mcap_reader_file_order_s"] = best(lambda: mcap_iter(mcap, False), args.repeat)
        out["mcap_reader_log_time_order_s"] = best(lambda: mcap_iter(mcap, True), args.repeat)
        out["ours_file_order_s"] = best(lambda: count(BagReader(bag).raw_messages(ordered=False)), args.repeat)
        out["ours_log_time_order_s"] = best(lambda: count(BagReader(bag).raw_messages(ordered=True)), args.repeat)
        out["load_series_s"] = best(lambda: series.load_series(bag), args.repeat)
        out = {k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}
        print(json.dumps(out))


if __name__ == "__main__":
    main()
