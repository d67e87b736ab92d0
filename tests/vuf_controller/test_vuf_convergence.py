"""VUF-MRAIC on the 1-D plant: the force converges (|steady error| <= 0.05 N) with DEFAULT params
for unknown surfaces k_e in {100, 320, 2000} N/m and f_r in {1, 5, 20} N, static and moving.

The moving wall is the paper's incline as the tool sees it: x_e' = -1.8/350 m/s (on which
constant impedance with d = 350 settles at 6.8 N instead of 5 N).
"""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller.params import ControllerParams
from vuf_plant1d import Servo, Wall, run, steady_error

INCLINE = -1.8 / 350.0


@pytest.mark.parametrize("v", [0.0, INCLINE])
@pytest.mark.parametrize("k_e", [100.0, 320.0, 2000.0])
@pytest.mark.parametrize("f_r", [1.0, 5.0, 20.0])
def test_defaults_converge(k_e, f_r, v):
    result = run(ControllerParams(f_r=f_r), Wall(k_e, v=v), 15.0)
    assert abs(steady_error(result, f_r)) <= 0.05


@pytest.mark.parametrize("overrides", [{}, {"rule_base": "prose"}, {"mode": "integrate"},
                                       {"guard_mode": "enforce"}])
def test_moving_wall_variants(overrides):
    params = ControllerParams(**overrides).validate()
    for v in (INCLINE, 0.005):
        result = run(params, Wall(320.0, v=v), 20.0)
        assert abs(steady_error(result, 5.0)) <= 0.05, (overrides, v)


def test_moving_wall_through_a_position_servo():
    result = run(ControllerParams(), Wall(320.0, v=INCLINE), 20.0, servo=Servo())
    assert abs(steady_error(result, 5.0)) <= 0.05


def test_adaptation_does_what_constant_impedance_cannot():
    """Same wall, same d0: constant impedance keeps f_r - f = d v, VUF-MRAIC removes it."""
    wall = Wall(320.0, v=INCLINE)
    constant = steady_error(run(ControllerParams(strategy="constant", d=350.0), wall, 20.0), 5.0)
    adaptive = steady_error(run(ControllerParams(d=350.0), wall, 20.0), 5.0)
    assert constant == pytest.approx(-1.8, abs=0.01) and abs(adaptive) <= 0.05


def test_signals_stay_in_their_ranges():
    params = ControllerParams()
    result = run(params, Wall(2000.0, v=INCLINE), 8.0, f_r=20.0)
    assert np.all(result["d"] >= params.d_min) and np.all(result["d"] <= params.d_max)
    assert np.all(result["k"] >= 0.0) and np.all(result["k"] <= params.k_max)
    assert np.all(result["alpha"] >= params.alpha_floor) and np.all(result["alpha"] <= 1.0)
    assert np.all(np.isfinite(result["delta_x"]))
