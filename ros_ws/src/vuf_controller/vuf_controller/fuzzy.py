"""Vectorised Mamdani inference (numpy): fuzzy sets, variables, rules, centroid.

Semantics (DESIGN §5, checked against scikit-fuzzy 0.5.0's control API in the tests):

* crisp inputs are clipped to their universe, memberships are evaluated exactly;
* AND = min, implication = min (clipping), aggregation = max;
* each output variable lives on a uniform grid (default 1001 points); the crisp output is the
  exact centroid of the piecewise-linear aggregate (each segment's trapezoid area and first
  moment, summed).  The aggregate's points are the grid plus, for every clipped consequent set,
  the points where its grid-interpolated membership crosses its cut level — the points
  skfuzzy's ``ControlSystemSimulation`` inserts.  Without them the result differs from
  skfuzzy's by up to ~2e-6 of the range at 1001 points (measured);
* if no rule fires (zero aggregate area) the output is exactly 0.

All set shapes are unimodal, so a cut crosses a sampled set at most twice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Mapping, Sequence, Tuple

import numpy as np

DEFAULT_GRID_POINTS = 1001
_CHUNK = 1024


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoid a <= b <= c <= d (0 outside [a, d], 1 on [b, c]).

    A left shoulder has a = b = -inf, a right shoulder c = d = +inf.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self) -> None:
        if not (self.a <= self.b <= self.c <= self.d):
            raise ValueError(f"trapezoid needs a <= b <= c <= d, got {self.a, self.b, self.c, self.d}")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.ones_like(x)
        if self.a != self.b:
            rise = x < self.b
            y = np.where(rise, (x - self.a) / (self.b - self.a), y)
        if self.c != self.d:
            fall = x > self.c
            y = np.where(fall, (self.d - x) / (self.d - self.c), y)
        return np.where((x < self.a) | (x > self.d), 0.0, np.clip(y, 0.0, 1.0))


def Triangular(a: float, b: float, c: float) -> Trapezoidal:
    """Triangle with feet a, c and peak b (a trapezoid with b = c)."""
    return Trapezoidal(a, b, b, c)


@dataclass(frozen=True)
class Gaussian:
    """exp(-(x - mean)^2 / (2 sigma^2))."""

    mean: float
    sigma: float

    def __post_init__(self) -> None:
        if not self.sigma > 0.0:
            raise ValueError(f"Gaussian sigma must be > 0, got {self.sigma}")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.exp(-((x - self.mean) ** 2) / (2.0 * self.sigma ** 2))


@dataclass(frozen=True)
class Variable:
    """A linguistic variable: universe [lo, hi] and labelled sets."""

    name: str
    lo: float
    hi: float
    sets: Tuple[Tuple[str, object], ...]

    def __post_init__(self) -> None:
        if not self.lo < self.hi:
            raise ValueError(f"variable {self.name!r}: universe needs lo < hi, got [{self.lo}, {self.hi}]")

    @property
    def labels(self) -> Tuple[str, ...]:
        return tuple(label for label, _ in self.sets)


@dataclass(frozen=True)
class Rule:
    """IF all (variable is label) THEN each (output is label); AND = min."""

    antecedents: Tuple[Tuple[str, str], ...]
    consequents: Tuple[Tuple[str, str], ...]


def seven_sets(half_width: float) -> Tuple[Tuple[str, object], ...]:
    """NB..PB evenly spaced on [-half_width, half_width]; NB and PB saturate at the ends."""
    step = half_width / 3.0
    centres = [(i - 3) * step for i in range(7)]
    sets = [("NB", Trapezoidal(-math.inf, -math.inf, centres[0], centres[1]))]
    for i, label in enumerate(("NM", "NS", "ZO", "PS", "PM"), start=1):
        sets.append((label, Triangular(centres[i - 1], centres[i], centres[i + 1])))
    sets.append(("PB", Trapezoidal(centres[5], centres[6], math.inf, math.inf)))
    return tuple(sets)


class MamdaniSystem:
    """Min-max Mamdani inference with grid centroid; batch evaluation over numpy arrays."""

    def __init__(self, inputs: Sequence[Variable], outputs: Sequence[Variable],
                 rules: Sequence[Rule], grid_points: int = DEFAULT_GRID_POINTS) -> None:
        if int(grid_points) < 3:
            raise ValueError(f"grid_points must be >= 3, got {grid_points}")
        self.inputs = {v.name: v for v in inputs}
        self.outputs = {v.name: v for v in outputs}
        self.rules = tuple(rules)
        self.grid_points = int(grid_points)
        self._check_rules()
        self.grids: Dict[str, np.ndarray] = {}
        self.sampled: Dict[str, np.ndarray] = {}
        self.used: Dict[str, Tuple[int, ...]] = {}
        for name, var in self.outputs.items():
            z = np.linspace(var.lo, var.hi, self.grid_points)
            self.grids[name] = z
            self.sampled[name] = np.array([mf(z) for _, mf in var.sets])
            labels = var.labels
            self.used[name] = tuple(sorted({labels.index(lab) for r in self.rules
                                            for out, lab in r.consequents if out == name}))

    def _check_rules(self) -> None:
        for n, rule in enumerate(self.rules):
            for role, table, pairs in (("input", self.inputs, rule.antecedents),
                                       ("output", self.outputs, rule.consequents)):
                for var, label in pairs:
                    if var not in table:
                        raise ValueError(f"rule {n}: unknown {role} variable {var!r}")
                    if label not in table[var].labels:
                        raise ValueError(f"rule {n}: unknown label {label!r} for {role} {var!r} "
                                         f"(expected one of {table[var].labels})")

    def memberships(self, name: str, x: np.ndarray) -> Dict[str, np.ndarray]:
        """Membership of each label of input `name` at x (clipped to the universe)."""
        var = self.inputs[name]
        xc = np.clip(np.asarray(x, dtype=float), var.lo, var.hi)
        return {label: mf(xc) for label, mf in var.sets}

    def cuts(self, **inputs: np.ndarray) -> Dict[str, np.ndarray]:
        """Per output: array (len(used labels), B) of aggregated firing strengths (max of min)."""
        mu = {name: self.memberships(name, np.atleast_1d(inputs[name])) for name in self.inputs}
        size = np.broadcast(*[np.atleast_1d(inputs[n]) for n in self.inputs]).shape
        out = {name: np.zeros((len(var.sets),) + size) for name, var in self.outputs.items()}
        for rule in self.rules:
            w = np.ones(size)
            for var, label in rule.antecedents:
                w = np.minimum(w, mu[var][label])
            for var, label in rule.consequents:
                j = self.outputs[var].labels.index(label)
                np.maximum(out[var][j], w, out=out[var][j])
        return {name: out[name][list(self.used[name])] for name in self.outputs}

    def evaluate(self, **inputs: np.ndarray) -> Dict[str, np.ndarray]:
        """Crisp outputs for (broadcast) crisp inputs; shape follows the inputs."""
        cuts = self.cuts(**inputs)
        result = {}
        for name in self.outputs:
            c = cuts[name]
            shape = c.shape[1:]
            flat = c.reshape(c.shape[0], -1).T
            result[name] = self.defuzzify(name, flat).reshape(shape)
        return result

    def defuzzify(self, name: str, cuts: np.ndarray) -> np.ndarray:
        """Centroid for cuts of shape (B, len(used labels)); 0 where nothing fires."""
        z = self.grids[name]
        mf = self.sampled[name][list(self.used[name])]
        cuts = np.atleast_2d(np.asarray(cuts, dtype=float))
        out = np.empty(cuts.shape[0])
        for start in range(0, cuts.shape[0], _CHUNK):
            out[start:start + _CHUNK] = augmented_centroid(z, mf, cuts[start:start + _CHUNK])
        return out


def crossing_points(z: np.ndarray, mf: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Where the grid-interpolated unimodal set `mf` crosses level `cut` (B,) -> (B, 2), NaN if none.

    Rising crossing: cell (k-1, k) with k the first index where mf >= cut; falling: cell
    (k, k+1) with k the last such index.  Zero cuts give none (their crossings sit on grid
    points, where they change nothing).
    """
    peak = int(np.argmax(mf))
    n = mf.size
    res = np.full((cut.size, 2), np.nan)
    live = (cut > 0.0) & (cut <= mf[peak])
    rise = np.searchsorted(mf[:peak + 1], cut, side="left")
    ok = live & (rise > 0)
    k = rise[ok]
    res[ok, 0] = z[k - 1] + (cut[ok] - mf[k - 1]) * (z[k] - z[k - 1]) / (mf[k] - mf[k - 1])
    tail = np.searchsorted(mf[peak:][::-1], cut, side="left")
    ok = live & (tail > 0)
    k = n - 1 - tail[ok]
    res[ok, 1] = z[k] + (cut[ok] - mf[k]) * (z[k + 1] - z[k]) / (mf[k + 1] - mf[k])
    return res


