"""The pieces of VUF-MRAIC's impedance adaptation (issue 13) against independent truths: the
stiffness the loop sees, the surface rate, the contact search and the mirrored rule base."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_controller.params import ControllerParams
from vuf_controller.rulebase import LABELS, load_rule_base
from vuf_controller.vuf import adapt_impedance, stiffness_seen, surface_rate

DT = 0.002


@pytest.mark.parametrize("k_e", [100.0, 3200.0, 30000.0])
@pytest.mark.parametrize("phase", [0.0, math.pi / 2])
def test_stiffness_seen_reads_the_gain_in_phase_and_in_quadrature(k_e, phase):
    """f' = k_e x' in phase (a resting surface), or with the arm's 90 degree lag of a ringing
    loop: the estimate is the gain k_e in both (a correlation would read 0 in quadrature)."""
    params = ControllerParams()
    s_ff = s_xx = 0.0
    t = np.arange(2000) * DT
    x_rate = 3e-3 * np.sin(2 * np.pi * 12.0 * t)
    f_dot = k_e * 3e-3 * np.sin(2 * np.pi * 12.0 * t + phase)
    for xr, fd in zip(x_rate, f_dot):
        s_ff, s_xx, k_hat = stiffness_seen(s_ff, s_xx, fd, xr, True, params, DT)
    assert k_hat == pytest.approx(k_e, rel=0.05)


def test_stiffness_seen_holds_without_information():
    params = ControllerParams()
    s_ff, s_xx, k0 = stiffness_seen(0.0, 0.0, 30.0, 3e-3, True, params, DT)
    assert k0 == pytest.approx(1e4)
    for args in ((5.0, 1e-6, True), (30.0, 3e-3, False)):   # tool at rest; out of contact
        assert stiffness_seen(s_ff, s_xx, *args, params, DT)[:2] == (s_ff, s_xx)


def test_surface_rate_is_a_first_order_lag_of_the_offset_rate_until_k_is_known():
    tau, v = 0.5, 0.0
    for _ in range(500):   # 1 s of a constant -5.1 mm/s, no stiffness estimate yet
        v = surface_rate(v, -5.1e-3, 30.0, 0.0, True, tau, DT)
    assert v == pytest.approx(-5.1e-3 * (1 - math.exp(-1.0 / tau)), rel=1e-9)
    assert surface_rate(v, -5.1e-3, 0.0, 1e3, False, tau, DT) == 0.0
    assert surface_rate(v, -5.1e-3, 0.0, 1e3, True, 0.0, DT) == 0.0


@settings(max_examples=200, deadline=None)
@given(st.floats(100.0, 3e4), st.floats(-8e-3, 8e-3), st.floats(-8e-3, 8e-3))
def test_surface_rate_follows_the_surface_not_the_tool(k_e, v_surface, v_tool):
    """A tool that does not follow the surface (pressing in or backing off at v_tool while the
    surface moves at v_surface): the force rate says so, f' = k_e (v_tool - v_surface), and the
    estimate converges to the surface's rate, not the tool's."""
    tau, v = 0.1, 0.0
    f_dot = k_e * (v_tool - v_surface)
    for _ in range(int(1.0 / DT)):   # 10 tau
        v = surface_rate(v, v_tool, f_dot, k_e, True, tau, DT)
    assert v == pytest.approx(v_surface, abs=1e-4 * 8e-3 + 1e-12)


@settings(max_examples=300, deadline=None)
@given(st.floats(1.0, 5000.0), st.floats(-3.0, 3.0), st.booleans(), st.floats(0.1, 50.0))
def test_adaptation_stays_in_bounds_and_searches_slowly(d, delta_d, contact, u):
    params = ControllerParams()
    d2, k2 = adapt_impedance(d, 0.0, delta_d, 0.0, contact, u, params, DT)
    assert params.d_min <= d2 <= params.d_max and k2 == 0.0   # k0 = 0 keeps k = 0
    if not contact:
        assert d2 >= params.approach_damping and u / d2 <= params.approach_speed + 1e-12
        assert d2 >= d or d2 == params.d_max
    else:
        assert d2 == pytest.approx(min(max(d * math.exp(min(max(DT * params.g_d * delta_d, -0.5), 0.5)), params.d_min), params.d_max))


def test_offset_mode_is_relative_to_d0():
    params = ControllerParams(mode="offset", d=40.0, k=40.0, fc2_scale=0.25)
    d, k = adapt_impedance(0.0, 0.0, 1.0, -1.0, True, 5.0, params, DT)
    assert (d, k) == pytest.approx((50.0, 30.0))


def test_mirrored_rules_depend_on_the_size_of_e_and_whether_it_closes():
    """mirrored = Table 1 for e >= 0, and for e < 0 Table 1's cell with both signs flipped. Table 1
    is antisymmetric, delta_d(-e, -ec) = -delta_d(e, ec), in 41 of its 49 cells (8 differ by one
    label); where it is, mirrored is symmetric in (e, ec) off the ZO column."""
    table1, mirrored = load_rule_base("table1"), load_rule_base("mirrored")
    t_d, m_d = table1.consequents("delta_d"), mirrored.consequents("delta_d")
    t_k, m_k = table1.consequents("delta_k"), mirrored.consequents("delta_k")
    n = len(LABELS)
    antisymmetric = 0
    for r in range(n):
        for c in range(n):
            if c >= 3:
                assert m_d[r][c] == t_d[r][c] and m_k[r][c] == t_k[r][c]
            else:
                assert m_d[r][c] == tuple(n - 1 - x for x in t_d[r][c])
                assert m_k[r][c] == tuple(n - 1 - x for x in t_k[r][c])
                if t_d[r][c] == tuple(n - 1 - x for x in t_d[n - 1 - r][n - 1 - c]):   # Table 1 antisymmetric here
                    antisymmetric += 1
                    assert m_d[r][c] == m_d[n - 1 - r][n - 1 - c]                      # so mirrored is symmetric
    assert antisymmetric == 18   # the 21 cells with e < 0, less 3 of Table 1's 8 exceptions
    # force far above f_r and still rising (e NB, ec NB): Table 1 raises d, mirrored lowers it
    assert t_d[0][0] == (6,) and m_d[0][0] == (0,)
