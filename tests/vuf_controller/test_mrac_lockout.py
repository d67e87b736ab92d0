"""MRAC cannot lock out (issue 13): u = k_a f_r never pulls, and a tool that lost contact after
an overshoot comes back; the reference model is refused when (s + 2) W_m(s) is not SPR."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_controller.mrac import C_ERROR, spr_reason
from vuf_controller.params import ControllerParams
from vuf_controller.strategies import ControllerInputs, initial_state, step

DT = 0.002


def _drive(params, forces, state=None):
    state = state or initial_state(params)
    outs = []
    for f in forces:
        state, out = step(state, ControllerInputs(float(f)), params, DT)
        outs.append(out)
    return state, outs


def test_overshoot_then_lost_contact_comes_back():
    """The measured failure: an overshoot on a stiff wall drives k_a down, contact is lost and
    f = 0 from then on. The gain must stay positive, return toward 1, and the tool must move
    back toward the surface (delta_x rising) instead of sitting retracted."""
    params = ControllerParams(f_r=5.0)
    touch = np.linspace(0.0, 9.0, 40)              # a fast rise to 9 N (80 % overshoot)
    state, outs = _drive(params, list(touch) + [9.0] * 40)
    low = min(o.k_a for o in outs)
    assert low < 0.9 and low >= params.k_a_min > 0.0     # the overshoot did push k_a down
    x_lost = state.delta_x
    state, outs = _drive(params, [0.0] * 1000, state)   # 2 s out of contact
    assert all(o.u > 0.0 for o in outs)
    assert outs[-1].k_a == pytest.approx(1.0, abs=1e-3)
    assert outs[-1].delta_xd > 0.0 and state.delta_x > x_lost


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 500.0), min_size=1, max_size=300),
       st.floats(0.5, 50.0), st.floats(0.1, 50.0))
def test_u_never_pulls(forces, f_r, gamma):
    """Whatever the force does (spikes, loss of contact, noise), u = k_a f_r > 0 and k_a stays
    in [k_a_min, k_a_max]."""
    params = ControllerParams(f_r=f_r, mrac_gamma=gamma)
    _state, outs = _drive(params, forces)
    for o in outs:
        assert params.k_a_min <= o.k_a <= params.k_a_max
        assert o.u > 0.0


def _spr_numerically(zeta: float, omega_m: float) -> bool:
    """Independent check: Re[(jw + c) W_m(jw)] > 0 on a dense log grid of w."""
    w = np.logspace(-3, 5, 20001)
    s = 1j * w
    h = (s + C_ERROR) * omega_m ** 2 / (s * s + 2 * zeta * omega_m * s + omega_m ** 2)
    return bool(np.all(h.real > -1e-12))


@pytest.mark.parametrize("zeta,omega_m", [(1.0, 8.0), (0.7, 2.0), (0.2, 5.0), (0.1, 5.0), (1.0, 1.0),
                                          (0.5, 1.5), (2.0, 0.6), (0.05, 100.0)])
def test_spr_check_matches_the_frequency_response(zeta, omega_m):
    ok = spr_reason(zeta, omega_m) is None
    assert ok == _spr_numerically(zeta, omega_m)
    if ok:
        ControllerParams(mrac_zeta=zeta, mrac_omega_m=omega_m).validate()
    else:
        with pytest.raises(ValueError, match="strictly positive real"):
            ControllerParams(mrac_zeta=zeta, mrac_omega_m=omega_m).validate()


def test_gain_interval_must_be_positive_and_hold_one():
    with pytest.raises(ValueError, match="k_a_min"):
        ControllerParams(k_a_min=0.0).validate()
    with pytest.raises(ValueError, match="must hold"):
        ControllerParams(k_a_min=1.5, k_a_max=3.0).validate()
    assert math.isclose(ControllerParams().k_a_min, 0.05)
