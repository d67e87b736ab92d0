"""scikit-fuzzy 0.5.0 reference for FC1 and FC2: the test oracle and the bench's comparison.

Everything here is built from skfuzzy alone (fuzz.trimf / trapmf / gaussmf on the universes,
skfuzzy.control for the systems); only the rule list comes from our YAML (checked separately
against DESIGN's Table 1).  Two forms:

* `Fc1Control`, `Fc2Control`: skfuzzy.control Antecedent / Consequent / Rule /
  ControlSystemSimulation, the reference proper (slow: ~50 ms per FC2 call).
* `lowlevel_fc1`, `lowlevel_fc2`: the same Mamdani steps with skfuzzy's low-level API
  (interp_membership, fmin/fmax, interp_universe, union of points, skfuzzy's centroid), fast
  enough for 10,000 samples; the tests check it against the control API on a subset.

Input universes: FC2's antecedents use 1201 points on [-5, 5] plus the set vertices (so
skfuzzy's linear interpolation of the sampled sets is exact, and a membership that is exactly 0
stays 0: with the prose base an input of exactly 0 fires nothing); FC1's Gaussians use 60001
points on [0, 6] (interpolation error < 1e-9).  Output universes use our grid (1001 points).
Set centres are (i - 3) * half / 3, as our sets define them.
"""
from __future__ import annotations

from typing import Dict, Iterable, Sequence, Tuple

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl
from skfuzzy.defuzzify.defuzz import centroid as sk_centroid

LABELS = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
FC2_INPUT_POINTS = 1201
FC1_INPUT_POINTS = 60001


def centres(half: float) -> np.ndarray:
    """Set centres (i - 3) * half / 3, exactly as the sets are defined (0 is exactly 0)."""
    return (np.arange(7) - 3) * (half / 3.0)


def input_universe(half: float) -> np.ndarray:
    """1201 points on [-half, half] plus the set vertices, so interpolation is exact."""
    return np.union1d(np.linspace(-half, half, FC2_INPUT_POINTS), centres(half))


def seven_sets(x: np.ndarray, half: float) -> Dict[str, np.ndarray]:
    """NB..PB on [-half, half] sampled on x, with skfuzzy's membership functions."""
    c = centres(half)
    step = half / 3.0
    out = {"NB": fuzz.trapmf(x, [x[0] - 1.0, x[0] - 1.0, c[0], c[1]]),
           "PB": fuzz.trapmf(x, [c[5], c[6], x[-1] + 1.0, x[-1] + 1.0])}
    for i in range(1, 6):
        out[LABELS[i]] = fuzz.trimf(x, [c[i] - step, c[i], c[i] + step])
    return out


def three_gaussians(x: np.ndarray, centres: Sequence[float], sigma: float) -> Dict[str, np.ndarray]:
    return {label: fuzz.gaussmf(x, c, sigma) for label, c in zip("SMB", centres)}


def table_rules(rule_base) -> Tuple[Tuple[str, str, str | None, str | None], ...]:
    return tuple((r.e, r.ec, r.delta_d, r.delta_k) for r in rule_base.rules)


class Fc2Control:
    """FC2 through skfuzzy.control, universes [-5 alpha, 5 alpha] and [-3 beta_i, 3 beta_i]."""

    def __init__(self, rule_base, grid_points: int = 1001, alpha: float = 1.0,
                 beta1: float = 1.0, beta2: float = 1.0) -> None:
        xin = input_universe(5.0 * alpha)
        e, ec = ctrl.Antecedent(xin, "e"), ctrl.Antecedent(xin, "ec")
        dd = ctrl.Consequent(np.linspace(-3.0 * beta1, 3.0 * beta1, grid_points), "delta_d")
        dk = ctrl.Consequent(np.linspace(-3.0 * beta2, 3.0 * beta2, grid_points), "delta_k")
        for var, half in ((e, 5.0 * alpha), (ec, 5.0 * alpha), (dd, 3.0 * beta1), (dk, 3.0 * beta2)):
            for label, mf in seven_sets(var.universe, half).items():
                var[label] = mf
        rules = []
        for a, b, d_label, k_label in table_rules(rule_base):
            outs = tuple(v[lab] for v, lab in ((dd, d_label), (dk, k_label)) if lab is not None)
            rules.append(ctrl.Rule(e[a] & ec[b], outs if len(outs) > 1 else outs[0]))
        self.sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

    def __call__(self, e: float, ec: float) -> Tuple[float, float]:
        self.sim.input["e"] = float(e)
        self.sim.input["ec"] = float(ec)
        self.sim.compute()
        # skfuzzy leaves an output out when its aggregate is empty (no rule fired): that is 0
        return self.sim.output.get("delta_d", 0.0), self.sim.output.get("delta_k", 0.0)


