"""Contact law of every surface against its closed form (DESIGN §4)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_arm_sim.environment import (SURFACES, EnvironmentParams, contact, contact_scalars,
                                     normal_force, surface_x)
from vuf_description.model import START_Y


def expected_x_e(p: EnvironmentParams, y: float, t: float) -> float:
    """The surfaces written out from DESIGN §4, independently of environment.py."""
    if p.surface == "incline":
        return p.x_e + p.slope * (y - p.y0)
    if p.surface == "sine":
        return p.x_e + p.amplitude * math.sin(2 * math.pi * (y - p.y0) / p.wavelength)
    if p.surface == "step":
        return p.x_e + (p.step_size if t >= p.step_time else 0.0)
    return p.x_e


def test_defaults_are_design_section_4():
    p = EnvironmentParams()
    assert (p.x_e, p.k_e, p.c_e, p.slope, p.amplitude, p.wavelength, p.y0) == \
        (0.4, 320.0, 0.0, -0.25714, 0.01, 0.2, START_Y)
    # The incline comes toward the tool at 1.8/350 m/s at the default 0.02 m/s tangential speed.
    assert p.slope * 0.02 == pytest.approx(-1.8 / 350, rel=1e-4)


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("y", [-0.25, -0.1, 0.0, 0.13])
@pytest.mark.parametrize("t", [0.0, 5.0, 20.0])
def test_force_is_stiffness_times_penetration(surface, y, t):
    p = EnvironmentParams(surface=surface, step_time=10.0, k_e_after=2000.0)
    k_e = 2000.0 if surface == "stiffness_step" and t >= 10.0 else 320.0
    x_e = expected_x_e(p, y, t)
    for depth in (1e-6, 1e-3, 0.0156):
        res = contact(p, np.array([x_e + depth, y, 0.1]), np.array([0.0, 0.02, 0.0]), t)
        assert res.f == pytest.approx(k_e * depth, rel=1e-9, abs=1e-12)
        assert res.in_contact and res.x_e == pytest.approx(x_e, abs=1e-15)
        np.testing.assert_allclose(res.force, [-k_e * depth, 0.0, 0.0], rtol=1e-9, atol=1e-12)
    for gap in (0.0, 1e-9, 0.005):
        res = contact(p, np.array([x_e - gap, y, 0.1]), np.array([0.5, 0.02, 0.0]), t)
        assert res.f == 0.0 and not res.in_contact
        assert np.all(res.force == 0.0)


@pytest.mark.parametrize("surface", SURFACES)
def test_damping_uses_the_surface_rate(surface):
    c_e, y, yd, xd = 30.0, 0.03, 0.02, 0.004
    p = EnvironmentParams(surface=surface, c_e=c_e)
    x_e = expected_x_e(p, y, 0.0)
    if surface == "incline":
        xe_dot = p.slope * yd
    elif surface == "sine":
        w = 2 * math.pi / p.wavelength
        xe_dot = p.amplitude * w * math.cos(w * (y - p.y0)) * yd
    else:
        xe_dot = 0.0
    res = contact(p, np.array([x_e + 0.01, y, 0.0]), np.array([xd, yd, 0.0]), 0.0)
    assert res.x_e_dot == pytest.approx(xe_dot, rel=1e-12, abs=1e-15)
    assert res.f == pytest.approx(p.k_e * 0.01 + c_e * (xd - xe_dot), rel=1e-9)


def test_damper_never_pulls():
    p = EnvironmentParams(c_e=500.0)
    res = contact(p, np.array([0.401, 0.0, 0.0]), np.array([-0.1, 0.0, 0.0]), 0.0)
    assert 320.0 * 0.001 + 500.0 * -0.1 < 0.0  # the unclamped law would pull
    assert res.f == 0.0 and res.in_contact and np.all(res.force == 0.0)


@settings(max_examples=300, deadline=None)
@given(surface=st.sampled_from(SURFACES), x=st.floats(0.3, 0.5), y=st.floats(-0.5, 0.5),
       xd=st.floats(-2.0, 2.0), yd=st.floats(-1.0, 1.0), t=st.floats(0.0, 30.0),
       c_e=st.floats(0.0, 1000.0), mu=st.floats(0.0, 2.0))
def test_force_is_never_negative_and_fast_path_agrees(surface, x, y, xd, yd, t, c_e, mu):
    p = EnvironmentParams(surface=surface, c_e=c_e, mu=mu)
    f, f_t, x_e, _ = contact_scalars(p, x, y, xd, yd, t)
    assert f >= 0.0 and math.isfinite(f)
    assert normal_force(p, x, y, xd, yd, t) == f
    assert abs(f_t) <= mu * f + 1e-15
    if x <= x_e:
        assert f == 0.0 and f_t == 0.0


def test_step_and_stiffness_step_switch_at_step_time():
    step = EnvironmentParams(surface="step", step_time=3.0, step_size=0.004)
    assert surface_x(step, 0.1, 2.999)[0] == 0.4
    assert surface_x(step, 0.1, 3.0)[0] == pytest.approx(0.404, abs=1e-15)
    stiff = EnvironmentParams(surface="stiffness_step", step_time=3.0, k_e_after=900.0)
    before = contact(stiff, np.array([0.41, 0, 0]), np.zeros(3), 2.9).f
    after = contact(stiff, np.array([0.41, 0, 0]), np.zeros(3), 3.1).f
    assert before == pytest.approx(3.2, rel=1e-12) and after == pytest.approx(9.0, rel=1e-12)


def test_tangential_friction_opposes_sliding_smoothly():
    p = EnvironmentParams(mu=0.3, v_tangential=0.005)
    pos = np.array([0.41, 0.0, 0.0])
    for yd in (0.02, -0.02, 1e-4, 0.0):
        res = contact(p, pos, np.array([0.0, yd, 0.0]), 0.0)
        assert res.force[1] == pytest.approx(-0.3 * 3.2 * math.tanh(yd / 0.005), rel=1e-12, abs=1e-15)
    assert contact(p, np.array([0.39, 0, 0]), np.array([0, 0.02, 0]), 0.0).force[1] == 0.0


@pytest.mark.parametrize("bad, match", [
    ({"k_e": -1.0}, "k_e = -1.0 is out of range"),
    ({"k_e": 1e6}, "k_e"),
    ({"surface": "wall"}, "surface = 'wall' is not one of"),
    ({"wavelength": 0.0}, "wavelength"),
    ({"c_e": float("nan")}, "not finite"),
])
def test_bad_parameters_are_refused_with_the_name(bad, match):
    with pytest.raises(ValueError, match=match):
        EnvironmentParams(**bad)
