"""Energy of the passive arm (Pinocchio kinetic + potential) under the plant's integrator."""
from __future__ import annotations

import numpy as np
import pytest

from arm_sim_reference import GENERIC_POSE, START_POSE
from vuf_arm_sim.environment import EnvironmentParams
from vuf_arm_sim.plant import INTEGRATORS, Plant, PlantParams
from vuf_description import arm

ENERGY_ACCURATE = ("rk4", "rk3")  # `euler` is not: it trades this for speed (plant.py)

DT = 0.002
PLANT = Plant()
DYN = PLANT.dynamics
UR5E = Plant(arm("ur5e"))
NO_CONTACT = EnvironmentParams(x_e=2.0)  # the surface is out of reach (2 m: beyond both arms)
_RUNS = {}
# the UR5e's task start (vuf_description.ur5e.START) and a generic pose
POSES = {("kong_huang", "start"): START_POSE, ("kong_huang", "generic"): GENERIC_POSE,
         ("ur5e", "start"): np.array(arm("ur5e").start.seed),
         ("ur5e", "generic"): np.array([0.3, -0.8, 1.9, 0.4, 1.2, -0.5])}


def passive_energy(pose_name: str, integrator: str, friction: bool, seconds: float = 5.0,
                   arm_name: str = "kong_huang"):
    """Total energy after every control period of a passive fall (cached per module)."""
    key = (pose_name, integrator, friction, seconds, arm_name)
    if key not in _RUNS:
        q0 = POSES[(arm_name, pose_name)]
        PLANT = UR5E if arm_name == "ur5e" else globals()["PLANT"]
        DYN = PLANT.dynamics
        params = PlantParams(arm=arm_name, integrator=integrator, friction=friction, environment=NO_CONTACT)
        state = PLANT.initial_state(q0, params)
        energy, kinetic, substeps = [DYN.total_energy(state.q, state.qd)], [0.0], []
        for _ in range(int(round(seconds / DT))):
            state, out = PLANT.step(state, np.zeros(6), params, DT)
            energy.append(DYN.total_energy(state.q, state.qd))
            kinetic.append(DYN.kinetic_energy(state.q, state.qd))
            substeps.append(out.substeps)
        _RUNS[key] = (np.array(energy), np.array(kinetic), np.array(substeps))
    return _RUNS[key]


@pytest.mark.parametrize("arm_name", ["kong_huang", "ur5e"])
@pytest.mark.parametrize("integrator", ENERGY_ACCURATE)
@pytest.mark.parametrize("pose", ["start", "generic"])
def test_frictionless_fall_conserves_energy(pose, integrator, arm_name):
    energy, kinetic, substeps = passive_energy(pose, integrator, friction=False, arm_name=arm_name)
    drift = np.abs(energy - energy[0]).max() / abs(energy[0])
    assert drift < 1e-3, f"energy drift {drift:.2e} of |E0| = {abs(energy[0]):.1f} J"
    # A real fall: tens of joules change form and the wrist spins up, which is where the
    # adaptive substeps act; on the Table 2 arm most periods still take the default one. The
    # UR5e falls harder (~80 J) and its light wrist (j5: 0.005 kg*m^2) spins faster: a median of
    # 6-11 substeps, measured; the bound there is the cap.
    assert kinetic.max() > 20.0
    median_cap = 4 if arm_name == "kong_huang" else 16
    assert substeps.max() > 4 and np.median(substeps) <= median_cap


@pytest.mark.parametrize("integrator", ENERGY_ACCURATE)
@pytest.mark.parametrize("pose", ["start", "generic"])
def test_friction_never_adds_energy(pose, integrator):
    energy, _, _ = passive_energy(pose, integrator, friction=True)
    rises = np.diff(energy)
    assert rises.max() <= 1e-9, f"energy rose by {rises.max():.3e} J in one step"
    assert energy[-1] < energy[0] - 10.0  # and it really dissipates


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("pose", [START_POSE, GENERIC_POSE], ids=["start", "generic"])
def test_gravity_torque_holds_the_arm_still(pose, friction, integrator):
    """τ = G(q), recomputed every period from the current q: < 1e-6 rad drift in 1 s."""
    params = PlantParams(integrator=integrator, friction=friction, environment=NO_CONTACT)
    state = PLANT.initial_state(pose, params)
    for _ in range(500):
        state, _ = PLANT.step(state, DYN.gravity(state.q), params, DT)
    assert np.abs(state.q - pose).max() < 1e-6
    assert np.abs(state.qd).max() < 1e-6


def test_constant_torque_work_is_accounted():
    """A constant τ is conservative with potential −τ·q: E − τ·(q − q0) stays constant."""
    tau = np.array([2.0, -5.0, 3.0, 0.2, -0.3, 0.05])
    params = PlantParams(friction=False, environment=NO_CONTACT)
    state = PLANT.initial_state(START_POSE, params)
    q0 = state.q.copy()
    budget = []
    for _ in range(1000):
        state, _ = PLANT.step(state, tau, params, DT)
        budget.append(DYN.total_energy(state.q, state.qd) - tau @ (state.q - q0))
    e0 = DYN.total_energy(START_POSE, np.zeros(6))
    assert np.abs(np.array(budget) - e0).max() < 1e-3 * abs(e0)
