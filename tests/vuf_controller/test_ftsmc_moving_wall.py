"""FTSMC (reconstruction, ftsmc.py) on the 1-D plant with a wrong stiffness estimate."""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller.ftsmc import k_sw_rate, k_sw_system
from vuf_controller.params import ControllerParams
from vuf_plant1d import Wall, run, steady_error

K_E = 320.0


@pytest.mark.parametrize("k_e_hat", [2.0 * K_E, 0.5 * K_E])
@pytest.mark.parametrize("v", [-1.8 / 350.0, 0.005, 0.0])
def test_tracks_force_with_stiffness_estimate_off_by_two(k_e_hat, v):
    params = ControllerParams(strategy="ftsmc", ftsmc_k_e_hat=k_e_hat)
    result = run(params, Wall(K_E, v=v), 20.0)
    assert abs(steady_error(result, 5.0)) <= 0.1


def test_switching_gain_table_follows_the_rules():
    rate = k_sw_rate()
    assert rate(1.0, 0.0) > 0.5            # |s| large: raise
    assert rate(0.5, 1.0) > 0.3            # |s| growing: raise
    assert rate(0.0, -1.0) < -0.5          # small and shrinking: lower (chattering)
    assert rate(0.0, 0.0) < -0.5           # small: lower
    engine = k_sw_system()
    a, b = np.meshgrid(np.linspace(0.0, 1.0, 7), np.linspace(-1.0, 1.0, 9), indexing="ij")
    want = engine.evaluate(s_abs=a, s_sdot=b)["rate"]
    got = np.array([[rate(x, y) for x, y in zip(ra, rb)] for ra, rb in zip(a, b)])
    assert np.max(np.abs(got - want)) <= 0.05   # bilinear table of the engine (41 x 41)


def test_gain_bounded_and_no_singularity_at_zero_error():
    params = ControllerParams(strategy="ftsmc", f_r=5.0)
    result = run(params, Wall(K_E), 10.0)
    assert np.all(np.isfinite(result["delta_x"]))
    assert abs(steady_error(result, 5.0)) <= 1e-3   # e -> 0 exactly: |e|^(-2/3) is held, not infinite
