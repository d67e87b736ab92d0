"""F/T zeroing and tool gravity compensation (ft_compensation.py, through ImpedanceStage):
the contact wrench recovered from the simulator's sensor model (an independent forward model:
vuf_arm_sim.sensor) at any wrist orientation; the window's average, its abort on a touch,
refusal in contact, the strategy held while zeroing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vuf_arm_sim import sensor
from vuf_arm_sim.sensor import SensorInputs, SensorParams
from vuf_controller import ft_compensation as ft
from vuf_controller.ft_compensation import FtInputs, FtParams
from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams

DT = 0.002
G = np.array([0.0, 0.0, -9.81])
BIAS = (0.5, -0.3, 0.8, 0.02, -0.01, 0.03)
TOOL = dict(tool_mass=0.5, tool_com=(0.01, -0.02, 0.05))


def _rot(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


class Sensor:
    """The simulator's sensor model, stepped sample by sample."""

    def __init__(self, **kwargs) -> None:
        self.params = SensorParams(**kwargs)
        self.state = sensor.initial_sensor_state(self.params)

    def read(self, contact, R) -> np.ndarray:
        self.state, w = sensor.step(self.state, SensorInputs(np.asarray(contact, float), R, G), self.params, DT)
        return w


def test_zeroed_and_compensated_reading_is_the_contact_wrench_at_any_orientation():
    s = Sensor(bias=BIAS, **TOOL)
    params = FtParams(zero_samples=20, **TOOL)
    state = ft.initial_state(params)
    R0 = _rot([0.3, -1.0, 0.2], 2.0)  # zeroed at one pose, out of contact
    for _ in range(20):
        state, out = ft.step(state, FtInputs(s.read(np.zeros(6), R0), R0), params, DT)
    assert out.event.startswith("zeroed on 20 samples") and not out.zeroing and state.zeroed
    np.testing.assert_allclose(state.bias, BIAS, atol=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(20):  # then pressed at other orientations: the weight turned, the bias with the wrist
        R = _rot(rng.normal(size=3), rng.uniform(0.0, math.pi))
        contact = np.concatenate((rng.normal(size=3) * 5.0, rng.normal(size=3) * 0.1))
        state, out = ft.step(state, FtInputs(s.read(contact, R), R), params, DT)
        np.testing.assert_allclose(out.wrench, contact, atol=1e-12)


def test_without_compensation_the_weight_stays_in_the_reading_when_the_wrist_turns():
    s = Sensor(**TOOL)
    params = FtParams(zero_samples=5)  # a tare only: m = 0 in the controller
    state = ft.initial_state(params)
    for _ in range(5):
        state, out = ft.step(state, FtInputs(s.read(np.zeros(6), np.eye(3)), np.eye(3)), params, DT)
    R = _rot([0.0, 1.0, 0.0], math.pi / 2)  # tool x turned to base -z
    state, out = ft.step(state, FtInputs(s.read(np.zeros(6), R), R), params, DT)
    # the tare removed m·g along tool z; after the turn the weight m·g is on the other axis
    assert np.linalg.norm(out.wrench[:3]) == pytest.approx(0.5 * 9.81 * math.sqrt(2.0), rel=1e-9)


def test_window_average_removes_noise_and_a_touch_aborts_it():
    s = Sensor(bias=BIAS, noise_std=0.05, seed=3)
    params = FtParams(zero_samples=400, zero_tolerance=1.0)
    state = ft.initial_state(params)
    for _ in range(400):
        state, out = ft.step(state, FtInputs(s.read(np.zeros(6), np.eye(3)), np.eye(3)), params, DT)
    np.testing.assert_allclose(state.bias[:3], BIAS[:3], atol=5 * 0.05 / math.sqrt(400))
    good = state.bias.copy()
    state, ok, message = ft.request_zero(state, params, "")
    assert ok and "400" in message
    for k in range(10):
        contact = np.array([2.0 if k == 9 else 0.0, 0, 0, 0, 0, 0])
        state, out = ft.step(state, FtInputs(s.read(contact, np.eye(3)), np.eye(3)), params, DT)
    assert out.event.startswith("zeroing aborted after 9 samples") and "contact" in out.event
    np.testing.assert_array_equal(state.bias, good)
    assert not out.zeroing and state.zeroings == 1


def test_a_zeroing_on_a_steady_press_is_refused_by_bias_limit():
    """Started while pressing at 25 N (steady: the window sees no change): not an offset."""
    params = FtParams(zero_samples=10, bias_limit=20.0)
    state = ft.initial_state(params)
    press = np.array([25.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(10):
        state, out = ft.step(state, FtInputs(press, np.eye(3)), params, DT)
    assert out.event.startswith("zeroing refused after 10 samples: the force estimate 25.000 N exceeds bias_limit")
    assert not state.zeroed and state.zeroings == 0 and not out.zeroing
    np.testing.assert_array_equal(out.wrench, press)  # the press stays visible
    below = FtParams(zero_samples=10, bias_limit=30.0)
    state = ft.initial_state(below)
    for _ in range(10):
        state, out = ft.step(state, FtInputs(press, np.eye(3)), below, DT)
    assert state.zeroed and out.wrench[0] == 0.0  # a limit above it tares it (the user's call)


def test_requests_are_refused_in_contact_and_during_a_window():
    params = FtParams(zero_samples=10, zero_on_start=False)
    state = ft.initial_state(params)
    assert state.pending == 0
    same, ok, message = ft.request_zero(state, params, "f = 4.900 N > contact_force 0.05 N")
    assert not ok and same is state and "in contact (f = 4.900 N" in message
    state, ok, _ = ft.request_zero(state, params, "")
    state, out = ft.step(state, FtInputs(np.zeros(6), np.eye(3)), params, DT)
    again, ok, message = ft.request_zero(state, params, "")
    assert not ok and again is state and "already running (1 of 10 samples)" in message


@pytest.mark.parametrize("bad, match", [({"tool_com": (0.0, 0.05)}, "tool_com"), ({"tool_mass": -1.0}, "tool_mass"),
                                        ({"zero_samples": 0}, "zero_samples"), ({"zero_on_start": 1}, "zero_on_start")])
def test_bad_parameters_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        FtParams(**bad)


def _stage_run(stage: ImpedanceStage, s: Sensor, n: int, contact=np.zeros(6), R=np.eye(3), t0=0.0):
    out = []
    for k in range(n):
        w = s.read(contact, R)
        out.append(stage.step(t0 + (k + 1) * DT, float(w[0]), DT, w.tolist(), R))
    return out


def test_stage_holds_the_strategy_while_zeroing_then_tracks_the_compensated_force():
    controller = ControllerParams(strategy="constant")
    stage = ImpedanceStage(controller, ft_params=FtParams(zero_samples=30, **TOOL))
    s = Sensor(bias=BIAS, **TOOL)
    R = np.diag([1.0, -1.0, -1.0])  # the tool pointing down, as in the shipped scenarios
    held = _stage_run(stage, s, 30, R=R)
    assert all(v["delta_x"] == 0.0 and v["ft_zeroing"] in (0.0, 1.0) for v in held)
    assert held[0]["ft_zeroing"] == 1.0 and held[-1]["ft_zeroings"] == 1.0
    moving = _stage_run(stage, s, 5, R=R, t0=30 * DT)
    assert moving[-1]["delta_x"] > 0.0  # the approach starts after the window
    v = moving[-1]
    assert v["f"] == pytest.approx(0.0, abs=1e-12)
    assert v["f_measured"] == pytest.approx(BIAS[0], abs=1e-12)  # R keeps base x = tool x
    assert v["ft_bias_fx"] + v["ft_weight_fx"] == pytest.approx(v["f_measured"] - v["f"], abs=1e-12)
    assert v["ft_weight_fz"] == pytest.approx(0.5 * 9.81, abs=1e-12)


def test_stage_refuses_zeroing_in_contact_and_accepts_out_of_contact():
    stage = ImpedanceStage(ControllerParams(strategy="constant"), ft_params=FtParams(zero_samples=5))
    s = Sensor()
    _stage_run(stage, s, 10)
    ok, message = stage.zero_ft()
    assert ok, message
    _stage_run(stage, s, 5, t0=10 * DT)
    _stage_run(stage, s, 3, contact=np.array([3.0, 0, 0, 0, 0, 0]), t0=15 * DT)
    ok, message = stage.zero_ft()
    assert not ok and "in contact (f = 3.000 N > contact_force" in message


def test_stage_drops_a_sample_with_a_bad_rotation():
    stage = ImpedanceStage(ControllerParams(strategy="constant"), ft_params=FtParams(zero_on_start=False))
    v = stage.step(DT, 1.0, DT, [1.0, 0, 0, 0, 0, 0], np.full((3, 3), np.nan))
    assert v["input_ok"] == 0.0 and stage.dropped == 1


def test_reported_bias_and_weight_are_the_estimates_turned_into_base_axes():
    """FtOutput.bias = R·b̂ and .weight = R·ŵ_g, with ŵ_g = [m g Rᵀ ẑ; ĉ × that] (the sensor frame's
    view of the tool's weight, numpy's cross product as the independent check)."""
    params = FtParams(zero_on_start=False, **TOOL)
    rng = np.random.default_rng(11)
    for _ in range(10):
        R = _rot(rng.normal(size=3), rng.uniform(0.0, math.pi))
        bias = rng.normal(size=6)
        state = ft.FtState(bias, True)
        _, out = ft.step(state, FtInputs(rng.normal(size=6), R), params, DT)
        f_s = -TOOL["tool_mass"] * (R.T @ G)
        w_g = np.concatenate((f_s, np.cross(TOOL["tool_com"], f_s)))
        np.testing.assert_allclose(out.bias, np.concatenate((R @ bias[:3], R @ bias[3:])), atol=1e-13)
        np.testing.assert_allclose(out.weight, np.concatenate((R @ w_g[:3], R @ w_g[3:])), atol=1e-13)
        np.testing.assert_allclose(ft.tool_weight(params, R), w_g, atol=1e-13)


@pytest.mark.parametrize("strategy", ["constant", "vuf_mraic", "ftsmc"])
def test_a_change_during_the_zeroing_window_shows_in_its_labels(strategy):
    """/impedance/state during the window carries the parameters in force, not the start's
    (a `ros2 param set` in the first 0.1 s of a run showed the old d and f_r until the window
    ended); after the window the strategy's own d and k take over."""
    from dataclasses import replace

    stage = ImpedanceStage(ControllerParams(strategy=strategy, d=40.0, k=0.0, f_r=5.0),
                           ft_params=FtParams(zero_samples=10))
    before = [stage.step(i * DT, 0.0, DT) for i in range(3)]
    assert [(v["d"], v["k"], v["f_r"], v["e"]) for v in before] == [(40.0, 0.0, 5.0, 5.0)] * 3
    stage.params = replace(stage.params, d=60.0, k=10.0, f_r=7.0)
    during = [stage.step(i * DT, 0.0, DT) for i in range(3, 9)]
    assert all(v["ft_zeroing"] == 1.0 and v["delta_x"] == 0.0 for v in during)
    assert [(v["d"], v["k"], v["f_r"], v["e"]) for v in during] == [(60.0, 10.0, 7.0, 7.0)] * 6
    after = [stage.step(i * DT, 0.0, DT) for i in range(9, 14)]
    assert after[-1]["ft_zeroing"] == 0.0 and after[-1]["f_r"] == 7.0
    if strategy == "constant":  # the strategy's d and k are its parameters
        assert (after[-1]["d"], after[-1]["k"]) == (60.0, 10.0)
