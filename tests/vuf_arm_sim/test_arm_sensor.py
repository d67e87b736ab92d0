"""F/T sensor model against closed forms: exact first-order step response, filtered-noise
variance, seeded reproducibility."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vuf_arm_sim import sensor
from vuf_arm_sim.sensor import SensorParams

DT = 0.002


def _run(params: SensorParams, inputs: np.ndarray, wrench0=None) -> np.ndarray:
    state = sensor.initial_sensor_state(params, wrench0)
    out = []
    for w in inputs:
        state, measured = sensor.step(state, w, params, DT)
        out.append(measured)
    return np.array(out)


def test_ideal_sensor_reads_the_true_wrench():
    inputs = np.random.default_rng(0).normal(size=(50, 6))
    np.testing.assert_array_equal(_run(SensorParams(), inputs), inputs)


def test_bias_offsets_the_normal_force_only():
    out = _run(SensorParams(bias=0.7), np.tile([5.0, 1.0, 0.0, 0.0, 0.0, 0.0], (3, 1)))
    np.testing.assert_allclose(out, np.tile([5.7, 1.0, 0.0, 0.0, 0.0, 0.0], (3, 1)), atol=1e-15)


def test_low_pass_step_response_is_the_exact_exponential():
    fc = 5.0
    n = 400
    out = _run(SensorParams(cutoff_hz=fc), np.tile([1.0, 0, 0, 0, 0, 0], (n, 1)))
    t = DT * np.arange(1, n + 1)
    np.testing.assert_allclose(out[:, 0], 1.0 - np.exp(-2 * math.pi * fc * t), rtol=1e-12, atol=1e-15)
    assert np.all(out[:, 1:] == 0.0)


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


def test_copy_state_branches_the_generator():
    params = SensorParams(noise_std=1.0, seed=5)
    state = sensor.initial_sensor_state(params)
    twin = sensor.copy_state(state)
    _, m1 = sensor.step(state, np.zeros(6), params, DT)
    _, m2 = sensor.step(twin, np.zeros(6), params, DT)
    np.testing.assert_array_equal(m1, m2)


@pytest.mark.parametrize("bad", [{"noise_std": -1.0}, {"cutoff_hz": float("inf")}, {"seed": -2},
                                 {"seed": 1.5}])
def test_bad_sensor_parameters_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SensorParams(**bad)
