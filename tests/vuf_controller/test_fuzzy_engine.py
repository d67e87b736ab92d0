"""The general Mamdani engine against scikit-fuzzy 0.5.0: set shapes, inference, empty output."""
from __future__ import annotations

import math

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from vuf_controller.fuzzy import (Gaussian, MamdaniSystem, Rule, Trapezoidal, Triangular, Variable,
                                  augmented_centroid, evaluate_one)

pytestmark = pytest.mark.filterwarnings(
    "ignore:Passing more than 2 positional arguments to np.maximum:DeprecationWarning")  # skfuzzy 0.5.0 on numpy 2


def test_set_shapes_equal_skfuzzy():
    x = np.random.default_rng(0).uniform(-4.0, 4.0, 2001)
    x[:5] = [-1.0, 0.5, 2.0, 3.0, -4.0]          # on the break points
    assert np.array_equal(Triangular(-1.0, 0.5, 2.0)(x), fuzz.trimf(x, [-1.0, 0.5, 2.0]))
    assert np.array_equal(Trapezoidal(-1.0, 0.5, 2.0, 3.0)(x), fuzz.trapmf(x, [-1.0, 0.5, 2.0, 3.0]))
    np.testing.assert_allclose(Gaussian(0.3, 0.7)(x), fuzz.gaussmf(x, 0.3, 0.7), rtol=0, atol=1e-15)
    shoulder = Trapezoidal(-math.inf, -math.inf, -1.0, 0.0)(x)
    assert np.all(shoulder[x <= -1.0] == 1.0) and np.all(shoulder[x >= 0.0] == 0.0)


def _mixed_system():
    """Two inputs (Gaussian and trapezoid sets), one output (triangles and a Gaussian)."""
    a = Variable("a", 0.0, 10.0, (("lo", Gaussian(0.0, 2.0)), ("mid", Gaussian(5.0, 1.5)), ("hi", Gaussian(10.0, 2.5))))
    b = Variable("b", -1.0, 1.0, (("neg", Trapezoidal(-math.inf, -math.inf, -0.6, 0.1)),
                                  ("pos", Trapezoidal(-0.2, 0.4, math.inf, math.inf))))
    y = Variable("y", -2.0, 3.0, (("s", Triangular(-2.0, -1.0, 0.5)), ("m", Gaussian(0.8, 0.6)),
                                  ("l", Triangular(0.5, 2.0, 3.0))))
    rules = [Rule((("a", "lo"), ("b", "neg")), (("y", "s"),)),
             Rule((("a", "mid"),), (("y", "m"),)),
             Rule((("a", "hi"), ("b", "pos")), (("y", "l"),)),
             Rule((("a", "lo"), ("b", "pos")), (("y", "m"),))]
    return MamdaniSystem([a, b], [y], rules, grid_points=801)


def _mixed_skfuzzy():
    a = ctrl.Antecedent(np.linspace(0.0, 10.0, 100001), "a")
    b = ctrl.Antecedent(np.union1d(np.linspace(-1.0, 1.0, 2001), [-0.6, 0.1, -0.2, 0.4]), "b")
    y = ctrl.Consequent(np.linspace(-2.0, 3.0, 801), "y")
    a["lo"], a["mid"], a["hi"] = (fuzz.gaussmf(a.universe, m, s) for m, s in ((0, 2), (5, 1.5), (10, 2.5)))
    b["neg"] = fuzz.trapmf(b.universe, [-2.0, -2.0, -0.6, 0.1])
    b["pos"] = fuzz.trapmf(b.universe, [-0.2, 0.4, 2.0, 2.0])
    y["s"] = fuzz.trimf(y.universe, [-2.0, -1.0, 0.5])
    y["m"] = fuzz.gaussmf(y.universe, 0.8, 0.6)
    y["l"] = fuzz.trimf(y.universe, [0.5, 2.0, 3.0])
    rules = [ctrl.Rule(a["lo"] & b["neg"], y["s"]), ctrl.Rule(a["mid"], y["m"]),
             ctrl.Rule(a["hi"] & b["pos"], y["l"]), ctrl.Rule(a["lo"] & b["pos"], y["m"])]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def test_engine_equals_skfuzzy_control_api():
    """Gaussian and trapezoid sets, single- and two-antecedent rules, inputs beyond the universe."""
    engine, sim = _mixed_system(), _mixed_skfuzzy()
    rng = np.random.default_rng(3)
    a = rng.uniform(-2.0, 12.0, 40)
    b = rng.uniform(-1.5, 1.5, 40)
    got = engine.evaluate(a=a, b=b)["y"]
    for i in range(40):
        sim.input["a"], sim.input["b"] = a[i], b[i]
        sim.compute()
        assert abs(got[i] - sim.output["y"]) <= 1e-9 * 5.0, (a[i], b[i])


