"""Benchmark of the plant: one control period of physics (all substeps, contact, friction,
sensor, outputs), i.e. one `Plant.step` at dt = 2 ms.

Scenario: the task regime. The arm starts at the DESIGN §4 start pose and a joint PD with
gravity feed-forward (computed outside the timed region) presses the tool ~1.5 cm into the
default incline (k_e = 320 N/m, f ≈ 5 N) while sliding along +y at 0.02 m/s. Default
PlantParams (rk4, friction on, ideal sensor); the other integrators run the same closed loop
for comparison. Target (DESIGN §10, issue 14): plant step median <= 20 us.

Prints one JSON line: median and 90th percentile of the per-step time over the run.
`--accuracy` instead prints the force error of each integrator on the same closed loop
against a converged reference without operator splitting (RK4 at dt/32 with the joint
friction inside the ODE), on the incline (k_e = 320) and on a stiff plane (k_e = 5e4).

    python bench/bench_physics.py [--accuracy]
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin

from vuf_arm_sim.environment import EnvironmentParams, normal_force
from vuf_arm_sim.plant import INTEGRATORS, Plant, PlantParams
from vuf_arm_sim.simulation import DEFAULT_INITIAL_POSITIONS

DT = 0.002
STEPS = 2500  # 5 s of sim time
KP = np.array([800.0, 800.0, 600.0, 100.0, 100.0, 40.0])
KD = np.array([20.0, 20.0, 15.0, 2.0, 2.0, 0.5])
BUDGET_US = 20.0  # DESIGN §10


def _run(plant: Plant, params: PlantParams) -> dict:
    """The task run in closed loop; only `plant.step` is timed."""
    dyn = plant.dynamics
    q0 = np.array(DEFAULT_INITIAL_POSITIONS)
    J_inv = np.linalg.inv(dyn.tool_jacobian(q0))
    state = plant.initial_state(q0, params)
    times, forces, substeps = [], [], 0
    for k in range(STEPS):
        tau = _pd_torque(dyn, q0, J_inv, k, state.q, state.qd)
        t0 = time.perf_counter_ns()
        state, out = plant.step(state, tau, params, DT)
        times.append((time.perf_counter_ns() - t0) / 1e3)
        forces.append(out.f)
        substeps += out.substeps
    times = sorted(times[50:])  # after warm-up
    return {"median_us": round(statistics.median(times), 1),
            "p90_us": round(times[int(0.9 * len(times))], 1),
            "mean_substeps": round(substeps / STEPS, 3),
            "mean_force_N": round(float(np.mean(forces[STEPS // 2:])), 4)}


def _pd_torque(dyn, q0, J_inv, k, q, qd):
    target = q0 + J_inv @ np.array([0.02, 0.02 * k * DT, 0.0, 0.0, 0.0, 0.0])
    return dyn.gravity(q) + KP * (target - q) - KD * qd


def _reference_forces(plant: Plant, env: EnvironmentParams, seconds: float, nsub: int = 32):
    """Contact force of the closed loop integrated by plain RK4 at dt/nsub with friction and
    contact inside one ODE (no splitting, no adaptive logic): the accuracy reference."""
    dyn = plant.dynamics
    model, data, fid = dyn.model, dyn.data, dyn.tool_frame_id
    fr = dyn.arm.friction
    b, fc, vs = np.array(fr.viscous), np.array(fr.coulomb), fr.v_smooth
    q0 = np.array(DEFAULT_INITIAL_POSITIONS)
    J_inv = np.linalg.inv(dyn.tool_jacobian(q0))

    def accel(q, qd, t, tau):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        x, y, _ = data.oMf[fid].translation
        f = normal_force(env, x, y, 0.0, 0.0, t)
        return pin.aba(model, data, q, qd, tau - f * J[0] - b * qd - fc * np.tanh(qd / vs))

    q, qd, forces, h = q0.copy(), np.zeros(6), [], DT / nsub
    for k in range(int(round(seconds / DT))):
        tau, t = _pd_torque(dyn, q0, J_inv, k, q, qd), k * DT
        for i in range(nsub):
            s = t + i * h
            a1 = accel(q, qd, s, tau)
            a2 = accel(q + 0.5 * h * qd, qd + 0.5 * h * a1, s + 0.5 * h, tau)
            a3 = accel(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, s + 0.5 * h, tau)
            a4 = accel(q + h * (qd + 0.5 * h * a2), qd + h * a3, s + h, tau)
            q = q + h * qd + h * h / 6.0 * (a1 + a2 + a3)
            qd = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        x, y, _ = dyn.tool_pose(q)[0]
        forces.append(normal_force(env, x, y, 0.0, 0.0, t + DT))
    return np.array(forces)


def accuracy(seconds: float = 5.0) -> dict:
    plant = Plant()
    dyn = plant.dynamics
    q0 = np.array(DEFAULT_INITIAL_POSITIONS)
    J_inv = np.linalg.inv(dyn.tool_jacobian(q0))
    out = {}
    for name, env in (("incline_k320", EnvironmentParams(surface="incline")),
                      ("plane_k5e4", EnvironmentParams(k_e=5e4))):
        ref = _reference_forces(plant, env, seconds)
        row = {"reference_peak_N": round(float(ref.max()), 3)}
        for integrator in INTEGRATORS:
            params = PlantParams(integrator=integrator, environment=env)
            state, forces = plant.initial_state(q0, params), []
            for k in range(len(ref)):
                tau = _pd_torque(dyn, q0, J_inv, k, state.q, state.qd)
                state, o = plant.step(state, tau, params, DT)
                forces.append(o.f)
            err = np.abs(np.array(forces) - ref)
            row[integrator] = {"max_err_N": float(f"{err.max():.3g}"),
                               "last_second_max_err_N": float(f"{err[-500:].max():.3g}")}
        out[name] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--accuracy", action="store_true", help="force error vs a converged reference")
    if parser.parse_args().accuracy:
        print(json.dumps({"bench": "bench_physics", "what": "force error vs unsplit RK4 at dt/32",
                          "seconds": 5.0, **accuracy()}))
        return
    plant = Plant()
    params = PlantParams(environment=EnvironmentParams(surface="incline"))
    results = {name: _run(plant, replace(params, integrator=name)) for name in INTEGRATORS}
    default = results[params.integrator]
    print(json.dumps({
        "bench": "bench_physics",
        "what": "Plant.step, one 2 ms period (all substeps), pressed sliding on the incline",
        "integrator": params.integrator,
        "median_us": default["median_us"],
        "p90_us": default["p90_us"],
        "budget_us": BUDGET_US,
        "within_budget": default["median_us"] <= BUDGET_US,
        "by_integrator": results,
        "steps": STEPS,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
    }))


if __name__ == "__main__":
    main()