def augmented_integrals(z: np.ndarray, mf: np.ndarray, cuts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Area and first moment of max_j min(cut_j, mf_j) on the grid plus cut crossings; (B, J) -> (B,), (B,)."""
    b, j = cuts.shape
    if j == 0:
        return np.zeros(b), np.zeros(b)
    cross = np.concatenate([crossing_points(z, mf[i], cuts[:, i]) for i in range(j)], axis=1)
    cross = np.where(np.isnan(cross), z[0], cross)  # duplicates of z[0] add zero-width segments
    grid_vals = np.max(np.minimum(cuts[:, :, None], mf[None, :, :]), axis=1)
    interp = np.stack([np.interp(cross, z, mf[i]) for i in range(j)], axis=1)
    cross_vals = np.max(np.minimum(cuts[:, :, None], interp), axis=1)
    x = np.concatenate([np.broadcast_to(z, (b, z.size)), cross], axis=1)
    y = np.concatenate([grid_vals, cross_vals], axis=1)
    order = np.argsort(x, axis=1, kind="stable")
    x = np.take_along_axis(x, order, axis=1)
    y = np.take_along_axis(y, order, axis=1)
    x1, x2, y1, y2 = x[:, :-1], x[:, 1:], y[:, :-1], y[:, 1:]
    dx = x2 - x1
    area = (0.5 * dx * (y1 + y2)).sum(axis=1)
    moment = (dx / 6.0 * (y1 * (2.0 * x1 + x2) + y2 * (x1 + 2.0 * x2))).sum(axis=1)
    return area, moment


def augmented_centroid(z: np.ndarray, mf: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """Centroid of max_j min(cut_j, mf_j) on the grid plus cut crossings; (B, J) -> (B,), 0 if empty."""
    area, moment = augmented_integrals(z, mf, cuts)
    safe = np.where(area > 0.0, area, 1.0)
    return np.where(area > 0.0, moment / safe, 0.0)


def evaluate_one(system: MamdaniSystem, inputs: Mapping[str, float]) -> Dict[str, float]:
    """Scalar convenience wrapper around `MamdaniSystem.evaluate`."""
    res = system.evaluate(**{k: np.array([float(v)]) for k, v in inputs.items()})
    return {k: float(v[0]) for k, v in res.items()}
