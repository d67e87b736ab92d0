"""surface_id against the contact it models: f = k_e (x - x_e0 - v_e t) for a tool whose rate
changes (the excitation), noise-free and noisy; the ambiguity without excitation; restarts."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_controller import surface_id as sid
from vuf_controller.params import ControllerParams

DT = 0.002
P = ControllerParams()
TAU, REL, RES = P.stiffness_tau, P.surface_id_rel_err, P.surface_id_resolution


def feed(k_e, v_e, x_tool, noise=0.0, seed=0, x_e0=0.4):
    """identify_step over the samples of x_tool (m, one per DT) in contact; per sample (k, v, valid)."""
    rng = np.random.default_rng(seed)
    prev, out, seen = np.zeros(sid.NI), np.zeros(sid.NI), []
    for i, x in enumerate(x_tool):
        f = k_e * (x - (x_e0 + v_e * i * DT)) + noise * rng.standard_normal()
        seen.append(sid.identify_step(prev, out, f, x, True, TAU, REL, RES, DT))
        prev, out = out, prev
    return seen


def decelerating(x0, v0, a, n):
    """A tool that touches at v0 and brakes at a (m/s^2): the rate change the fit needs."""
    t = np.arange(n) * DT
    return x0 + v0 * t + 0.5 * a * t * t


@settings(max_examples=60, deadline=None)
@given(k_e=st.floats(100.0, 30000.0), v_e=st.floats(-0.01, 0.01), v0=st.floats(-0.01, 0.01),
       a=st.floats(0.05, 1.0), sign=st.sampled_from([-1.0, 1.0]))
def test_noise_free_contact_is_identified_exactly(k_e, v_e, v0, a, sign):
    x = decelerating(0.4 + 1e-4, v0, sign * a, 60)
    seen = feed(k_e, v_e, x)
    valid = [(k, v) for k, v, ok in seen if ok]
    # the braking's force signature over the window, against the resolution the fit assumes
    if k_e * a * TAU * TAU > 40.0 * RES:
        assert valid, "a tool that brakes this hard must make the fit speak within 120 ms"
    for k, v in valid:  # whatever it says, it says right
        assert k == pytest.approx(k_e, rel=1e-6)
        assert v == pytest.approx(v_e, abs=1e-8)


def test_a_tool_at_a_constant_rate_leaves_stiffness_and_rate_apart():
    """Only k_e (x' - v_e) is seen: the fit must not pick one of the pairs that give it."""
    seen = feed(9587.0, -0.00514, decelerating(0.4 + 1e-4, 0.002, 0.0, 200))
    assert not any(ok for _k, _v, ok in seen)
    assert all(k == 0.0 for k, _v, _ok in seen)


def test_noisy_contact_is_taken_only_within_its_error():
    k_e, v_e, sigma = 3064.0, -0.00514, 0.05
    x = decelerating(0.4 + 3e-4, 0.002, -0.4, 400)
    seen = feed(k_e, v_e, x, noise=sigma, seed=7)
    valid = [(k, v) for k, v, ok in seen if ok]
    assert valid
    # the gate is a standard error below REL of k^: 3 of them is a 3-sigma bound on the first
    # estimate taken and on every later one
    assert all(abs(k - k_e) < 3 * REL * k_e for k, _v in valid), [k for k, _v in valid][:5]


@pytest.mark.parametrize("wander_N,wander_hz", [(0.01, 0.5), (0.05, 1.0), (0.02, 2.0)])
def test_a_surface_that_accelerates_under_a_following_tool_keeps_the_touch_stiffness(wander_N, wander_hz):
    """The paper's sine (A = 10 mm, 0.2 m at 2 cm/s) at 9,587 N/m: the tool brakes into it for
    40 ms, then follows it with a force that wanders a little. Following, the tool's motion beyond
    a line is mostly the surface's curvature, outside the fit's model: the last fit taken fell to
    ~5,100 N/m here (3,562 on the simulated arm, where the damping floor then let the loop ring).
    The touch's k^ must be the one kept."""
    k_e, f_r, n = 9587.0, 1.0, 5000
    t = np.arange(n) * DT
    x_e = 0.4 + 0.01 * np.sin(2.0 * np.pi * 0.1 * t + 1.0)
    f = np.where(t < 0.04, f_r * (t / 0.04) ** 2, f_r + wander_N * np.sin(2.0 * np.pi * wander_hz * t))
    x = x_e + f / k_e
    prev, out, taken = np.zeros(sid.NI), np.zeros(sid.NI), []
    for fi, xi in zip(f, x):
        k, _v, ok = sid.identify_step(prev, out, fi, xi, True, TAU, REL, RES, DT)
        prev, out = out, prev
        if ok:
            taken.append(k)
    assert len(taken) > n // 2
    assert min(taken) > 0.95 * k_e and max(taken) < 1.05 * k_e, (min(taken), max(taken))


def test_leaving_contact_or_losing_the_position_restarts():
    prev, out = np.zeros(sid.NI), np.zeros(sid.NI)
    for i, x in enumerate(decelerating(0.4001, 0.002, -0.5, 40)):
        sid.identify_step(prev, out, 9587.0 * (x - 0.4 + 0.005 * i * DT), x, True, TAU, REL, RES, DT)
        prev, out = out, prev
    assert prev[sid.I_K] > 0.0
    for contact, x in ((False, 0.4), (True, math.nan)):
        out[:] = 1.0
        assert sid.identify_step(prev, out, 0.5, x, contact, TAU, REL, RES, DT) == (0.0, 0.0, False)
        assert not out.any()


def test_the_parameters_say_how_to_switch_it_off():
    with pytest.raises(ValueError, match="surface_id_rel_err"):
        ControllerParams(surface_id_rel_err=-0.1).validate()
    assert ControllerParams(surface_id_rel_err=0.0).validate().surface_id_rel_err == 0.0
