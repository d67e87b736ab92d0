"""Real-time mode: arm_sim steps on a wall timer at 1/dt (500 Hz and 1 kHz). Measures the share
of steps whose torque arrived before the next tick (arm_sim's own count, from its final
diagnostics in the bag), the wrench → torque latency seen by an observer node (time between
the arrival of the wrench stamped t_k and of the torque stamped t_k, p50/p99), and the
recorder's losses on the topics arm_sim publishes once per step. One JSON line per rate.

    python bench/bench_realtime.py [--duration 10] [--rates 500,1000]
"""
import argparse
import json
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.orchestrator import GraphRun, lock_domain
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

ARM_SIM_TOPICS = (topics.WRENCH, topics.JOINT_STATES, topics.CLOCK_TOPIC, topics.EE_POSE, topics.SURFACE)


def observe(domain_id: int, stop: threading.Event, arrivals: dict) -> None:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("bench_observer", context=context)
    wrench, torque = arrivals["wrench"], arrivals["torque"]
    node.create_subscription(WrenchStamped, topics.WRENCH,
                             lambda m: wrench.setdefault(messages.stamp_ns(m.header.stamp), time.monotonic_ns()),
                             qos_for(topics.WRENCH))
    node.create_subscription(JointState, topics.TORQUE_CMD,
                             lambda m: torque.setdefault(messages.stamp_ns(m.header.stamp), time.monotonic_ns()),
                             qos_for(topics.TORQUE_CMD))
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()


def bench(rate: int, duration: float) -> dict:
    dt = 1.0 / rate
    sc = scenarios.load("incline", [f"dt={dt}", "mode=realtime"], duration=duration)
    domain_id, lock = lock_domain()
    arrivals = {"wrench": {}, "torque": {}}
    stop = threading.Event()
    thread = threading.Thread(target=observe, args=(domain_id, stop, arrivals), daemon=True)
    thread.start()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            result = GraphRun(sc, Path(tmp), domain_id=domain_id).run()
            counts, last_diag = {}, None
            for msg in BagReader(result.bag_dir).messages(decode=True):
                counts[msg.topic] = counts.get(msg.topic, 0) + 1
                if msg.topic == topics.DIAGNOSTICS:
                    last_diag = msg.decoded
    finally:
        stop.set()
        thread.join(timeout=5)
        lock.close()
    values = {kv.key: kv.value for kv in last_diag.status[0].values}
    steps = int(values["step"])
    in_time = int(values["in_time"])
    lat = np.array([arrivals["torque"][s] - w for s, w in arrivals["wrench"].items() if s in arrivals["torque"]]) / 1e6
    return {"bench": "realtime", "rate_hz": rate, "sim_s": duration, "steps": steps,
            "in_time_share": round(in_time / max(steps - 1, 1), 5), "missed_commands": int(values["missed_commands"]),
            "latency_ms_p50": round(float(np.percentile(lat, 50)), 3) if lat.size else None,
            "latency_ms_p99": round(float(np.percentile(lat, 99)), 3) if lat.size else None,
            "latency_samples": int(lat.size),
            "recorded": {t: counts.get(t, 0) for t in ARM_SIM_TOPICS},
            "recorder_lost": {t: steps - counts.get(t, 0) for t in ARM_SIM_TOPICS},
            "targets": {"in_time_share": 0.999, "latency_ms_p99": 1.0, "recorder_lost": 0}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rates", default="500,1000")
    args = parser.parse_args()
    for rate in (int(r) for r in args.rates.split(",")):
        print(json.dumps(bench(rate, args.duration)), flush=True)


if __name__ == "__main__":
    main()
