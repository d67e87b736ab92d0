"""The compiled plant step is its Python source: NUMBA_DISABLE_JIT=1 (the debugging mode) runs the
same plant_kernels functions as plain Python and gives the same steps, on a run that goes
through every branch the default task does not (sine surface, contact damping, tangential
friction, a noisy filtered drifting sensor with a tool, the protective stop's guard)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

SCRIPT = """
import json, numpy as np
from vuf_arm_sim.plant import Plant, PlantParams
from vuf_arm_sim.environment import EnvironmentParams
from vuf_arm_sim.sensor import SensorParams
from vuf_arm_sim.protective_stop import StopGuard
from vuf_arm_sim.simulation import DEFAULT_INITIAL_POSITIONS
plant = Plant()
params = PlantParams(environment=EnvironmentParams(surface="sine", x_e=0.39, c_e=5.0, mu=0.3),
                     sensor=SensorParams(noise_std=0.1, cutoff_hz=50.0, tool_mass=0.3, drift_walk=(0.1,) * 6))
state = plant.initial_state(np.array(DEFAULT_INITIAL_POSITIONS), params)
guard = StopGuard(False, 60.0, tuple(plant.arm.velocity_limits.tolist()), 0.001)
rows = []
for k in range(3):
    state, out = plant.step(state, plant.dynamics.gravity(state.q) + 1.0, params, 0.002, guard)
    rows.append(np.concatenate((out.q, out.qd, out.tau, out.wrench, out.wrench_true, out.tool_velocity,
                                [out.f, out.substeps])).tolist())
print(json.dumps(rows))
"""


def _run(disable_jit: bool) -> np.ndarray:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return np.array(json.loads(done.stdout.strip().splitlines()[-1]))


def test_plant_step_runs_the_same_source_with_numba_disabled():
    python, compiled = _run(True), _run(False)
    assert python[:, -2].max() > 0.5  # in contact: the contact law ran
    np.testing.assert_allclose(python, compiled, rtol=0, atol=1e-12)
