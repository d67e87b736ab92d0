"""The plant: contact through the arm, stiff-contact stability, torque handling, outputs."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import fsolve

from arm_sim_reference import START_POSE, poe_tool_jacobian, poe_tool_pose
from vuf_arm_sim.environment import SURFACES, EnvironmentParams, surface_x
from vuf_description.arms import DEFAULT_ARM
from vuf_arm_sim.plant import INTEGRATORS, Plant, PlantParams, PlantState
from vuf_arm_sim.sensor import SensorParams

DT = 0.002
PLANT = Plant()
DYN = PLANT.dynamics
X_TOOL = poe_tool_pose(START_POSE)[0]
KP = np.array([800.0, 800.0, 600.0, 100.0, 100.0, 40.0])
KD = np.array([20.0, 20.0, 15.0, 2.0, 2.0, 0.5])


@pytest.mark.parametrize("surface", SURFACES)
def test_held_tool_feels_k_e_times_penetration(surface):
    depth, t = 0.0123, 0.0
    base = EnvironmentParams(surface=surface)
    x_e_here = surface_x(base, X_TOOL[1], t)[0]
    env = replace(base, x_e=base.x_e + (X_TOOL[0] - depth - x_e_here))  # put the surface `depth` behind the tip
    params = PlantParams(environment=env)
    out = PLANT.observe(PLANT.initial_state(START_POSE, params), params)
    assert out.f == pytest.approx(env.k_e * depth, rel=1e-9)
    np.testing.assert_allclose(out.wrench_true, [env.k_e * depth, 0, 0, 0, 0, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(out.wrench, out.wrench_true)
    assert out.in_contact
    np.testing.assert_allclose(out.tool_position, X_TOOL, atol=1e-14)
    away = PlantParams(environment=replace(env, x_e=env.x_e + 2 * depth))
    out = PLANT.observe(PLANT.initial_state(START_POSE, away), away)
    assert out.f == 0.0 and not out.in_contact and np.all(out.wrench_true == 0.0)


def test_contact_force_enters_the_dynamics_as_jacobian_transpose():
    """q̈ of a weightless frictionless arm pressed by f equals M⁻¹ J_xᵀ(−f) (numpy solve)."""
    env = EnvironmentParams(x_e=X_TOOL[0] - 0.01, k_e=1000.0)
    params = PlantParams(friction=False, gravity=False, environment=env)
    state = PLANT.initial_state(START_POSE, params)
    h = 1e-6
    new, _ = PLANT.step(state, np.zeros(6), params, h)
    qdd = new.qd / h
    expected = np.linalg.solve(DYN.mass_matrix(START_POSE), -10.0 * poe_tool_jacobian(START_POSE)[0])
    np.testing.assert_allclose(qdd, expected, rtol=1e-4, atol=1e-6)


def _pd_press(k_e: float, friction: bool, integrator: str = "rk4", seconds: float = 3.0,
              push: float = 0.02, c_e: float = 0.0):
    """Joint PD (gravity compensated, ZOH at dt) aiming `push` m into a surface at the tip."""
    env = EnvironmentParams(x_e=X_TOOL[0], k_e=k_e, c_e=c_e)
    params = PlantParams(integrator=integrator, friction=friction, environment=env)
    # Target: the start pose moved `push` along +x at constant orientation (first order).
    q_target = START_POSE + np.linalg.solve(DYN.tool_jacobian(START_POSE), [push, 0, 0, 0, 0, 0])
    state = PLANT.initial_state(START_POSE, params)

    def lyapunov(s: PlantState) -> float:
        e = q_target - s.q
        pen = max(0.0, poe_tool_pose(s.q)[0][0] - env.x_e)
        return DYN.kinetic_energy(s.q, s.qd) + 0.5 * e @ (KP * e) + 0.5 * k_e * pen * pen

    values, forces = [lyapunov(state)], []
    for _ in range(int(round(seconds / DT))):
        tau = DYN.gravity(state.q) + KP * (q_target - state.q) - KD * state.qd
        state, out = PLANT.step(state, tau, params, DT)
        values.append(lyapunov(state))
        forces.append(out.f)

    def residual(q):  # static balance K_p(q* − q) = J_xᵀ f, solved without the integrator
        f = k_e * max(0.0, DYN.tool_pose(q)[0][0] - env.x_e)
        return KP * (q_target - q) - DYN.tool_jacobian(q)[0] * f

    q_eq = fsolve(residual, q_target, xtol=1e-13)
    assert np.abs(residual(q_eq)).max() < 1e-10
    f_eq = k_e * (DYN.tool_pose(q_eq)[0][0] - env.x_e)
    e_eq = q_target - q_eq
    v_eq = 0.5 * e_eq @ (KP * e_eq) + 0.5 * f_eq * f_eq / k_e
    return np.array(values), np.array(forces), f_eq, v_eq, state


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_stiff_contact_held_by_joint_pd_is_stable(integrator):
    """k_e = 5e4 at dt = 2 ms, friction on: the storage function never rises and the arm
    settles on the static equilibrium."""
    values, forces, f_eq, v_eq, state = _pd_press(5e4, friction=True, integrator=integrator)
    assert np.diff(values).max() <= 1e-9 * values[0]
    assert f_eq > 10.0 and forces.max() > 1.5 * f_eq  # a real transient, then rest
    assert forces[-1] == pytest.approx(f_eq, abs=1e-6)
    assert values[-1] == pytest.approx(v_eq, rel=1e-6)
    assert np.abs(state.qd).max() < 1e-6


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_damped_stiff_contact_settles_on_the_same_statics(integrator):
    """c_e = 1000 N·s/m (the range's top) at k_e = 5e4: stable, and damping leaves the static
    balance alone."""
    _, forces, f_eq, _, state = _pd_press(5e4, friction=True, integrator=integrator, c_e=1000.0)
    assert forces[-1] == pytest.approx(f_eq, abs=1e-6)
    assert np.abs(state.qd).max() < 1e-6


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_stiff_contact_without_friction_still_settles(integrator):
    values, forces, f_eq, v_eq, _ = _pd_press(5e4, friction=False, integrator=integrator)
    assert values[-1] - v_eq < 1e-3 * (values[0] - v_eq)
    assert forces[-1] == pytest.approx(f_eq, abs=1e-3)


def test_undamped_stiff_bounce_keeps_its_energy():
    """Weightless frictionless arm thrown at a 5e4 N/m wall: elastic rebound, no growth."""
    k_e = 5e4
    env = EnvironmentParams(x_e=X_TOOL[0] + 0.001, k_e=k_e)
    params = PlantParams(friction=False, gravity=False, environment=env)
    qd0 = np.linalg.pinv(poe_tool_jacobian(START_POSE)) @ np.array([0.2, 0.0, 0.0])
    state = PLANT.initial_state(START_POSE, params, qd0=qd0)

    def energy(s):
        pen = max(0.0, poe_tool_pose(s.q)[0][0] - env.x_e)
        return DYN.kinetic_energy(s.q, s.qd) + 0.5 * k_e * pen * pen

    values, forces = [energy(state)], []
    for _ in range(500):
        state, out = PLANT.step(state, np.zeros(6), params, DT)
        values.append(energy(state))
        forces.append(out.f)
    values = np.array(values)
    assert np.count_nonzero(forces) > 5 and forces[-1] == 0.0  # it hit and left
    assert values.max() <= values[0] * (1 + 5e-3)
    assert values[-1] <= values[0]
    assert values[-1] >= 0.99 * values[0]  # elastic: the kinetic energy comes back


def test_torque_is_clamped_and_non_finite_commands_are_refused():
    params = PlantParams(environment=EnvironmentParams(x_e=2.0))
    state = PLANT.initial_state(START_POSE, params)
    _, out = PLANT.step(state, np.full(6, 1e4), params, DT)
    np.testing.assert_array_equal(out.tau, DEFAULT_ARM.effort_limits)
    assert out.tau_valid
    for bad in ([0.0, np.nan, 0.0, 0.0, 0.0, 0.0], [np.inf, -np.inf, 0.0, 0.0, 0.0, 0.0],
                [1e308, 1e308, 0.0, 0.0, 0.0, 0.0]):
        new, out = PLANT.step(state, np.array(bad), params, DT)
        assert not out.tau_valid and np.all(out.tau == 0.0)
        assert np.all(np.isfinite(new.q)) and np.all(np.isfinite(new.qd))
    unclamped = replace(params, clamp_effort=False)
    _, out = PLANT.step(state, np.full(6, 1e4), unclamped, DT)
    assert np.all(out.tau == 1e4)
    with pytest.raises(ValueError, match="shape"):
        PLANT.step(state, np.zeros(5), params, DT)


def test_weightless_arm_at_rest_stays_at_rest():
    params = PlantParams(gravity=False, environment=EnvironmentParams(x_e=2.0))
    state = PLANT.initial_state(START_POSE, params)
    for _ in range(50):
        state, _ = PLANT.step(state, np.zeros(6), params, DT)
    np.testing.assert_array_equal(state.q, START_POSE)


def test_substeps_adapt_to_speed():
    params = PlantParams(friction=False, environment=EnvironmentParams(x_e=2.0))
    slow = PLANT.initial_state(START_POSE, params)
    fast = PLANT.initial_state(START_POSE, params, qd0=np.full(6, 20.0))
    assert PLANT.step(slow, np.zeros(6), params, DT)[1].substeps == 1
    n = PLANT.step(fast, np.zeros(6), params, DT)[1].substeps
    assert n == int(np.ceil(np.linalg.norm(np.full(6, 20.0)) * DT / params.max_joint_step))
    assert PLANT.step(slow, np.zeros(6), replace(params, substeps=4), DT)[1].substeps == 4
    assert PLANT.step(fast, np.zeros(6), replace(params, max_substeps=3), DT)[1].substeps == 3


def test_outputs_are_consistent_and_runs_are_deterministic():
    env = EnvironmentParams(surface="sine", x_e=X_TOOL[0] - 0.003)
    params = PlantParams(environment=env, sensor=SensorParams(noise_std=0.1, seed=9))
    tau = DYN.gravity(START_POSE) + np.array([0.0, 0.5, -0.3, 0.0, 0.02, 0.0])
    runs = []
    for plant in (PLANT, Plant()):
        state = plant.initial_state(START_POSE, params)
        trace = []
        for _ in range(20):
            state, out = plant.step(state, tau, params, DT)
            trace.append(np.concatenate((out.q, out.qd, out.wrench, [out.f])))
        runs.append(np.array(trace))
        p, R = poe_tool_pose(out.q)
        np.testing.assert_allclose(out.tool_position, p, atol=1e-14)
        np.testing.assert_allclose(out.tool_rotation, R, atol=1e-14)
        np.testing.assert_allclose(out.tool_velocity[:3], poe_tool_jacobian(out.q) @ out.qd, atol=1e-7)
        assert out.t == pytest.approx(20 * DT)
        assert out.x_e == pytest.approx(surface_x(env, p[1], out.t)[0], abs=1e-15)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.std(runs[0][:, 12] - runs[0][:, 18]) > 0.01  # the sensor is noisy, the truth is not


def test_dissipation_step_solves_the_implicit_system():
    """The friction step equals a direct solve of (M + dt·D + dt·c_t j_y j_yᵀ) Δq̇ = dt·r."""
    dt, mu, v_t = DT, 0.4, 0.005
    env = EnvironmentParams(x_e=X_TOOL[0] - 0.02, mu=mu, v_tangential=v_t)
    params = PlantParams(environment=env)
    qd = np.array([0.05, -0.02, 0.01, 0.3, -0.004, 0.2])
    new_qd = PLANT._dissipate(START_POSE, qd, 0.0, dt, params, joint_friction=True)
    fr = DEFAULT_ARM.friction
    b, fc, vs = np.array(fr.viscous), np.array(fr.coulomb), fr.v_smooth
    F = b * qd + fc * np.tanh(qd / vs)
    D = np.diag(b + fc / vs / np.cosh(qd / vs) ** 2)
    J = poe_tool_jacobian(START_POSE)
    yd = J[1] @ qd
    f = env.k_e * (X_TOOL[0] - env.x_e) + 0.0
    f_t = -mu * f * np.tanh(yd / v_t)
    c_t = mu * f / v_t / np.cosh(yd / v_t) ** 2
    A = DYN.mass_matrix(START_POSE) + dt * D + dt * c_t * np.outer(J[1], J[1])
    expected = qd + np.linalg.solve(A, dt * (-F + f_t * J[1]))
    np.testing.assert_allclose(new_qd, expected, rtol=1e-6, atol=1e-9)


def test_sliding_with_tangential_friction_stops_the_tool_and_only_drains_energy():
    """Heavy friction (mu = 1 at f ≈ 16 N, smoothing 5 mm/s) on a weightless, frictionless arm
    sliding at 5 cm/s: the tangential motion stops within 20 ms, nothing blows up, and the
    energy only drains (up to the RK4 error of the conservative part)."""
    k_e = 320.0
    tool_speed = {}
    for mu in (0.0, 1.0):
        env = EnvironmentParams(x_e=X_TOOL[0] - 0.05, k_e=k_e, mu=mu)
        params = PlantParams(friction=False, gravity=False, environment=env)
        qd0 = np.linalg.solve(DYN.tool_jacobian(START_POSE), [0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
        state = PLANT.initial_state(START_POSE, params, qd0=qd0)

        def energy(s):
            pen = max(0.0, poe_tool_pose(s.q)[0][0] - env.x_e)
            return DYN.kinetic_energy(s.q, s.qd) + 0.5 * k_e * pen * pen

        values = [energy(state)]
        for _ in range(10):
            state, out = PLANT.step(state, np.zeros(6), params, DT)
            values.append(energy(state))
            assert out.in_contact and np.all(np.isfinite(state.qd))
        tool_speed[mu] = abs(out.tool_velocity[1])
        assert np.diff(values).max() <= 1e-6 * values[0]
        if mu > 0.0:
            assert values[-1] < values[0] - 0.5 * 1.0 * 0.05**2 * 0.5  # at least half the sliding energy of ~1 kg
            assert out.wrench_true[1] * out.tool_velocity[1] >= 0.0  # the tool drags the surface along
    assert tool_speed[0.0] > 0.03 and tool_speed[1.0] < 0.005


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="max_substeps = 2 must be >= substeps = 3"):
        PlantParams(substeps=3, max_substeps=2)
    with pytest.raises(ValueError, match="integrator = 'verlet' is not one of"):
        PlantParams(integrator="verlet")
    with pytest.raises(ValueError, match="substeps"):
        PlantParams(substeps=0)
    with pytest.raises(ValueError, match="environment must be a EnvironmentParams"):
        PlantParams(environment={"k_e": 1.0})
