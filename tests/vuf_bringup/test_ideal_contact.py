"""The exact (matrix-exponential) perfect-tracking contact against scipy's adaptive RK45
integration of the same piecewise ODE, and against the closed forms it must meet."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vuf_bringup.analysis.ideal_contact import ideal_contact


def _integrated(m, d, k, k_e, f_r, gap):
    def rhs(_t, s):
        x, v = s
        f = k_e * (x - gap) if x > gap else 0.0
        return [v, (f_r - f - d * v - k * x) / m]

    touch = lambda _t, s: s[0] - gap  # noqa: E731
    touch.terminal, touch.direction = True, 1
    free = solve_ivp(rhs, (0.0, 30.0), [0.0, 0.0], events=touch, rtol=1e-11, atol=1e-14, max_step=1e-3)
    t_c, (x_c, v_c) = free.t_events[0][0], free.y_events[0][0]
    pressed = solve_ivp(rhs, (t_c, t_c + 12.0), [x_c, v_c], rtol=1e-11, atol=1e-14, max_step=2e-3,
                        dense_output=True)
    i = int(np.argmax(pressed.y[0]))
    fine = np.linspace(pressed.t[max(i - 1, 0)], pressed.t[min(i + 1, pressed.t.size - 1)], 20001)
    return t_c, v_c, float(k_e * (np.max(pressed.sol(fine)[0]) - gap))


@pytest.mark.parametrize("m, d, k, k_e, gap", [(2.0, 40.0, 0.0, 320.0, 0.005), (2.0, 100.0, 0.0, 320.0, 0.005),
                                               (1.0, 20.0, 0.0, 2000.0, 0.002), (2.0, 40.0, 40.0, 320.0, 0.005)])
def test_matches_integration(m, d, k, k_e, gap):
    got = ideal_contact(m, d, k, k_e, 5.0, gap)
    t_c, v_c, peak = _integrated(m, d, k, k_e, 5.0, gap)
    assert got.entry_time_s == pytest.approx(t_c, abs=1e-7)
    assert got.entry_speed_m_s == pytest.approx(v_c, rel=1e-6)
    assert got.peak_force_N == pytest.approx(peak, abs=1e-5)
    assert got.overshoot_N == pytest.approx(max(0.0, peak - 5.0), abs=1e-5)


def test_closed_forms():
    # free flight from rest with k = 0 tends to the speed f_r / d
    far = ideal_contact(2.0, 40.0, 0.0, 320.0, 5.0, 1.0)
    assert far.entry_speed_m_s == pytest.approx(5.0 / 40.0, rel=1e-9)
    # touching at (almost) zero speed: a critically damped or slower ring never overshoots
    crawl = ideal_contact(2.0, 2.0 * np.sqrt(2.0 * 320.0), 0.0, 320.0, 5.0, 1e-9)
    assert crawl.overshoot_N == pytest.approx(0.0, abs=1e-6)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="gap"):
        ideal_contact(2.0, 40.0, 0.0, 320.0, 5.0, 0.0)
    with pytest.raises(ValueError, match="no contact"):
        ideal_contact(2.0, 40.0, 1000.0, 320.0, 5.0, 0.01)
