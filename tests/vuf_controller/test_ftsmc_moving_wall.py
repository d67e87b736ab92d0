"""FTSMC (reconstruction, ftsmc.py) on the 1-D plant with a wrong stiffness estimate."""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller.ftsmc import k_sw_rate, k_sw_system
from vuf_controller.params import ControllerParams
from vuf_plant1d import Servo, Wall, run, steady_error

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


# --- anti-windup (issue 13): overshoot on the paper's surfaces, on a plant with a lagging servo ----

F_R = 5.0
PAPER_WALLS = {"plane": Wall(K_E), "incline": Wall(K_E, v=-1.8 / 350.0),
               "sine": Wall(K_E, amplitude=0.01, period=10.0)}   # 10 mm, 0.2 m at 0.02 m/s


def _overshoot(result, f_r: float) -> float:
    return max(0.0, float(np.max(result["f"])) - f_r)


def _rms_after_contact(result, f_r: float, delay: float = 2.0) -> float:
    t = result["t"]
    t_c = t[np.flatnonzero(result["f"] > 0.0)[0]]
    e = f_r - result["f"][t >= t_c + delay]
    return float(np.sqrt(np.mean(e * e)))


@pytest.mark.parametrize("k_e_hat", [2.0 * K_E, 0.5 * K_E])
@pytest.mark.parametrize("surface", sorted(PAPER_WALLS))
def test_overshoot_at_most_ten_percent_on_the_paper_surfaces(surface, k_e_hat):
    params = ControllerParams(strategy="ftsmc", f_r=F_R, ftsmc_k_e_hat=k_e_hat)
    result = run(params, PAPER_WALLS[surface], 12.0, servo=Servo())
    assert _overshoot(result, F_R) <= 0.1 * F_R
    if surface != "sine":
        assert abs(steady_error(result, F_R)) <= 0.1


@pytest.mark.parametrize("k_e,f_r", [(100.0, 1.0), (100.0, 20.0), (1000.0, 10.0), (3000.0, 5.0), (3000.0, 20.0)])
def test_plane_overshoot_at_most_ten_percent_over_stiffness_and_force(k_e, f_r):
    params = ControllerParams(strategy="ftsmc", f_r=f_r)
    result = run(params, Wall(k_e), 12.0, servo=Servo())
    assert _overshoot(result, f_r) <= 0.1 * f_r
    assert abs(steady_error(result, f_r)) <= 0.01 * f_r


def test_sine_tracks_better_than_the_best_constant_impedance():
    wall = PAPER_WALLS["sine"]
    ftsmc = _rms_after_contact(run(ControllerParams(strategy="ftsmc", f_r=F_R), wall, 20.0, servo=Servo()), F_R)
    constant = min(_rms_after_contact(run(ControllerParams(strategy="constant", d=d, k=0.0, f_r=F_R), wall, 20.0,
                                          servo=Servo()), F_R) for d in (40.0, 100.0, 350.0))
    assert ftsmc < constant


class _Receding(Wall):
    """A plane that jumps 30 mm away at t = 4 s (at 5 N it is 16 mm deep): contact is lost."""

    def x_e(self, t: float) -> float:
        return self.x_e0 + (0.03 if t >= 4.0 else 0.0)


def test_no_windup_while_contact_is_lost_and_approach_speed_is_capped():
    params = ControllerParams(strategy="ftsmc", f_r=F_R)
    result = run(params, _Receding(K_E), 10.0, servo=Servo())
    t, f = result["t"], result["f"]
    lost = (t > 4.0) & (f == 0.0)
    assert lost.sum() > 100                                  # contact was really lost for a while
    speed = np.diff(result["delta_x"]) / 0.002
    assert np.max(np.abs(speed[lost[1:]])) <= params.ftsmc_v_approach + 1e-12
    assert np.max(f[t >= 4.0]) - F_R <= 0.1 * F_R           # the second touch: no stored sigma
    assert abs(steady_error(result, F_R)) <= 0.1
