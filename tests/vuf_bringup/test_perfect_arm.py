"""The perfect-arm loop against independent truths: the exact resting-wall contact
(`ideal_contact`, matrix exponential, itself tested against scipy) and the closed-form steady
force of constant impedance on a surface moving at v_s, f = f_r - d v_s (DESIGN §4)."""
import pytest

from vuf_bringup.analysis.ideal_contact import ideal_contact
from vuf_bringup.analysis.perfect_arm import run
from vuf_controller.params import ControllerParams


@pytest.mark.parametrize("d,k_e", [(40.0, 320.0), (100.0, 2000.0)])
def test_resting_wall_matches_the_exact_contact(d, k_e):
    params = ControllerParams(strategy="constant", m=2.0, d=d, k=0.0, f_r=5.0)
    got = run(params, k_e, 0.0, gap=0.005, duration=1.5, dt=1e-4)
    exact = ideal_contact(2.0, d, 0.0, k_e, 5.0, 0.005)
    assert got.contact_time_s == pytest.approx(exact.entry_time_s, abs=2e-4)
    assert got.peak_force_N == pytest.approx(exact.peak_force_N, rel=1e-2)
    assert got.samples_out_of_contact == 0


@pytest.mark.parametrize("d,v_s", [(350.0, -1.8 / 350.0), (40.0, 3e-3)])
def test_moving_surface_settles_at_the_closed_form(d, v_s):
    params = ControllerParams(strategy="constant", m=2.0, d=d, k=0.0, f_r=5.0)
    got = run(params, 320.0, v_s, gap=0.002, duration=15.0)
    assert got.final_force_N == pytest.approx(5.0 - d * v_s, rel=1e-3)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="k_e"):
        run(ControllerParams(), 0.0, 0.0)


@pytest.mark.parametrize("k_e", [3064.0, 9587.0])
def test_the_surface_fit_removes_the_touch_overshoot_on_a_perfect_arm(k_e):
    """A 1 N touch of a surface coming at the incline's 5.14 mm/s: without the tool's position
    the law cannot tell k_e from the surface's rate and overshoots far past DESIGN §10's 10 %;
    with it it stays within it, and never leaves the surface. bandwidth_tau = 0: a perfect arm
    has no joint loop to ring, so neither the damping floor nor the fitted rate's low-pass
    (both there for the arm's sake) is needed."""
    params = ControllerParams(f_r=1.0, bandwidth_tau=0.0)
    blind = run(params, k_e, -1.8 / 350.0, measured=False)
    fitted = run(params, k_e, -1.8 / 350.0)
    assert blind.overshoot_N > 0.1 * params.f_r
    assert fitted.overshoot_N <= 0.1 * params.f_r and fitted.samples_out_of_contact == 0
    assert fitted.final_force_N == pytest.approx(1.0, abs=0.01)
