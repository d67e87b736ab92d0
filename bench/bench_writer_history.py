"""What a starved reader costs a publisher: writer-side memory behind a stalled reliable reader.

arm_sim publishes six topics at the step rate with the graph's QoS (reliable, keep-last 20,000:
vuf_msgs_py.topics.RELIABLE). A reliable writer keeps every sample its readers have not yet
acknowledged, so when the recorder is starved of CPU (an overloaded machine, issue 17) the
samples queue in arm_sim. This bench asks whether that growth is bounded (a full history, then
flat) or a leak: one process publishes arm_sim's six topics round after round; a second process
subscribes to them with the same QoS and is then frozen with SIGSTOP (the harshest starvation:
no DDS thread of it runs, so nothing is acknowledged). The publisher's RSS is sampled every
--every rounds. One JSON line; the reader is resumed, killed and reaped at the end.

    python bench/bench_writer_history.py [--rounds 30000] [--every 1000]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import time


def _rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def _arm_topics():
    from vuf_msgs_py import topics

    return [t.name for t in topics.TOPICS.values() if t.publisher == "arm_sim" and t.qos.depth > 1]


def reader() -> None:
    """Subscribe to arm_sim's topics with the graph's QoS, say so, then spin until killed."""
    import rclpy
    from vuf_msgs_py import topics
    from vuf_msgs_py.qos import qos_for

    rclpy.init()
    node = rclpy.create_node("starved_reader")
    for name in _arm_topics():
        node.create_subscription(topics.message_class(topics.topic(name).type), name, lambda _m: None,
                                 qos_for(name))
    print("ready", flush=True)
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)


def _messages(names):
    from vuf_msgs_py import topics

    msgs = {n: topics.message_class(topics.topic(n).type)() for n in names}
    js = msgs[topics.JOINT_STATES]
    js.name = [f"joint{i}" for i in range(1, 7)]
    js.position, js.velocity, js.effort = [0.1] * 6, [0.0] * 6, [1.0] * 6
    return msgs


def drive(rounds: int, every: int) -> dict:
    import rclpy
    from vuf_bringup.orchestrator import lock_domain
    from vuf_bringup.process import isolated_env
    from vuf_msgs_py import topics
    from vuf_msgs_py.qos import qos_for

    domain_id, _lock = lock_domain()
    env = isolated_env(domain_id)
    child = subprocess.Popen([sys.executable, __file__, "--reader"], env=env, stdout=subprocess.PIPE, text=True)
    try:
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError(f"reader did not start (exit {child.poll()})")
        os.environ.update(env)
        rclpy.init(domain_id=domain_id)
        node = rclpy.create_node("history_writer")
        names = _arm_topics()
        pubs = {n: node.create_publisher(topics.message_class(topics.topic(n).type), n, qos_for(n)) for n in names}
        msgs = _messages(names)
        deadline = time.monotonic() + 60.0
        while any(p.get_subscription_count() == 0 for p in pubs.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("the reader did not match within 60 s")
        os.kill(child.pid, signal.SIGSTOP)
        base = _rss_mb()
        samples = []
        for i in range(1, rounds + 1):
            for name, pub in pubs.items():
                pub.publish(msgs[name])
            if i % every == 0:
                samples.append((i, round(_rss_mb() - base, 2)))
                print(f"round {i}: writer RSS +{samples[-1][1]:.1f} MB", file=sys.stderr, flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    finally:
        os.kill(child.pid, signal.SIGCONT)
        child.kill()
        child.wait()
    growth = [g for _, g in samples]
    plateau_from = next((r for r, g in samples if g >= growth[-1] - 0.5), None)
    return {"bench": "writer_history", "machine": platform.node(), "python": platform.python_version(),
            "topics": names, "depth": topics.RELIABLE.depth, "rounds": rounds, "rss_growth_mb": samples,
            "final_growth_mb": growth[-1], "plateau_from_round": plateau_from,
            "bounded": plateau_from is not None and plateau_from < rounds}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=30000)
    parser.add_argument("--every", type=int, default=1000)
    parser.add_argument("--reader", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.reader:
        reader()
        return 0
    if args.rounds < args.every or args.every <= 0:
        parser.error("--rounds must be >= --every > 0")
    print(json.dumps(drive(args.rounds, args.every)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
