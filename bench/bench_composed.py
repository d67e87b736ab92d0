"""The graph's four nodes composed in one process, timed from inside it (`vuf run --composed` runs
them in `vuf_container`; this bench times the loop alone and the process's CPU per step).

The node graph in lockstep is CPU-bound on rclpy's and Fast DDS's hand-over of each message
between processes (~85 us of the reader's CPU and ~88 us of the writer's per message on the
2-core VM; docs/benchmarks.md, bench_loop_rtf). This bench runs the same node classes
(`vuf_bringup.container.node_factories`, in the orchestrator's order) with its parameters in
one process and one EventsExecutor, as ROS 2's manual composition does, so every
message is delivered within the process. It reports the lockstep loop's RTF, the RTF all in
(imports excluded; rclpy.init, the nodes' set-up, the drain and the bag's close included) and
whether every stepped topic's messages equal a core run's, byte for byte with their log times.

    python bench/bench_composed.py [--duration 25] [--set mode=realtime --set dt=0.001]

In real-time mode (`--set mode=realtime`) the bags cannot equal a core run's (which steps land in
time is the machine's); the bench then reports arm_sim's own counts (in time, missed, the
wrench -> torque latency) and the process's CPU per step instead.

The process has no orchestrator beside it, so arm_sim waits for one reader of /diagnostics (the
recorder), not two. One JSON line.
"""
import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.experimental import EventsExecutor

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.core_backend import run_core
from vuf_bringup.domain import lock_free_domain
from vuf_bringup.container import node_factories
from vuf_bringup.orchestrator import NODES, STEPPED_TOPICS, node_environment, node_parameters, write_params_files
from vuf_msgs_py import jit, topics
from vuf_msgs_py.runtime import CHECK_S, Slices


def composed_run(sc, out: Path, domain_id: int) -> dict:
    params = node_parameters(sc, out / "bag")
    params["arm_sim"]["wait_for_matches"] = [m.replace(f"{topics.DIAGNOSTICS}=2", f"{topics.DIAGNOSTICS}=1")
                                             for m in params["arm_sim"]["wait_for_matches"]]
    files = write_params_files(params, out / "params")
    args = ["bench_composed", "--ros-args"] + [a for n in NODES for a in ("--params-file", str(files[n]))]
    os.environ.update(node_environment(sc, dict(os.environ)))  # real time: asynchronous publication unless set
    start = time.monotonic()
    rclpy.init(args=args, domain_id=domain_id)  # the nodes take the default context
    nodes = []
    try:
        for factory in node_factories(list(NODES)):  # the container's classes, arm_sim last
            nodes.append(factory())
        if sc.run.mode == "realtime":  # as the orchestrator sets preload_kernels
            jit.warm()
        arm = nodes[-1]
        slices = Slices(nodes[0], CHECK_S)  # as run_nodes spins the container
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        stepping, cpu = time.monotonic(), _cpu_s()
        while not arm.finished:
            slices.spin(executor)
        stepped, cpu = time.monotonic(), _cpu_s() - cpu
        recorder = nodes[0]
        deadline = time.monotonic() + 30.0
        while not all(recorder.writer.counts.get(t, 0) >= sc.steps for t in STEPPED_TOPICS):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the recorder holds {recorder.writer.counts} after 30 s")
            executor.spin_once(timeout_sec=0.05)
        recorder.close()
        end = time.monotonic()
        return {"loop_s": round(stepped - stepping, 3), "all_in_s": round(end - start, 3),
                "cpu_ms_per_step": round(cpu / sc.steps * 1e3, 3), "misses": arm.sim.misses,
                "in_time_share": round(arm.in_time / max(arm.sim.k, 1), 4), **arm.latency.summary_ms(),
                "counts": recorder.writer.counts}
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)  # every thread of the process
    return usage.ru_utime + usage.ru_stime


def same_messages(a: Path, b: Path) -> dict:
    """Per stepped topic: do the two bags hold the same (log time, bytes) in the same order?"""
    def read(bag):
        return {t: [(m.log_time_ns, bytes(m.raw)) for m in BagReader(bag).messages([t])] for t in STEPPED_TOPICS}
    left, right = read(a), read(b)
    return {t: left[t] == right[t] and len(left[t]) > 0 for t in STEPPED_TOPICS}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="incline")
    parser.add_argument("--strategy", default="vuf_mraic")
    parser.add_argument("--duration", type=float, default=25.0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario overrides")
    args = parser.parse_args()
    sc = scenarios.load(args.scenario, args.set, strategy=args.strategy, duration=args.duration)
    lockstep = sc.run.mode == "lockstep"
    domain = lock_free_domain()
    with tempfile.TemporaryDirectory() as tmp:
        composed = composed_run(sc, Path(tmp) / "composed", domain.id)
        equal = {}
        if lockstep:
            core = run_core(sc, Path(tmp) / "core")
            equal = same_messages(core.bag_dir, Path(tmp) / "composed" / "bag")
    domain.lock.close()
    out = {"bench": "composed", "scenario": sc.name, "strategy": args.strategy, "sim_s": args.duration,
           "mode": sc.run.mode, "dt": sc.run.dt, "overrides": args.set,
           "machine": platform.node(), "python": platform.python_version(),
           "loop_rtf": round(args.duration / composed["loop_s"], 3),
           "all_in_rtf": round(args.duration / composed["all_in_s"], 3), **composed,
           "equal_to_core": equal, "targets": {"ros_rtf": 2}}
    print(json.dumps(out))
    return 0 if not lockstep or (all(equal.values()) and composed["misses"] == 0) else 1


if __name__ == "__main__":
    sys.exit(main())
