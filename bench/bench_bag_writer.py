"""BagWriter's cost per message from Python: the core backend's ten per-step topics at 500 Hz,
already serialized CDR, written as fast as the writer takes them, three ways:

- mcap_add_message: `mcap.writer.Writer.add_message` per message (what BagWriter called per
  message until it assembled its records itself; its own chunking at --chunk-size);
- write: `BagWriter.write` per message (also the latency of each call: median, p99, max);
- write_steps: `BagWriter.write_steps` per batch of 256 steps (vuf_bringup.step_batch), with a
  /diagnostics report every 500 steps as an extra, as the core backend records.

Each figure is wall time over all the messages of the run, closing the file included (chunk
compression, message indexes, metadata.yaml rewrites), divided by the messages; the median of
--repeat runs. Then `load_series` reads the write_steps bag back. One JSON line.

    python bench/bench_bag_writer.py [--seconds 25] [--chunk-size 1048576] [--compression zstd] [--repeat 3]

Run against another checkout (e.g. the code before a change) with PYTHONPATH pointing at its
ros_ws/src/vuf_bringup; a BagWriter without write_steps reports null for it.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer
from rclpy.serialization import serialize_message

from vuf_bringup.bag import BagWriter, WriterOptions, load_series
from vuf_bringup.step_batch import STEPS_PER_BATCH
from vuf_msgs_py import messages as m
from vuf_msgs_py import state_layout, topics

DT_NS = 2_000_000
DIAGNOSTICS_EVERY = 500  # steps: 1 s, as core_backend.DIAGNOSTICS_EVERY_S
JOINTS = [f"joint_{i}" for i in range(1, 7)]
PER_STEP = (topics.WRENCH, topics.EE_POSE, topics.JOINT_STATES, topics.CLOCK_TOPIC, topics.SURFACE,
            topics.CONTACT_WRENCH, topics.OFFSET, topics.IMPEDANCE_STATE, topics.TORQUE_CMD, topics.REFERENCE_POSE)
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def step_messages(k: int):
    """Serialized messages of one control step, in the core backend's order (real CDR sizes)."""
    t = k * DT_NS
    eye = np.eye(3)
    values = {name: 0.1 * i + 1e-3 * k for i, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
    values["t"] = t * 1e-9
    msgs = {
        topics.WRENCH: m.wrench(t, (5.0 + 1e-3 * k, 0.0, 0.0)),
        topics.EE_POSE: m.pose(t, (0.4, 1e-4 * k, 0.3), eye),
        topics.JOINT_STATES: m.joint_state(t, JOINTS, [0.1 * k] * 6, [0.0] * 6, [1.0] * 6),
        topics.CLOCK_TOPIC: m.clock(t),
        topics.SURFACE: m.point(t, (0.4, 0.0, 0.3)),
        topics.CONTACT_WRENCH: m.wrench(t, (4.0 + 1e-3 * k, 0.0, 0.0)),
        topics.OFFSET: m.vector3(t, (0.001 * k, 0.0, 0.0)),
        topics.IMPEDANCE_STATE: state_layout.to_message(values),
        topics.TORQUE_CMD: m.joint_state(t, JOINTS, effort=[2.0 + k] * 6),
        topics.REFERENCE_POSE: m.pose(t, (0.41, 0.0, 0.3), eye),
    }
    return [serialize_message(msgs[topic]) for topic in PER_STEP]


def traffic(steps: int):
    """(per-step messages, one list per step; the diagnostics extras {step: bytes}); a pool of
    200 distinct steps reused round-robin so that compression sees realistic data."""
    pool = [step_messages(k) for k in range(200)]
    report = serialize_message(m.diagnostic_array(0, [("arm_sim", 0, "ok", {"step": 0, "mode": "core"})]))
    return [pool[k % len(pool)] for k in range(steps)], {k: report for k in range(0, steps, DIAGNOSTICS_EVERY)}


def run_mcap(path: Path, steps, extras, args) -> float:
    with open(path, "wb") as handle:
        writer = Writer(handle, chunk_size=args.chunk_size, compression=COMPRESSION[args.compression],
                        index_types=IndexType.ALL)
        writer.start(profile="ros2", library="bench")
        schema = writer.register_schema(name="raw", encoding="ros2msg", data=b"")
        channels = [writer.register_channel(topic=t, message_encoding="cdr", schema_id=schema)
                    for t in (*PER_STEP, topics.DIAGNOSTICS)]
        add = writer.add_message
        start = time.perf_counter()
        for k, row in enumerate(steps):
            t = k * DT_NS
            for channel, data in zip(channels, row):
                add(channel_id=channel, log_time=t, data=data, publish_time=t)
            if k in extras:
                add(channel_id=channels[-1], log_time=t, data=extras[k], publish_time=t)
        writer.finish()
        return time.perf_counter() - start


def run_write(path: Path, steps, extras, args):
    writer = BagWriter(path, WriterOptions(chunk_size=args.chunk_size, compression=args.compression))
    writer.add_graph_topics()
    write, clock = writer.write, time.perf_counter
    latencies = np.empty(len(steps) * len(PER_STEP))
    i = 0
    start = clock()
    for k, row in enumerate(steps):
        t = k * DT_NS
        for topic, data in zip(PER_STEP, row):
            if topic == topics.OFFSET and k in extras:  # where core_backend inserts the report
                write(topics.DIAGNOSTICS, extras[k], t)
            t0 = clock()
            write(topic, data, t)
            latencies[i] = clock() - t0
            i += 1
    writer.close()
    return clock() - start, latencies, writer


def batches(steps, extras):
    """write_steps' arguments, 256 steps at a time (built before the clock starts)."""
    offset_slot = PER_STEP.index(topics.OFFSET)
    for first in range(0, len(steps), STEPS_PER_BATCH):
        rows = steps[first:first + STEPS_PER_BATCH]
        times = (np.arange(len(rows)) + first) * DT_NS
        messages = [(topic, len(rows[0][s]), b"".join(r[s] for r in rows)) for s, topic in enumerate(PER_STEP)]
        batch_extras = [(k - first, offset_slot, topics.DIAGNOSTICS, extras[k], k * DT_NS)
                        for k in range(first, first + len(rows)) if k in extras]
        yield times, messages, batch_extras


def run_write_steps(path: Path, steps, extras, args):
    if not hasattr(BagWriter, "write_steps"):
        return None, None
    work = list(batches(steps, extras))
    writer = BagWriter(path, WriterOptions(chunk_size=args.chunk_size, compression=args.compression))
    writer.add_graph_topics()
    start = time.perf_counter()
    for times, messages, batch_extras in work:
        writer.write_steps(times, messages, batch_extras)
    writer.close()
    return time.perf_counter() - start, writer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=25.0, help="simulated run length at 500 Hz")
    parser.add_argument("--chunk-size", type=int, default=1 << 20)
    parser.add_argument("--compression", default="zstd", choices=sorted(COMPRESSION))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    steps, extras = traffic(int(round(args.seconds / (DT_NS * 1e-9))))
    n = len(steps) * len(PER_STEP) + len(extras)
    with open("/proc/loadavg") as handle:
        load_before = handle.read().split()[:3]
    runs = {"mcap_add_message": [], "write": [], "write_steps": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            runs["mcap_add_message"].append(run_mcap(Path(tmp) / f"raw{r}.mcap", steps, extras, args))
            elapsed, latencies, plain = run_write(Path(tmp) / f"write{r}" / "bag", steps, extras, args)
            runs["write"].append(elapsed)
            elapsed, batched = run_write_steps(Path(tmp) / f"steps{r}" / "bag", steps, extras, args)
            if batched is not None:
                runs["write_steps"].append(elapsed)
                if batched.mcap_path.read_bytes() != plain.mcap_path.read_bytes():
                    raise AssertionError("write_steps and write made different files")
        size = plain.mcap_path.stat().st_size
        t0 = time.perf_counter()
        series = load_series(plain.path)
        read_s = time.perf_counter() - t0
    if series["t"].size != len(steps):
        raise AssertionError(f"read back {series['t'].size} wrench samples, wrote {len(steps)}")
    with open("/proc/loadavg") as handle:
        load_after = handle.read().split()[:3]
    result = {"bench": "bench_bag_writer", "messages": n, "topics": len(PER_STEP) + 1,
              "chunk_size": args.chunk_size, "compression": args.compression, "repeat": args.repeat}
    for name, times in runs.items():
        result[f"{name}_us_per_msg"] = round(float(np.median(times)) / n * 1e6, 3) if times else None
        result[f"{name}_runs_s"] = [round(t, 3) for t in times]
    result.update({
        "write_us_median": round(float(np.median(latencies)) * 1e6, 2),
        "write_us_p99": round(float(np.percentile(latencies, 99)) * 1e6, 2),
        "write_us_max": round(float(np.max(latencies)) * 1e6, 1),
        "file_bytes": size, "bytes_per_msg": round(size / n, 1),
        "load_series_msgs_per_s": round(n / read_s),
        "loadavg_before": load_before, "loadavg_after": load_after,
        "python": platform.python_version(), "numpy": np.__version__,
    })
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
