"""FC1 (universe contraction alpha) against scikit-fuzzy 0.5.0 (installed), 10,000 seeded inputs.

FC1 = two single-input Mamdani systems x_i -> alpha_i (Gaussian S, M, B), alpha = max(alpha_1,
alpha_2, floor).  Ours tabulates alpha_i(x) once (2401 points) and interpolates; this test is
what bounds that interpolation error.  Reference: skfuzzy's low-level API
(`vuf_skfuzzy_ref.lowlevel_fc1`), checked against skfuzzy.control's ControlSystemSimulation on a
subset; computed once per session (module-scope fixture).  Same Gaussians, rules and output
grid (1001 points); tolerance 1e-6 of the output range [0, 1].
"""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller.params import ControllerParams
from vuf_controller.vuf import SIGMA_IN_DEFAULT, SIGMA_OUT_DEFAULT, Fc1, fc1_system
from vuf_skfuzzy_ref import Fc1Control, lowlevel_fc1

pytestmark = pytest.mark.filterwarnings(
    "ignore:Passing more than 2 positional arguments to np.maximum:DeprecationWarning")  # skfuzzy 0.5.0 on numpy 2

N = 10_000
TOL = 1e-6


@pytest.fixture(scope="module")
def reference():
    rng = np.random.default_rng(21)
    params = ControllerParams()
    # relative inputs (e / f_ref, lambda ec / f_ref); times the default gain 6, beyond 1 saturates
    e = rng.uniform(-1.5, 1.5, N)
    ec = rng.uniform(-1.5, 1.5, N)
    e[:500] = 0.0
    ec[500:1000] = 0.0
    e[1000:1500] = rng.choice([3.0, 6.0], 500) / params.fc1_gain_e    # on set centres
    x1 = np.abs(e) * params.fc1_gain_e
    x2 = np.abs(ec) * params.fc1_gain_ec
    phi = lowlevel_fc1(np.concatenate([x1, x2]), SIGMA_IN_DEFAULT, SIGMA_OUT_DEFAULT)
    return x1, x2, phi[:N], phi[N:]


def test_lowlevel_reference_equals_control_api(reference):
    x1, x2, phi1, phi2 = reference
    control = Fc1Control(SIGMA_IN_DEFAULT, SIGMA_OUT_DEFAULT)
    pick = np.r_[0:5, 1000:1005, 2000:2030]
    got = np.array([control(x) for x in x1[pick]])
    assert np.max(np.abs(got - phi1[pick])) <= 1e-12


def test_fc1_alpha_equals_skfuzzy_on_10000_inputs(reference):
    x1, x2, phi1, phi2 = reference
    floor = ControllerParams().alpha_floor
    fc1 = Fc1()
    got = np.array([fc1.alpha(a, b, floor) for a, b in zip(x1, x2)])
    want = np.maximum(np.maximum(phi1, phi2), floor)
    assert np.max(np.abs(got - want)) <= TOL


def test_general_engine_equals_skfuzzy(reference):
    x1, x2, phi1, phi2 = reference
    engine = fc1_system().evaluate(x=x1[:3000])["alpha"]
    assert np.max(np.abs(engine - phi1[:3000])) <= 1e-9


def test_alpha_floor_and_saturation():
    fc1 = Fc1()
    assert fc1.alpha(0.0, 0.0, 0.9) == 0.9
    assert fc1.phi(7.0) == fc1.phi(6.0) == fc1.phi(1e9)
    assert fc1.phi(-1.0) == fc1.phi(0.0)
    # contraction for small errors, expansion for large ones (the point of FC1)
    assert fc1.phi(0.0) < fc1.phi(3.0) < fc1.phi(6.0)
