"""Joint PID with gravity feed-forward on the arm plant (vuf_arm_sim.plant: Pinocchio dynamics
of the URDF, joint friction, contact) at dt = 2 ms.

Truths: rest (gravity feed-forward holds the arm exactly), the closed-form series compliance
of the arm and the contact spring, the torque limits and integral bounds themselves.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vuf_arm_sim.environment import EnvironmentParams
from vuf_description.arms import DEFAULT_ARM
from vuf_description.model import PRECONTACT_GAP, TOOL_ROTATION, start_tool_position
from vuf_arm_sim.plant import Plant, PlantParams
from vuf_controller import pid
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description.urdf import urdf_text
from vuf_controller.reference import ReferenceParams, reference_pose

DT = 0.002
IK = make_ik(RobotModel(urdf_text("kong_huang")))
LIMITS = DEFAULT_ARM.effort_limits
K_E = 320.0
FREE = PlantParams(environment=EnvironmentParams(surface="plane", x_e=1.0))  # never touched


def pressing(force: float, k_e: float = K_E) -> PlantParams:
    """A plane that the start pose penetrates by force/k_e (x_e0 = 0.4 - gap - force/k_e)."""
    x_tool = 0.4 - PRECONTACT_GAP
    return PlantParams(environment=EnvironmentParams(surface="plane", x_e=x_tool - force / k_e,
                                                     k_e=k_e))


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant()


@pytest.fixture(scope="module")
def q_start() -> np.ndarray:
    res = IK.solve(start_tool_position(0.4), TOOL_ROTATION, np.zeros(6))
    assert res.ok
    return np.array(res.q)


def run_hold(plant, q0, q_des, params, steps, plant_params=FREE, gravity=True):
    """Regulate to q_des from rest at q0; returns (q trajectory, tau trajectory, states, last
    plant output)."""
    state = plant.initial_state(q0, plant_params)
    pid_state = pid.PIDState()
    qs, taus, states = [], [], []
    for _ in range(steps):
        tau_g = plant.dynamics.gravity(state.q) if gravity else np.zeros(6)
        pid_state, out = pid.step(pid_state, pid.PIDInputs(state.q, state.qd, q_des,
                                                           np.zeros(6), tau_g), params, DT)
        state, plant_out = plant.step(state, np.array(out.tau), plant_params, DT)
        qs.append(state.q)
        taus.append(out.tau)
        states.append(pid_state)
    return np.array(qs), np.array(taus), states, plant_out


def test_gravity_feed_forward_alone_holds_the_arm(plant, q_start):
    no_gains = pid.PIDParams(kp=(0.0,) * 6, ki=(0.0,) * 6, kd=(0.0,) * 6)
    qs, *_ = run_hold(plant, q_start, q_start, no_gains, steps=500)
    assert np.abs(qs - q_start).max() < 1e-9
    # the same without the feed-forward: the arm falls
    qs, *_ = run_hold(plant, q_start, q_start, no_gains, steps=100, gravity=False)
    assert np.abs(qs[-1] - q_start).max() > 0.05


def test_default_gains_hold_the_arm_still(plant, q_start):
    qs, taus, *_ = run_hold(plant, q_start, q_start, pid.PIDParams(), steps=500)
    assert np.abs(qs - q_start).max() < 1e-9
    assert np.allclose(taus[-1], plant.dynamics.gravity(q_start), atol=1e-6)


def test_step_response_settles_within_limits(plant, q_start):
    amp = 0.02
    qs, taus, *_ = run_hold(plant, q_start, q_start + amp, pid.PIDParams(), steps=750)
    err = (q_start + amp - qs) / amp
    assert np.abs(err[-150:]).max() < 0.02  # settled to 2 % for the last 0.3 s of 1.5 s
    assert np.abs(qs - q_start).max() < 2.0 * amp  # overshoot below 100 %
    assert np.all(np.abs(taus) <= LIMITS)


def test_saturating_step_recovers_without_windup(plant, q_start):
    """0.3 rad on joints 1-3 saturates them for a while; anti-windup keeps overshoot small."""
    step = np.array([0.3, 0.3, 0.3, 0.0, 0.0, 0.0])
    qs, taus, states, _ = run_hold(plant, q_start, q_start + step, pid.PIDParams(), steps=1000)
    sat = np.isclose(np.abs(taus[:, :3]), LIMITS[:3])
    assert sat[:20].any()  # the test really saturates
    err = (q_start + step - qs)[:, :3] / 0.3
    assert err.min() > -0.6 and np.abs(err[-100:]).max() < 0.01
    bounds = np.array(pid.PIDParams().integral_limit) / np.array(pid.PIDParams().ki)
    assert all(np.all(np.abs(s.integral) <= bounds + 1e-15) for s in states)


def test_tracks_the_cartesian_reference(plant):
    """2 cm/s along +y (qd_des by backward difference of the IK): <= 1 mm after 0.5 s, in free
    space and pressed into a plane with 5 N from t = 0."""
    ref = ReferenceParams.from_surface(0.4, speed=0.02)
    for plant_params in (FREE, pressing(5.0)):
        p, R, _ = reference_pose(0.0, ref)
        q_des_prev = np.array(IK.solve(p, R, np.zeros(6)).q)
        state = plant.initial_state(q_des_prev, plant_params)
        pid_state = pid.PIDState()
        errors, forces = [], []
        for k in range(1000):
            p, R, _ = reference_pose(k * DT, ref)
            res = IK.solve(p, R, q_des_prev)
            assert res.ok
            q_des = np.array(res.q)
            qd_des = (q_des - q_des_prev) / DT
            q_des_prev = q_des
            pid_state, out = pid.step(pid_state, pid.PIDInputs(
                state.q, state.qd, q_des, qd_des, plant.dynamics.gravity(state.q)),
                pid.PIDParams(), DT)
            state, plant_out = plant.step(state, np.array(out.tau), plant_params, DT)
            errors.append(np.linalg.norm(plant_out.tool_position
                                         - reference_pose((k + 1) * DT, ref)[0]))
            forces.append(plant_out.f)
        assert max(errors[250:]) <= 1e-3, (plant_params.environment.x_e, max(errors[250:]))
        if plant_params is not FREE:
            assert min(forces) > 4.0  # really pressed all the time


def test_static_deflection_matches_the_series_compliance(plant, q_start):
    """P+D only, pressed by a plane of stiffness k_e: arm compliance C = J Kp^-1 J^T (closed
    form) in series with the contact spring gives f = k_e*delta/(1 + k_e*C_xx) and the tool
    deflection C[:, x]*f."""
    pd = dataclasses.replace(pid.PIDParams(), ki=(0.0,) * 6)
    delta = 5.0 / K_E
    _, _, _, out = run_hold(plant, q_start, q_start, pd, steps=1000,
                            plant_params=pressing(5.0))
    C = pid.static_compliance(plant.dynamics.tool_jacobian(q_start), pd)
    f_expected = K_E * delta / (1.0 + K_E * C[0, 0])
    assert out.f == pytest.approx(f_expected, rel=0.01)
    deflection = out.tool_position - plant.dynamics.tool_pose(q_start)[0]
    assert np.allclose(deflection, -C[:, 0] * out.f, atol=0.02 * C[0, 0] * out.f)
    assert C[0, 0] < 0.4e-3  # m/N along the pressing axis
    # with the integral the deflection goes away and the full 5 N builds up (2 s: its zero is at
    # OMEGA/16, pid.py)
    _, _, _, out = run_hold(plant, q_start, q_start, pid.PIDParams(), steps=1000,
                            plant_params=pressing(5.0))
    assert np.linalg.norm(out.tool_position - plant.dynamics.tool_pose(q_start)[0]) < 1e-5
    assert out.f == pytest.approx(5.0, abs=0.01)


def test_torque_never_exceeds_the_limits():
    rng = np.random.default_rng(1)
    params = pid.PIDParams()
    state = pid.PIDState()
    for _ in range(5000):
        scale = 10.0 ** rng.uniform(-4, 1)
        inputs = pid.PIDInputs(rng.normal(0, 1, 6), rng.normal(0, 10 * scale, 6),
                               rng.normal(0, 1, 6), rng.normal(0, scale, 6),
                               rng.normal(0, 50, 6))
        state, out = pid.step(state, inputs, params, DT)
        tau = np.array(out.tau)
        assert np.all(np.abs(tau) <= LIMITS)
        assert np.all(np.isclose(np.abs(tau), LIMITS)[np.array(out.saturated)])
        assert out.fault == ""


def test_integral_is_bounded_under_saturation():
    params = pid.PIDParams()
    bounds = np.array(params.integral_limit) / np.array(params.ki)
    q = np.zeros(6)
    # saturated: the integral does not move at all
    state = pid.PIDState()
    for _ in range(2000):
        state, out = pid.step(state, pid.PIDInputs(q, q, q + 10.0, q, q), params, DT)
        assert all(out.saturated)
    assert state.integral == (0.0,) * 6
    # a small lasting error (not saturating) fills the integral up to its bound, then stops
    state = pid.PIDState()
    for _ in range(5000):
        state, out = pid.step(state, pid.PIDInputs(q, q, q + 1e-2, q, q), params, DT)
        assert not any(out.saturated)
        assert np.all(np.abs(state.integral) <= bounds + 1e-15)
    assert np.allclose(np.array(params.ki) * np.array(state.integral), params.integral_limit)


@pytest.mark.parametrize("field_name", ["q", "qd", "q_des", "qd_des", "tau_g"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, "short"])
def test_non_finite_inputs_never_reach_the_torque(field_name, bad):
    params = pid.PIDParams()
    good = dict(q=np.full(6, 0.1), qd=np.zeros(6), q_des=np.full(6, 0.1005), qd_des=np.zeros(6),
                tau_g=np.array([0.0, 15.0, -22.0, 0.0, 0.0, 0.0]))
    state, first = pid.step(pid.PIDState(), pid.PIDInputs(**good), params, DT)
    broken = dict(good)
    if bad == "short":
        broken[field_name] = np.zeros(5)
    else:
        v = good[field_name].copy()
        v[2] = bad
        broken[field_name] = v
    new_state, out = pid.step(state, pid.PIDInputs(**broken), params, DT)
    assert all(math.isfinite(t) for t in out.tau) and np.all(np.abs(out.tau) <= LIMITS)
    assert out.fault
    assert all(math.isfinite(v) for v in new_state.integral + new_state.tau_g + new_state.q_des)
    if field_name in ("q", "qd"):
        assert out.tau == first.tau and new_state == state  # hold the last torque
    elif field_name in ("q_des", "qd_des"):
        held = dict(good, qd_des=np.zeros(6))  # the last good target, held with damping
        assert out.tau == pid.step(state, pid.PIDInputs(**held), params, DT)[1].tau
    else:
        assert out.tau == pid.step(state, pid.PIDInputs(**good), params, DT)[1].tau


def test_bad_dt_freezes_the_integral():
    q = np.zeros(6)
    state, _ = pid.step(pid.PIDState(), pid.PIDInputs(q, q, q + 1e-3, q, q), pid.PIDParams(), DT)
    for dt in (0.0, -DT, math.nan):
        new_state, out = pid.step(state, pid.PIDInputs(q, q, q + 1e-3, q, q), pid.PIDParams(), dt)
        assert new_state.integral == state.integral and "dt" in out.fault


def test_params_are_validated_with_names():
    with pytest.raises(ValueError, match="kp"):
        pid.PIDParams(kp=(1.0,) * 5)
    with pytest.raises(ValueError, match="effort_limit"):
        pid.PIDParams(effort_limit=(math.nan,) * 6)
    with pytest.raises(ValueError, match="ki"):
        pid.PIDParams(ki=(-1.0,) * 6)
    for f in dataclasses.fields(pid.PIDParams):
        assert {"range", "description", "unit"} <= set(f.metadata)
    assert pid.PIDParams().effort_limit == tuple(LIMITS)
