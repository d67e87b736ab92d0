"""F/T sensor model against closed forms: exact first-order step response, filtered-noise
variance, seeded reproducibility; the tool's weight turning with the wrist against static
equilibrium in base axes, bias on six sensor-frame axes, drift (rate exactly, random walk by
its variance)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vuf_arm_sim import sensor
from vuf_arm_sim.sensor import SensorInputs, SensorParams

DT = 0.002
G = np.array([0.0, 0.0, -9.81])
NO_G = np.zeros(3)
EYE = np.eye(3)


def _rot(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula, written out here (independent of the model's rotations)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def _run(params: SensorParams, inputs: np.ndarray, rotation=EYE, gravity=NO_G) -> np.ndarray:
    state = sensor.initial_sensor_state(params, SensorInputs(np.zeros(6), rotation, gravity))
    out = []
    for w in inputs:
        state, measured = sensor.step(state, SensorInputs(w, rotation, gravity), params, DT)
        out.append(measured)
    return np.array(out)


def test_ideal_sensor_reads_the_true_wrench():
    inputs = np.random.default_rng(0).normal(size=(50, 6))
    np.testing.assert_array_equal(_run(SensorParams(), inputs, _rot([1, 2, 3], 0.7), G), inputs)


def test_bias_on_six_sensor_axes_turns_with_the_wrist_in_base_axes():
    bias = (0.5, -0.3, 0.8, 0.02, -0.01, 0.03)
    contact = np.array([5.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    upright = _run(SensorParams(bias=bias), np.tile(contact, (3, 1)))
    np.testing.assert_allclose(upright, np.tile(contact + bias, (3, 1)), atol=1e-15)
    # Tool pointing down (tool x = base x, tool z = -base z): the sensor's z offset reads -0.8 on base z.
    down = np.diag([1.0, -1.0, -1.0])
    out = _run(SensorParams(bias=bias), contact[None], down)[0]
    np.testing.assert_allclose(out, contact + np.array([0.5, 0.3, -0.8, 0.02, 0.01, -0.03]), atol=1e-15)


def test_tool_weight_turns_with_the_wrist_and_matches_static_equilibrium():
    m, com = 0.5, np.array([0.0, 0.0, 0.05])
    params = SensorParams(tool_mass=m, tool_com=tuple(com))
    for theta in np.linspace(-math.pi, math.pi, 9):
        R = _rot([1.0, 0.0, 0.0], theta)  # wrist roll about base x
        measured = _run(params, np.zeros((1, 6)), R, G)[0]
        # base axes: the arm holds the tool up (+m g on z) and against the moment of its weight
        # hanging at R·com: τ = (R c) × (m g ẑ)
        np.testing.assert_allclose(measured[:3], [0.0, 0.0, m * 9.81], atol=1e-12)
        np.testing.assert_allclose(measured[3:], np.cross(R @ com, [0.0, 0.0, m * 9.81]), atol=1e-12)
        # sensor frame: Rx(θ)ᵀ(0, 0, -g) = (0, -g sinθ, -g cosθ), so F_S = m g (0, sinθ, cosθ)
        in_sensor = np.concatenate((R.T @ measured[:3], R.T @ measured[3:]))
        np.testing.assert_allclose(in_sensor[:3], m * 9.81 * np.array([0.0, math.sin(theta), math.cos(theta)]),
                                   atol=1e-12)
        np.testing.assert_allclose(in_sensor[3:], np.cross(com, in_sensor[:3]), atol=1e-12)
    for seed in range(5):  # any orientation, any centre of mass
        rng = np.random.default_rng(seed)
        R, c = _rot(rng.normal(size=3), rng.uniform(0, 3)), rng.uniform(-0.1, 0.1, 3)
        contact = rng.normal(size=6)
        out = _run(SensorParams(tool_mass=1.3, tool_com=tuple(c)), contact[None], R, G)[0]
        weight = np.array([0.0, 0.0, 1.3 * 9.81])
        np.testing.assert_allclose(out, contact + np.concatenate((weight, np.cross(R @ c, weight))), atol=1e-12)


def test_no_gravity_no_weight():
    out = _run(SensorParams(tool_mass=2.0, tool_com=(0.1, 0.0, 0.0)), np.zeros((2, 6)), _rot([0, 1, 0], 1.0))
    np.testing.assert_allclose(out, 0.0, atol=1e-15)


def test_linear_drift_grows_at_its_rate_in_the_sensor_frame():
    rate = (0.01, 0.0, -0.02, 0.0, 0.001, 0.0)
    n = 500
    out = _run(SensorParams(drift_rate=rate), np.zeros((n, 6)))
    t = DT * np.arange(1, n + 1)
    np.testing.assert_allclose(out, np.outer(t, rate), atol=1e-14)


def test_random_walk_drift_has_the_wiener_variance_and_is_seeded():
    walk, n, runs = 0.05, 250, 400
    params = [SensorParams(drift_walk=(walk,) * 6, seed=s) for s in range(runs)]
    ends = np.array([_run(p, np.zeros((n, 6)))[-1] for p in params])
    # d(T) ~ N(0, walk² T) on each axis
    T = n * DT
    assert ends.var() == pytest.approx(walk**2 * T, rel=0.1)
    assert abs(ends.mean()) < 4 * walk * math.sqrt(T / ends.size)
    again = _run(params[7], np.zeros((n, 6)))
    np.testing.assert_array_equal(again[-1], ends[7])
    # the drift has its own generator: the noise sequence is the one without drift
    noisy = _run(SensorParams(noise_std=0.3, seed=2), np.zeros((50, 6)))
    drifting = _run(SensorParams(noise_std=0.3, seed=2, drift_rate=(0.0,) * 5 + (1.0,)), np.zeros((50, 6)))
    np.testing.assert_allclose(drifting[:, :5], noisy[:, :5], atol=1e-15)


def test_low_pass_step_response_is_the_exact_exponential():
    fc = 5.0
    n = 400
    out = _run(SensorParams(cutoff_hz=fc), np.tile([1.0, 0, 0, 0, 0, 0], (n, 1)))
    t = DT * np.arange(1, n + 1)
    np.testing.assert_allclose(out[:, 0], 1.0 - np.exp(-2 * math.pi * fc * t), rtol=1e-12, atol=1e-15)
    assert np.all(out[:, 1:] == 0.0)


def test_the_filter_acts_in_the_sensor_frame_on_the_weight_too():
    """A wrist that turns at once: the filtered sensor-frame weight lags, the published value
    is that lagging sensor reading rotated with the present R."""
    fc, m = 5.0, 1.0
    params = SensorParams(cutoff_hz=fc, tool_mass=m)
    R0, R1 = EYE, _rot([1.0, 0.0, 0.0], math.pi / 2)
    state = sensor.initial_sensor_state(params, SensorInputs(np.zeros(6), R0, G))
    a = math.exp(-2 * math.pi * fc * DT)
    for k in range(1, 50):
        state, out = sensor.step(state, SensorInputs(np.zeros(6), R1, G), params, DT)
        f_s0, f_s1 = np.array([0, 0, m * 9.81]), R1.T @ np.array([0, 0, m * 9.81])
        expected_s = f_s1 + a**k * (f_s0 - f_s1)
        np.testing.assert_allclose(out[:3], R1 @ expected_s, atol=1e-12)


def test_white_noise_statistics_and_filtered_variance():
    sigma, n = 0.5, 40000
    raw = _run(SensorParams(noise_std=sigma, seed=11), np.zeros((n, 6)))
    for axis in range(3):
        assert raw[:, axis].mean() == pytest.approx(0.0, abs=5 * sigma / math.sqrt(n))
        assert raw[:, axis].std() == pytest.approx(sigma, rel=0.02)
    assert np.all(raw[:, 3:] == 0.0)
    assert abs(np.corrcoef(raw[:, 0], raw[:, 1])[0, 1]) < 0.03
    fc = 20.0
    a = math.exp(-2 * math.pi * fc * DT)
    filtered = _run(SensorParams(noise_std=sigma, cutoff_hz=fc, seed=12), np.zeros((n, 6)))[200:]
    # y_k = a y_(k-1) + (1-a) u_k with white u: var(y) = σ²(1-a)/(1+a).
    assert filtered[:, 0].var() == pytest.approx(sigma**2 * (1 - a) / (1 + a), rel=0.05)


def test_seeded_noise_is_reproducible_and_seeds_differ():
    inputs = np.zeros((20, 6))
    a = _run(SensorParams(noise_std=1.0, seed=3), inputs)
    b = _run(SensorParams(noise_std=1.0, seed=3), inputs)
    c = _run(SensorParams(noise_std=1.0, seed=4), inputs)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_copy_state_branches_both_generators():
    params = SensorParams(noise_std=1.0, drift_walk=(0.1,) * 6, seed=5)
    state = sensor.initial_sensor_state(params)
    twin = sensor.copy_state(state)
    quiet = SensorInputs(np.zeros(6), EYE, NO_G)
    _, m1 = sensor.step(state, quiet, params, DT)
    _, m2 = sensor.step(twin, quiet, params, DT)
    np.testing.assert_array_equal(m1, m2)


@pytest.mark.parametrize("bad", [{"noise_std": -1.0}, {"cutoff_hz": float("inf")}, {"seed": -2},
                                 {"seed": 1.5}, {"tool_mass": -0.1}, {"drift_walk": (-1.0,) * 6}])
def test_bad_sensor_parameters_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SensorParams(**bad)


@pytest.mark.parametrize("name, value, n", [("bias", (0.5,), 6), ("bias", 0.5, 6), ("tool_com", (0.0, 0.05), 3),
                                            ("drift_rate", (0.0,) * 7, 6)])
def test_wrong_lengths_are_refused_naming_the_axes(name, value, n):
    with pytest.raises(ValueError, match=rf"{name} = .* expected {n} \("):
        SensorParams(**{name: value})
