"""Real-time mode: arm_sim steps on a wall timer at 1/dt (500 Hz and 1 kHz). Measures the share
of steps whose torque arrived before the next tick and the wrench → torque latency (from the
publish of the wrench stamped t_k to the arrival of the torque stamped t_k, p50/p99), both
arm_sim's own measurements from its final diagnostics in the bag; the recorder's losses on the
topics arm_sim publishes once per step; and each node's CPU per step (from /proc, second half
of the run); arm_sim's protective stops and overloaded 1 s windows, and the peak contact force
and fastest joint (against its velocity limit) from the bag. One JSON line per rate.

    python bench/bench_realtime.py [--duration 10] [--rates 500,1000] [--busy-loops 3]

--busy-loops N starts N `while True: pass` processes for the run (stopped by pid after it): the
overloaded machine of DESIGN §10. Run the bench under `setpriv --bounding-set=-sys_nice` to
refuse SCHED_FIFO, as for a user without CAP_SYS_NICE.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


from vuf_bringup import scenario as scenarios
from vuf_description.arms import DEFAULT_ARM
from vuf_bringup.analysis.metrics import compute_metrics, peak_metrics
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.bag.series import load_series
from vuf_bringup.orchestrator import GraphRun, lock_domain
from vuf_msgs_py import topics

ARM_SIM_TOPICS = (topics.WRENCH, topics.JOINT_STATES, topics.CLOCK_TOPIC, topics.EE_POSE, topics.SURFACE)


def sample_cpu(graph: GraphRun, stop: threading.Event, cpu: dict) -> None:
    """(wall time, CPU seconds user + system) of each node process every 0.2 s while it lives."""
    tick = os.sysconf("SC_CLK_TCK")
    while not stop.is_set():
        for name, proc in list(graph.processes.items()):
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rpartition(")")[2].split()
            except OSError:
                continue  # already gone
            cpu.setdefault(name, []).append((time.monotonic(), (int(fields[11]) + int(fields[12])) / tick))
        time.sleep(0.2)  # sampling period of the CPU counters, not a synchronisation


def cpu_ms_per_step(series: list, dt: float) -> float:
    """CPU per step in the second half of the process's life (start-up imports excluded)."""
    t_end = series[-1][0]
    half = [(t, c) for t, c in series if t >= t_end - (t_end - series[0][0]) / 2]
    if len(half) < 2 or half[-1][0] <= half[0][0]:
        return float("nan")
    return round((half[-1][1] - half[0][1]) / (half[-1][0] - half[0][0]) * dt * 1e3, 3)


def bench(rate: int, duration: float, busy_loops: int = 0) -> dict:
    dt = 1.0 / rate
    sc = scenarios.load("incline", [f"dt={dt}", "mode=realtime"], duration=duration)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy_loops)]
    domain_id, lock = lock_domain()
    stop = threading.Event()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            graph = GraphRun(sc, Path(tmp), domain_id=domain_id)
            cpu: dict = {}
            sampler = threading.Thread(target=sample_cpu, args=(graph, stop, cpu), daemon=True)
            sampler.start()
            result = graph.run()
            counts, last_diag = {}, None
            for msg in BagReader(result.bag_dir).messages(decode=True):
                counts[msg.topic] = counts.get(msg.topic, 0) + 1
                if msg.topic == topics.DIAGNOSTICS:
                    arm_sim = [st for st in msg.decoded.status if st.name == "arm_sim"]
                    last_diag = arm_sim[0] if arm_sim else last_diag  # the nodes share /diagnostics
            bag_series = load_series(result.bag_dir)
            peaks = peak_metrics(bag_series, DEFAULT_ARM.velocity_limits)
            peaks["peak_force_N"] = compute_metrics(bag_series, sc.task.f_r)["force"]["peak_force_N"]  # measured
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
        stop.set()
        lock.close()
    sampler.join(timeout=5)
    values = {kv.key: kv.value for kv in last_diag.values}
    steps = int(values["step"])
    in_time = int(values["in_time"])
    return {"bench": "realtime", "rate_hz": rate, "sim_s": duration, "steps": steps,
            "in_time_share": round(in_time / max(steps, 1), 5), "missed_commands": int(values["missed_commands"]),
            "overrun_steps": int(values["overrun_steps"]), "busy_loops": busy_loops,
            "scheduling": values["scheduling"], "protective_stops": int(values["protective_stops"]),
            "protective_stop": values["protective_stop"], "overloaded_windows": int(values["overloaded_windows"]),
            "windows": int(values["windows"]), "worst_window_in_time": float(values["worst_window_in_time"]),
            "peak_force_N": peaks["peak_force_N"], "peak_joint_speed": peaks["peak_joint_speed"],
            "latency_ms_p50": _number(values["latency_p50_ms"]), "latency_ms_p99": _number(values["latency_p99_ms"]),
            "latency_samples": int(values["latency_samples"]),
            "cpu_ms_per_step": {name: cpu_ms_per_step(series, dt) for name, series in sorted(cpu.items())},
            "recorded": {t: counts.get(t, 0) for t in ARM_SIM_TOPICS},
            "recorder_lost": {t: steps - counts.get(t, 0) for t in ARM_SIM_TOPICS},
            "targets": {"in_time_share": 0.999, "latency_ms_p99": 1.0, "recorder_lost": 0}}


def _number(text: str):
    return None if text == "none" else float(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rates", default="500,1000")
    parser.add_argument("--busy-loops", type=int, default=0, help="busy-loop processes beside the run")
    args = parser.parse_args()
    for rate in (int(r) for r in args.rates.split(",")):
        print(json.dumps(bench(rate, args.duration, args.busy_loops)), flush=True)


if __name__ == "__main__":
    main()
