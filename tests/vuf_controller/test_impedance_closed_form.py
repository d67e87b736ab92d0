"""Constant impedance (Eq. 1) on the 1-D plant against closed-form steady states.

k = 0, static wall: f -> f_r.  Wall moving at v: d * ddx' = f_r - f with ddx' = v gives
f_ss = f_r - d v (DESIGN §5; d = 350, v = -1.8/350 m/s -> 6.8 N).  k > 0, static wall:
k * ddx = f_r - f with f = k_e (x_r + ddx - x_e) gives f_r - f = k (f_r + k_e g) / (k + k_e),
g = x_e - x_r the initial gap (Eq. 5 in our sign convention).
"""
from __future__ import annotations

import pytest

from vuf_controller import impedance
from vuf_controller.params import ControllerParams
from vuf_plant1d import Servo, Wall, run, steady_error


@pytest.mark.parametrize("k_e", [100.0, 320.0, 2000.0])
@pytest.mark.parametrize("f_r", [1.0, 5.0, 20.0])
def test_static_wall_zero_steady_error(k_e, f_r):
    params = ControllerParams(strategy="constant", d=40.0, k=0.0)
    assert abs(steady_error(run(params, Wall(k_e), 12.0, f_r=f_r), f_r)) < 1e-3


@pytest.mark.parametrize("d,v", [(350.0, -1.8 / 350.0), (40.0, 0.005), (100.0, -0.003), (40.0, -0.02)])
@pytest.mark.parametrize("servo", [None, Servo()])
def test_moving_wall_force_offset(d, v, servo):
    params = ControllerParams(strategy="constant", d=d, k=0.0)
    result = run(params, Wall(320.0, v=v), 25.0, servo=servo)
    f_ss = 5.0 - steady_error(result, 5.0)
    assert f_ss == pytest.approx(5.0 - d * v, rel=0.01)


def test_paper_incline_settles_at_6_8_newton():
    result = run(ControllerParams(strategy="constant", d=350.0), Wall(320.0, v=-1.8 / 350.0), 25.0)
    assert 5.0 - steady_error(result, 5.0) == pytest.approx(6.8, abs=1e-3)


@pytest.mark.parametrize("k", [20.0, 200.0])
def test_stiffness_gives_eq5_steady_error(k):
    gap, k_e = 0.005, 320.0
    result = run(ControllerParams(strategy="constant", d=40.0, k=k), Wall(k_e), 15.0, gap=gap)
    assert steady_error(result, 5.0) == pytest.approx(k * (5.0 + k_e * gap) / (k + k_e), rel=1e-3)


def test_filter_steady_states_are_exact():
    params = ControllerParams(m=2.0, delta_x_limit=10.0)
    x, v = 0.0, 0.0
    for _ in range(20000):                 # k = 0: d * x' = u - f exactly
        x, v = impedance.impedance_update(x, v, 3.0, 1.0, params.m, 40.0, 0.0, 0.002, params.delta_x_limit)
    assert v == pytest.approx(2.0 / 40.0, rel=1e-12)
    x, v = 0.0, 0.0
    for _ in range(20000):                 # k > 0: x -> (u - f) / k
        x, v = impedance.impedance_update(x, v, 3.0, 1.0, params.m, 40.0, 100.0, 0.002, params.delta_x_limit)
    assert x == pytest.approx(0.02, rel=1e-9)


def test_filtered_derivative_of_a_ramp():
    """s / (tau s + 1) on f = a t: the estimate settles at a exactly, for any dt / tau."""
    for tau, dt in ((0.01, 0.002), (0.001, 0.002), (0.05, 0.0005)):
        z, f_dot = 0.0, 0.0
        for i in range(4000):
            z, f_dot = impedance.derivative_update(37.0 * i * dt, z, tau, dt)
        assert f_dot == pytest.approx(37.0, rel=1e-9)
