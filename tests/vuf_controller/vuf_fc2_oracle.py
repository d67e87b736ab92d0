"""FC2 against scikit-fuzzy 0.5.0 (installed) on 10,000 seeded random inputs: shared test bodies.

test_fuzzy_oracle_table1.py and test_fuzzy_oracle_prose.py import these tests and provide the
module-scope `case` fixture (one rule base per file, to keep each file well under a minute).


Reference: skfuzzy.control (Antecedent / Consequent / Rule / ControlSystemSimulation), too slow
for 10,000 calls (~60 ms each), so the 10,000 references come from the same Mamdani steps in
skfuzzy's low-level API (`vuf_skfuzzy_ref.lowlevel_fc2`), checked against the control API on a
subset, once per test session (module-scope fixtures).  Same sets (NB..PB, shoulders), same
rules (the YAML, itself checked against DESIGN's Table 1 in test_fuzzy_rulebase.py), same
output grid (1001 points).  Tolerance: 1e-6 of the output range (6 beta).
"""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller.fuzzy import DEFAULT_GRID_POINTS
from vuf_controller.rulebase import load_rule_base
from vuf_controller.vuf import Fc2, fc2_system
from vuf_skfuzzy_ref import Fc2Control, lowlevel_fc2

pytestmark = pytest.mark.filterwarnings(
    "ignore:Passing more than 2 positional arguments to np.maximum:DeprecationWarning")  # skfuzzy 0.5.0 on numpy 2

N = 10_000
TOL = 1e-6          # of the output range
RANGE_N = 6.0       # normalised output range [-3, 3]


def _inputs(seed: int) -> np.ndarray:
    """Normalised (e / alpha, ec / alpha): inside and beyond [-5, 5], and where few rules fire."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-7.0, 7.0, (N, 2))                           # 2/7 of them beyond the universe
    centres = np.arange(-3, 4) * 5.0 / 3.0
    k = slice(0, 2000)                                          # on a set centre: one set per input
    x[k] = rng.choice(centres, (2000, 2))
    k = slice(2000, 3500)                                       # within 1e-3 of a centre: tiny cuts
    x[k] = rng.choice(centres, (1500, 2)) + rng.normal(0.0, 1e-3, (1500, 2))
    x[3500:4000, 0] = 0.0                                       # e = 0: no prose rule fires
    x[4000:4500, 1] = 0.0
    x[4500:5000] = rng.normal(0.0, 2e-3, (500, 2))              # near the origin (steady state)
    return x


def make_case(name: str, seed: int):
    """(name, rule base, inputs, skfuzzy references): computed once per test module."""
    rule_base = load_rule_base(name)
    x = _inputs(seed)
    return name, rule_base, x, lowlevel_fc2(rule_base, x[:, 0], x[:, 1], DEFAULT_GRID_POINTS)


def test_lowlevel_reference_equals_control_api(case):
    name, rule_base, x, ref = case
    control = Fc2Control(rule_base)
    pick = np.r_[0:6, 2000:2006, 3500:3504, 4000:4004, 4500:4505, 6000:6015]
    got = np.array([control(*x[i]) for i in pick])
    assert np.max(np.abs(got - ref[pick])) <= 1e-12


def test_fc2_equals_skfuzzy_on_10000_inputs(case):
    name, rule_base, x, ref = case
    fc2 = Fc2(rule_base)
    rng = np.random.default_rng(5)
    alpha = rng.uniform(0.05, 1.0, N)
    beta1, beta2 = rng.uniform(0.01, 5.0, N), rng.uniform(0.01, 5.0, N)
    got = np.array([fc2(x[i, 0] * alpha[i], x[i, 1] * alpha[i], alpha[i], beta1[i], beta2[i])
                    for i in range(N)])
    err_d = np.abs(got[:, 0] - beta1 * ref[:, 0]) / (RANGE_N * beta1)
    err_k = np.abs(got[:, 1] - beta2 * ref[:, 1]) / (RANGE_N * beta2)
    assert err_d.max() <= TOL and err_k.max() <= TOL, (name, err_d.max(), err_k.max())


def test_no_rule_fires_gives_zero(case):
    name, rule_base, x, ref = case
    fc2 = Fc2(rule_base)
    cuts = fc2_system(rule_base).cuts(e=x[:, 0], ec=x[:, 1])
    fired = np.max(cuts["delta_d"], axis=0) > 0.0
    if name == "prose":   # no prose rule where e or ec is ZO: at e = 0 or ec = 0 nothing fires
        assert not fired[3500:4500].any()
        assert np.all(ref[~fired] == 0.0) and (~fired).sum() >= 1000
        assert fc2(0.0, 1.7, 0.5, 1.0, 1.0) == (0.0, 0.0)
        assert fc2(-3.0, 0.0, 0.5, 1.0, 1.0) == (0.0, 0.0)
    else:                 # Table 1 covers every cell: some rule always fires
        assert fired.all()


def test_fast_path_equals_general_engine(case):
    name, rule_base, x, ref = case
    engine = fc2_system(rule_base).evaluate(e=x[:, 0], ec=x[:, 1])
    fc2 = Fc2(rule_base)
    got = np.array([fc2(a, b, 1.0, 1.0, 1.0) for a, b in x[:3000]])
    assert np.max(np.abs(got[:, 0] - engine["delta_d"][:3000])) <= 1e-11
    assert np.max(np.abs(got[:, 1] - engine["delta_k"][:3000])) <= 1e-11
    assert np.max(np.abs(engine["delta_d"] - ref[:, 0])) <= 1e-11


@pytest.mark.parametrize("alpha,beta1,beta2", [(0.22, 0.01, 0.013), (1.0, 4.01, 7.5)])
def test_scaled_universes_match_skfuzzy_directly(case, alpha, beta1, beta2):
    """Normalisation is exact: skfuzzy on [-5a, 5a] -> [-3b, 3b] equals our scaled FC2."""
    rule_base = case[1]
    control = Fc2Control(rule_base, alpha=alpha, beta1=beta1, beta2=beta2)
    fc2 = Fc2(rule_base)
    rng = np.random.default_rng(int(alpha * 100))
    for e, ec in rng.uniform(-7.0 * alpha, 7.0 * alpha, (8, 2)):
        want = control(e, ec)
        got = fc2(e, ec, alpha, beta1, beta2)
        assert abs(got[0] - want[0]) <= TOL * 6 * beta1
        assert abs(got[1] - want[1]) <= TOL * 6 * beta2