def test_crossing_points_matter():
    """Our aggregate includes the cut crossings, as skfuzzy's control API does; the centroid of the
    grid samples alone, defuzz(z, mu, 'centroid'), differs from both by more than 1e-6 of the range."""
    z = np.linspace(-3.0, 3.0, 1001)
    x = ctrl.Antecedent(np.linspace(0.0, 1.0, 101), "x")
    x["a"] = fuzz.trimf(x.universe, [0.0, 0.0, 1.0])
    x["b"] = fuzz.trimf(x.universe, [0.0, 1.0, 1.0])
    y = ctrl.Consequent(z, "y")
    mf = np.array([fuzz.trimf(z, [-2.0, -1.0, 0.0]), fuzz.trimf(z, [-1.0, 0.0, 1.0])])
    y["p"], y["q"] = mf
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem([ctrl.Rule(x["a"], y["p"]), ctrl.Rule(x["b"], y["q"])]))
    sim.input["x"] = 0.99                                    # cuts 0.01 (p) and 0.99 (q)
    sim.compute()
    cuts = np.array([[0.01, 0.99]])
    ours = augmented_centroid(z, mf, cuts)[0]
    grid_only = fuzz.defuzz(z, np.max(np.minimum(cuts.T, mf), axis=0), "centroid")
    assert abs(ours - sim.output["y"]) <= 1e-12
    assert abs(grid_only - sim.output["y"]) > 1e-6 * 6.0


def test_no_rule_fires_output_is_zero():
    x = Variable("x", 0.0, 10.0, (("low", Triangular(0.0, 1.0, 2.0)), ("high", Triangular(8.0, 9.0, 10.0))))
    y = Variable("y", 1.0, 5.0, (("a", Triangular(1.0, 2.0, 3.0)), ("b", Triangular(3.0, 4.0, 5.0))))
    system = MamdaniSystem([x], [y], [Rule((("x", "low"),), (("y", "a"),)), Rule((("x", "high"),), (("y", "b"),))])
    assert evaluate_one(system, {"x": 5.0})["y"] == 0.0          # a gap: 0, not NaN, not the universe centre
    assert evaluate_one(system, {"x": 1.0})["y"] == pytest.approx(2.0, abs=1e-12)
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem([
        ctrl.Rule(_ante(x)["low"], _cons(y)["a"])]))
    sim.input["x"] = 5.0
    sim.compute()
    assert "y" not in sim.output      # skfuzzy leaves the output out; we make it an explicit 0


def _ante(var):
    a = ctrl.Antecedent(np.linspace(var.lo, var.hi, 1001), var.name)
    for label, mf in var.sets:
        a[label] = mf(a.universe)
    return a


def _cons(var):
    c = ctrl.Consequent(np.linspace(var.lo, var.hi, 1001), var.name)
    for label, mf in var.sets:
        c[label] = mf(c.universe)
    return c


def test_batch_shapes_and_clipping():
    system = _mixed_system()
    out = system.evaluate(a=np.full((3, 4), 20.0), b=np.zeros((3, 4)))["y"]
    assert out.shape == (3, 4)
    assert np.all(out == system.evaluate(a=np.full((3, 4), 10.0), b=np.zeros((3, 4)))["y"])


def test_rule_validation_names_the_bad_label():
    x = Variable("x", 0.0, 1.0, (("lo", Triangular(0.0, 0.0, 1.0)),))
    y = Variable("y", 0.0, 1.0, (("lo", Triangular(0.0, 0.0, 1.0)),))
    with pytest.raises(ValueError, match="unknown label 'LO' for input 'x'"):
        MamdaniSystem([x], [y], [Rule((("x", "LO"),), (("y", "lo"),))])
    with pytest.raises(ValueError, match="unknown output variable 'z'"):
        MamdaniSystem([x], [y], [Rule((("x", "lo"),), (("z", "lo"),))])
    with pytest.raises(ValueError, match="a <= b <= c <= d"):
        Trapezoidal(1.0, 0.0, 2.0, 3.0)