class Fc1Control:
    """One FC1 channel x -> alpha through skfuzzy.control."""

    def __init__(self, sigma_in: float, sigma_out: float, grid_points: int = 1001) -> None:
        x = ctrl.Antecedent(np.linspace(0.0, 6.0, FC1_INPUT_POINTS), "x")
        a = ctrl.Consequent(np.linspace(0.0, 1.0, grid_points), "alpha")
        for label, mf in three_gaussians(x.universe, (0.0, 3.0, 6.0), sigma_in).items():
            x[label] = mf
        for label, mf in three_gaussians(a.universe, (0.0, 0.5, 1.0), sigma_out).items():
            a[label] = mf
        self.sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem([ctrl.Rule(x[s], a[s]) for s in "SMB"]))

    def __call__(self, x: float) -> float:
        self.sim.input["x"] = float(x)
        self.sim.compute()
        return self.sim.output.get("alpha", 0.0)


def _aggregate_centroid(z: np.ndarray, terms: Iterable[Tuple[np.ndarray, float]]) -> float:
    """CrispValueCalculator.find_memberships + defuzz, from skfuzzy's low-level functions."""
    terms = list(terms)
    points = [z]
    for mf, cut in terms:
        points.append(np.asarray(fuzz.interp_universe(z, mf, cut), dtype=float))
    universe = np.unique(np.concatenate(points))
    agg = np.zeros_like(universe)
    for mf, cut in terms:
        agg = np.fmax(agg, np.fmin(cut, fuzz.interp_membership(z, mf, universe)))
    if agg.sum() == 0.0:
        return 0.0
    # skfuzzy's centroid skips segments with y1 == y2 == 0, so leaving them out changes no sum
    nz = np.nonzero(agg)[0]
    lo, hi = max(nz[0] - 1, 0), min(nz[-1] + 2, universe.size)
    return float(sk_centroid(universe[lo:hi].tolist(), agg[lo:hi].tolist()))


def lowlevel_fc2(rule_base, e: np.ndarray, ec: np.ndarray, grid_points: int = 1001) -> np.ndarray:
    """(N, 2) normalised FC2 outputs (delta_d, delta_k) at inputs clipped to [-5, 5]."""
    xin = input_universe(5.0)
    z = np.linspace(-3.0, 3.0, grid_points)
    in_sets, out_sets = seven_sets(xin, 5.0), seven_sets(z, 3.0)
    e = np.clip(np.asarray(e, dtype=float), -5.0, 5.0)
    ec = np.clip(np.asarray(ec, dtype=float), -5.0, 5.0)
    mu_e = {lab: fuzz.interp_membership(xin, mf, e) for lab, mf in in_sets.items()}
    mu_ec = {lab: fuzz.interp_membership(xin, mf, ec) for lab, mf in in_sets.items()}
    cuts = [{}, {}]
    for a, b, d_label, k_label in table_rules(rule_base):
        w = np.fmin(mu_e[a], mu_ec[b])
        for n, lab in enumerate((d_label, k_label)):
            if lab is not None:
                cuts[n][lab] = np.fmax(cuts[n].get(lab, np.zeros_like(w)), w)
    out = np.zeros((e.size, 2))
    for i in range(e.size):
        for n in range(2):
            out[i, n] = _aggregate_centroid(z, ((out_sets[lab], float(c[i])) for lab, c in cuts[n].items()))
    return out


def lowlevel_fc1(x: np.ndarray, sigma_in: float, sigma_out: float, grid_points: int = 1001) -> np.ndarray:
    """phi(x) for x clipped to [0, 6]."""
    xin = np.linspace(0.0, 6.0, FC1_INPUT_POINTS)
    z = np.linspace(0.0, 1.0, grid_points)
    in_sets = three_gaussians(xin, (0.0, 3.0, 6.0), sigma_in)
    out_sets = three_gaussians(z, (0.0, 0.5, 1.0), sigma_out)
    x = np.clip(np.asarray(x, dtype=float), 0.0, 6.0)
    mu = {s: fuzz.interp_membership(xin, mf, x) for s, mf in in_sets.items()}
    return np.array([_aggregate_centroid(z, ((out_sets[s], float(mu[s][i])) for s in "SMB"))
                     for i in range(x.size)])
