"""BagWriter throughput from Python: every graph topic at 500 Hz-like mix, as many messages as it
can take. Prints one JSON line: sustained msgs/s, per-write latency percentiles, and the
read-back rate of load_series.

    python bench/bench_bag_writer.py [--seconds 10] [--chunk-size 1048576] [--compression zstd]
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
from rclpy.serialization import serialize_message

from vuf_bringup.bag import BagWriter, WriterOptions, load_series
from vuf_msgs_py import messages as m
from vuf_msgs_py import state_layout

TARGET = 6000.0
DT_NS = 2_000_000
JOINTS = [f"joint_{i}" for i in range(1, 7)]
PER_STEP = ("/clock", "/joint_states", "/ft_sensor/wrench", "/ee_pose", "/environment/surface",
            "/impedance/offset", "/impedance/state", "/reference/pose", "/joint_torque_cmd")


def step_messages(k: int):
    """Serialized messages of one control step (CDR sizes as in a real run)."""
    t = k * DT_NS
    eye = np.eye(3)
    values = {name: 0.1 * i for i, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
    values["t"] = t * 1e-9
    msgs = {
        "/clock": m.clock(t),
        "/joint_states": m.joint_state(t, JOINTS, [0.1] * 6, [0.0] * 6, [1.0] * 6),
        "/ft_sensor/wrench": m.wrench(t, (5.0, 0.0, 0.0)),
        "/ee_pose": m.pose(t, (0.4, 0.0, 0.3), eye),
        "/environment/surface": m.point(t, (0.4, 0.0, 0.3)),
        "/impedance/offset": m.vector3(t, (0.001, 0.0, 0.0)),
        "/impedance/state": state_layout.to_message(values),
        "/reference/pose": m.pose(t, (0.41, 0.0, 0.3), eye),
        "/joint_torque_cmd": m.joint_state(t, JOINTS, effort=[2.0] * 6),
    }
    return [(topic, serialize_message(msgs[topic]), t) for topic in PER_STEP]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated run length at 500 Hz")
    parser.add_argument("--chunk-size", type=int, default=1 << 20)
    parser.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    args = parser.parse_args()
    steps = int(args.seconds / (DT_NS * 1e-9))
    # A pool of distinct payloads so compression sees realistic data, reused round-robin.
    pool = [step_messages(k) for k in range(200)]
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bench"
        latencies = np.empty(steps * len(PER_STEP))
        writer = BagWriter(bag, WriterOptions(chunk_size=args.chunk_size, compression=args.compression))
        writer.add_graph_topics()
        i = 0
        start = time.perf_counter()
        for k in range(steps):
            t_ns = k * DT_NS
            for topic, data, _ in pool[k % len(pool)]:
                t0 = time.perf_counter()
                writer.write(topic, data, t_ns, t_ns)
                latencies[i] = time.perf_counter() - t0
                i += 1
        writer.close()
        elapsed = time.perf_counter() - start
        size = writer.mcap_path.stat().st_size
        t0 = time.perf_counter()
        series = load_series(bag)
        read_s = time.perf_counter() - t0
    n = i
    rate = n / elapsed
    result = {
        "bench": "bench_bag_writer",
        "messages": n,
        "topics": len(PER_STEP),
        "chunk_size": args.chunk_size,
        "compression": args.compression,
        "write_msgs_per_s": round(rate),
        "target_msgs_per_s": TARGET,
        "headroom_x": round(rate / TARGET, 2),
        "cpu_share_at_target": round(TARGET / rate, 3),
        "write_us_median": round(float(np.median(latencies[:n])) * 1e6, 2),
        "write_us_p99": round(float(np.percentile(latencies[:n], 99)) * 1e6, 2),
        "write_us_max": round(float(np.max(latencies[:n])) * 1e6, 1),
        "file_bytes": size,
        "bytes_per_msg": round(size / n, 1),
        "load_series_msgs_per_s": round(n / read_s),
        "load_series_samples": int(series["t"].size),
        "python": platform.python_version(),
    }
    assert series["t"].size == steps, "read back fewer wrench samples than written"
    print(json.dumps(result))


if __name__ == "__main__":
    sys.exit(main())
