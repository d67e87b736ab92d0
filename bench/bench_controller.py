"""Bench: one full VUF-MRAIC controller step vs the same fuzzy inference in scikit-fuzzy.

Runs the default `vuf_mraic` controller in closed loop on a 1-D plant (the paper's incline as the
tool sees it: k_e = 320 N/m, surface approaching at 1.8/350 m/s, f_r = 5 N, dt = 2 ms, 25 s,
the tool starting 5 mm short) and times every `strategies.step` call (FC1 + two FC2 + MRAC +
impedance filter + guard + the state and output objects), and, replaying the same steps, the
compiled kernel alone (`controller_kernel.step_kernel`: what is left is the Python wrapper), and
the same loop through `outer_loop.ImpedanceStage.step` (what the node and the core backend run).
Then, on steps sampled from the same run, it does the same fuzzy inference with
skfuzzy.control's ControlSystemSimulation (two FC1 channels and FC2 with both consequents, same
sets, rules and 1001-point grid; FC2 normalised by alpha and beta exactly as ours) and compares
times and outputs.  Targets (DESIGN §10, issue 14): median <= 5 us, wrapper included, and
>= 2000x faster than skfuzzy, ratio from the same run.

    python bench/bench_controller.py [--samples 100] [--profile]

Prints one JSON line on stdout.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "vuf_controller"))

from vuf_controller import strategies  # noqa: E402
from vuf_controller.outer_loop import ImpedanceStage  # noqa: E402
from vuf_controller.params import ControllerParams  # noqa: E402
try:
    from vuf_controller import controller_kernel  # noqa: E402
except ImportError:   # the pure-Python step (before issue 14): no kernel to time alone
    controller_kernel = None
from vuf_controller.rulebase import load_rule_base  # noqa: E402
from vuf_controller.strategies import ControllerInputs, initial_state, step  # noqa: E402
from vuf_skfuzzy_ref import Fc1Control, Fc2Control  # noqa: E402

DT = 0.002
DURATION = 25.0
K_E, X_E0, V_E, GAP = 320.0, 0.4, -1.8 / 350.0, 0.005


def closed_loop(params: ControllerParams):
    """One closed-loop run, each step timed on its own; returns (times_s, inputs, outputs)."""
    state = initial_state(params)
    x_r = X_E0 - GAP
    x = x_r
    clock = time.perf_counter
    times, inputs, outputs = [], [], []
    for i in range(int(round(DURATION / DT))):
        inp = ControllerInputs(max(0.0, K_E * (x - (X_E0 + V_E * i * DT))))
        t0 = clock()
        state, out = step(state, inp, params, DT)
        times.append(clock() - t0)
        inputs.append(inp)
        outputs.append(out)
        x = x_r + out.delta_x
    return times, inputs, outputs


def stage_closed_loop(params: ControllerParams):
    """The same loop through `ImpedanceStage.step` (screening, F/T compensation, safety, the
    strategy step), as the node and the core backend run it; times (s) after the start-up zeroing."""
    stage = ImpedanceStage(params)
    x_r = X_E0 - GAP
    x = x_r
    rotation = np.eye(3)
    clock = time.perf_counter
    times = []
    for i in range(int(round(DURATION / DT))):
        f = max(0.0, K_E * (x - (X_E0 + V_E * i * DT)))
        t0 = clock()
        values = stage.step((i + 1) * DT, f, DT, [f, 0.0, 0.0, 0.0, 0.0, 0.0], rotation)
        times.append(clock() - t0)
        x = x_r + values["delta_x"]
    return times[100:]


def kernel_alone(params: ControllerParams, inputs, outputs):
    """The kernel's own time per step, replaying the run: step i reads the buffer step i-1 wrote
    (a state and its output share one buffer)."""
    if controller_kernel is None:
        return [float("nan")]
    strategies.prepare(params)
    tab, kernel = strategies._tab, controller_kernel.step_kernel
    buf = np.empty(controller_kernel.NBUF)
    clock = time.perf_counter
    times = []
    for i in range(1, len(inputs)):
        prev, f = outputs[i - 1]._buf, inputs[i].f
        t0 = clock()
        kernel(prev, buf, tab, f, params.f_r, 0.0, inputs[i].x_tool, DT)
        times.append(clock() - t0)
    return times


def skfuzzy_same_inference(params: ControllerParams, outputs, picks):
    """skfuzzy times (s) and the largest output differences (fraction of each output's range)."""
    fc1 = Fc1Control(params.fc1_sigma_in, params.fc1_sigma_out, params.grid_points)
    fc2 = Fc2Control(load_rule_base(params.rule_base), params.grid_points)
    times, diff = [], {"alpha": 0.0, "delta_d": 0.0, "delta_k": 0.0}
    clock = time.perf_counter
    for i in picks:
        o = outputs[i]
        f_ref = max(abs(o.f_r), params.f_ref_min)       # the strategy's relative inputs
        e_n, ec_n = o.e / f_ref, params.fc2_gain_ec * o.ec / f_ref
        x1 = min(abs(e_n) * params.fc1_gain_e, 6.0)
        x2 = min(abs(ec_n) * params.fc1_gain_ec, 6.0)
        t0 = clock()
        alpha = max(fc1(x1), fc1(x2), params.alpha_floor)
        dd, dk = fc2(5.0 * e_n / alpha, 5.0 * ec_n / alpha)
        times.append(clock() - t0)
        diff["alpha"] = max(diff["alpha"], abs(alpha - o.alpha))
        diff["delta_d"] = max(diff["delta_d"], abs(o.beta1 * dd - o.delta_d) / (6.0 * o.beta1))
        diff["delta_k"] = max(diff["delta_k"], abs(o.beta2 * dk - o.delta_k) / (6.0 * o.beta2))
    return times, diff


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100, help="steps re-done in skfuzzy (~70 ms each)")
    parser.add_argument("--repeats", type=int, default=3, help="closed-loop runs timed")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the step to stderr")
    args = parser.parse_args()
    params = ControllerParams().validate()
    closed_loop(params)                                   # warm up: builds FC1/FC2 tables once
    times = []
    for _ in range(args.repeats):
        run_times, inputs, outputs = closed_loop(params)
        times.extend(run_times)
    step_us = np.array(times) * 1e6
    kernel_us = np.array(kernel_alone(params, inputs, outputs)) * 1e6
    stage_us = np.array(stage_closed_loop(params)) * 1e6
    picks = np.linspace(0, len(outputs) - 1, args.samples).astype(int)
    sk_times, diff = skfuzzy_same_inference(params, outputs, picks)
    sk_us = statistics.median(sk_times) * 1e6
    median_us = float(np.median(step_us))
    if args.profile:
        import cProfile
        import pstats
        state = initial_state(params)
        profile = cProfile.Profile()
        profile.enable()
        for inp in inputs:
            state, _ = step(state, inp, params, DT)
        profile.disable()
        pstats.Stats(profile, stream=sys.stderr).sort_stats("tottime").print_stats(12)
    import skfuzzy
    print(json.dumps({
        "bench": "bench_controller",
        "step_median_us": round(median_us, 2),
        "step_p90_us": round(float(np.percentile(step_us, 90)), 2),
        "step_mean_us": round(float(step_us.mean()), 2),
        "steps_timed": int(step_us.size),
        "kernel_median_us": round(float(np.median(kernel_us)), 2),
        "kernel_p90_us": round(float(np.percentile(kernel_us, 90)), 2),
        "impedance_stage_median_us": round(float(np.median(stage_us)), 2),
        "skfuzzy_median_us": round(sk_us, 1),
        "skfuzzy_samples": int(len(sk_times)),
        "speedup": round(sk_us / median_us, 1),
        "max_diff_fraction_of_range": {k: float(f"{v:.3g}") for k, v in diff.items()},
        "final_force_error_N": round(5.0 - float(np.mean([o.f for o in outputs[-2500:]])), 6),
        "target_step_us": 5.0,
        "target_speedup": 2000.0,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "skfuzzy": skfuzzy.__version__,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
