"""Benchmark of the inner loop's own work: one IK call, one joint-PID step, one inner-loop step.

IK: `SOLVER.solve(p, R, q_current)` (closed form, joint ranges, nearest-solution selection and the
FK residual check) on the commanded poses of the default 25 s run, q_current = the previous
solution; the same for the UR5e's damped least squares. PID: `pid.step` with numpy inputs.
Inner loop: `InnerLoop.step` (reference, IK, qd_des, G(q), PID: one compiled call) with q, qd
as tuples, as ik_pid and the core backend read them from the JointState, each arm on its own
path. Budget (DESIGN §10, issue 14): IK <= 5 us, PID <= 5 us. The kernels are compiled (or
loaded from numba's cache) before timing.

Prints one JSON line: medians (and 90th percentiles) over batches of the mean per-call time.

    python bench/bench_ik.py
"""
from __future__ import annotations

import json
import math
import platform
import statistics
import time

import numpy as np

from vuf_controller import pid
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description.urdf import urdf_text
from vuf_controller.reference import ReferenceParams, commanded_pose
from vuf_description import arm

SOLVER = make_ik(RobotModel(urdf_text("kong_huang")))  # the closed form
DLS = make_ik(RobotModel(urdf_text("ur5e")))  # damped least squares (the UR5e's offset wrist)

BATCH = 100
BATCHES = 200


def _per_call_us(fn, args_list) -> dict:
    """Median and p90 over batches of the mean time of one call (us)."""
    n = len(args_list)
    for args in args_list[:BATCH]:  # warm-up
        fn(*args)
    means = []
    for b in range(BATCHES):
        chunk = [args_list[(b * BATCH + i) % n] for i in range(BATCH)]
        t0 = time.perf_counter_ns()
        for args in chunk:
            fn(*args)
        means.append((time.perf_counter_ns() - t0) / BATCH / 1e3)
    means.sort()
    return {"median_us": round(statistics.median(means), 2),
            "p90_us": round(means[int(0.9 * len(means))], 2)}


def _task_path(n: int):
    """(p, R, q_previous) along the default run with a smooth impedance offset."""
    ref = ReferenceParams()
    q_prev = np.array(SOLVER.solve(*commanded_pose(0.0, 0.0, ref), np.zeros(6)).q)
    out = []
    for k in range(n):
        t = 25.0 * k / n
        p, R = commanded_pose(t, 0.01 * (1.0 - math.cos(t)), ref)
        out.append((p, R, q_prev))
        res = SOLVER.solve(p, R, q_prev)
        assert res.ok, res.reason
        q_prev = np.array(res.q)
    return out


def _inner_loop_path(name: str, path):
    """(loop, [(state, inputs, params, dt)]) along `path`, q and qd those of the step before."""
    loop, params, state = InnerLoop.from_urdf(urdf_text(name)), InnerLoopParams(ReferenceParams()), InnerLoopState()
    q, out = None, []
    for k, (p, _R, _q) in enumerate(path):
        t = 25.0 * k / len(path)
        q_meas = q if q is not None else tuple(SOLVER.solve(p, _R, np.zeros(6)).q) if name == "kong_huang" \
            else tuple(DLS.solve(p, _R, np.array(arm(name).start.seed)).q)
        inputs = InnerLoopInputs(t, tuple(v + 1e-5 for v in q_meas), (0.01,) * 6, 0.01 * (1.0 - math.cos(t)))
        out.append((state, inputs, params, 0.002))
        state, o = loop.step(state, inputs, params, 0.002)
        assert o.ik_ok, o.ik_reason
        q = o.q_des
    return loop, out


def main() -> None:
    path = _task_path(2000)
    solver = SOLVER
    ik_solve = _per_call_us(solver.solve, path)
    ik_all = _per_call_us(solver.solve_all, [(p, R) for p, R, _ in path])
    fk = _per_call_us(solver.fk, [(q,) for _, _, q in path])
    # the UR5e on the same path, each call seeded with the previous target (as in ik_pid)
    q_prev, dls_path = np.array(arm("ur5e").start.seed), []
    for p, R, _q in path:
        q_prev = np.array(DLS.solve(p, R, q_prev).q)
        dls_path.append((p, R, q_prev + 1e-5))  # a seed one step's worth away
    dls_solve = _per_call_us(DLS.solve, dls_path)

    params = pid.PIDParams()
    rng = np.random.default_rng(0)
    samples = []
    for _, _, q in path:
        samples.append((q + rng.normal(0, 1e-4, 6), rng.normal(0, 1e-2, 6), q,
                        rng.normal(0, 1e-2, 6), np.array([0.0, 15.0, -22.0, 0.0, 0.0, 0.0])))
    state = pid.PIDState()
    inputs = [(state, pid.PIDInputs(*s), params, 0.002) for s in samples]
    pid_step = _per_call_us(pid.step, inputs)
    pid_with_inputs = _per_call_us(
        lambda s: pid.step(state, pid.PIDInputs(*s), params, 0.002), [(s,) for s in samples])

    inner = {}
    for name in ("kong_huang", "ur5e"):
        loop, steps = _inner_loop_path(name, path)
        inner[name] = _per_call_us(loop.step, steps)

    print(json.dumps({
        "bench": "bench_ik",
        "ik_solve": ik_solve,
        "ik_solve_all": ik_all,
        "fk": fk,
        "dls_solve_ur5e": dls_solve,
        "pid_step": pid_step,
        "pid_inputs_and_step": pid_with_inputs,
        "inner_loop_step": inner,
        "budget_us": {"ik": 5.0, "pid": 5.0},
        "calls_per_figure": BATCH * BATCHES,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }))


if __name__ == "__main__":
    main()
