"""FC1 and FC2 of the variable-universe controller: their Mamdani definitions, the tables built
from them once, and the numba kernels that evaluate the tables each step.

FC1 (Section 3.2.2, Fig. 7-8, Eq. 23): two single-input Mamdani systems x_i -> alpha_i with
x_1 = |e|, x_2 = |ec| (each times an input gain, clipped to [0, 6]); Gaussian S, M, B centred
0, 3, 6 on the input, 0, 0.5, 1 on the output [0, 1]; rules S->S, M->M, B->B; centroid on the
output grid; alpha = max(alpha_1, alpha_2, alpha_floor).  alpha_i is a smooth function of one
clipped scalar, so it is tabulated once from the general engine (2401 points, linear
interpolation; within 2e-7 of the engine and of skfuzzy, see the oracle test).

FC2 (Table 1, Eqs. 24-29): inputs e = f_r - f and ec = df_r/dt - df/dt on [-5 alpha, 5 alpha];
outputs on [-3 beta_i, 3 beta_i]; seven evenly spaced triangles NB..PB, NB and PB shoulders;
min/min/max, centroid on the grid (`centroid.py`).  Scaling the universes is exact
normalisation: FC2(e, ec; alpha, beta) = beta * FC2n(e / alpha, ec / alpha), FC2n on [-5, 5] ->
[-3, 3].  At most 2 x 2 rules fire; delta_d and delta_k share the firing strengths.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Tuple

import numpy as np
from vuf_msgs_py.jit import kernel

from .centroid import C_PARTS, SevenSetCentroid, centroid
from .fuzzy import DEFAULT_GRID_POINTS, Gaussian, MamdaniSystem, Rule, Variable, seven_sets
from .packed import pack, part, part2d
from .rulebase import RuleBase, load_rule_base

FC1_INPUT_MAX = 6.0
U_INIT = 5.0   # FC2 input universe [-5, 5] before scaling (Eq. 25)
V_INIT = 3.0   # FC2 output universe [-3, 3] before scaling (Eq. 25)
#: sigma such that neighbouring Gaussians (spacing 3 on the input, 0.5 on the output) cross at 0.5
SIGMA_IN_DEFAULT = 1.5 / math.sqrt(2.0 * math.log(2.0))
SIGMA_OUT_DEFAULT = 0.25 / math.sqrt(2.0 * math.log(2.0))
FC1_TABLE_POINTS = 2401
# parts of a packed FC2 table after the centroid's (`Fc2.table`)
F2_D_MASK, F2_K_MASK, F2_MIRROR, F2_VERTEX, F2_INV_WIDTH = range(C_PARTS, C_PARTS + 5)


def fc1_system(sigma_in: float = SIGMA_IN_DEFAULT, sigma_out: float = SIGMA_OUT_DEFAULT,
               grid_points: int = DEFAULT_GRID_POINTS) -> MamdaniSystem:
    """One FC1 channel x -> alpha (the engine's definition; FC1 tabulates it)."""
    x = Variable("x", 0.0, FC1_INPUT_MAX, (("S", Gaussian(0.0, sigma_in)), ("M", Gaussian(3.0, sigma_in)),
                                           ("B", Gaussian(6.0, sigma_in))))
    a = Variable("alpha", 0.0, 1.0, (("S", Gaussian(0.0, sigma_out)), ("M", Gaussian(0.5, sigma_out)),
                                     ("B", Gaussian(1.0, sigma_out))))
    return MamdaniSystem([x], [a], [Rule((("x", s),), (("alpha", s),)) for s in ("S", "M", "B")],
                         grid_points)


def fc2_system(rule_base: RuleBase, grid_points: int = DEFAULT_GRID_POINTS) -> MamdaniSystem:
    """Normalised FC2 (e, ec on [-5, 5]; delta_d, delta_k on [-3, 3]) for the general engine."""
    inputs = [Variable(name, -U_INIT, U_INIT, seven_sets(U_INIT)) for name in ("e", "ec")]
    outputs = [Variable(name, -V_INIT, V_INIT, seven_sets(V_INIT)) for name in ("delta_d", "delta_k")]
    return MamdaniSystem(inputs, outputs, rule_base.mamdani_rules(), grid_points)


@kernel
def fc1_phi(t, x):
    """alpha_i for one FC1 input x (clipped to [0, 6]) from the table t (`Fc1.table`)."""
    if x <= 0.0:
        return t[1]
    if x >= FC1_INPUT_MAX:
        return t[t.size - 1]
    if not x == x:
        raise ValueError("FC1 input is NaN")
    p = x * t[0]
    k = int(p)
    y0 = t[k + 1]
    return y0 + (t[k + 2] - y0) * (p - k)


@kernel
def fc1_alpha(t, x1, x2, floor):
    """Eq. 23 with a floor: alpha = max(alpha_1, alpha_2, floor)."""
    a1, a2 = fc1_phi(t, x1), fc1_phi(t, x2)
    a = a1 if a1 > a2 else a2
    return a if a > floor else floor


class Fc1:
    """alpha = max(phi(x1), phi(x2), floor), phi tabulated from `fc1_system`."""

    def __init__(self, sigma_in: float = SIGMA_IN_DEFAULT, sigma_out: float = SIGMA_OUT_DEFAULT,
                 grid_points: int = DEFAULT_GRID_POINTS, table_points: int = FC1_TABLE_POINTS) -> None:
        self.system = fc1_system(sigma_in, sigma_out, grid_points)
        x = np.linspace(0.0, FC1_INPUT_MAX, table_points)
        values = self.system.evaluate(x=x)["alpha"]
        # [1 / dx, phi at the grid, phi(6) once more so that x = 6 needs no special case]
        self.table = np.concatenate([[(table_points - 1) / FC1_INPUT_MAX], values, values[-1:]])

    def phi(self, x: float) -> float:
        return fc1_phi(self.table, float(x))

    def alpha(self, x1: float, x2: float, floor: float) -> float:
        return fc1_alpha(self.table, float(x1), float(x2), float(floor))


@kernel
def _locate(x, vertex, inv_width):
    """Block i (vertex[i] <= x <= vertex[i+1], x clipped to [-5, 5]) and its two memberships,
    measured from their own vertex as the triangles define them (so 1e-12 keeps its precision)."""
    x = -U_INIT if x < -U_INIT else (U_INIT if x > U_INIT else x)
    if not x == x:
        raise ValueError("FC2 input is NaN")
    i = int((x + U_INIT) * (1.0 / (U_INIT / 3.0)))
    if i > 5:
        i = 5
    if x < vertex[i]:
        i -= 1
    elif x > vertex[i + 1]:
        i += 1
    return i, (vertex[i + 1] - x) * inv_width[i], (x - vertex[i]) * inv_width[i]


@kernel
def _cuts(cuts, mask, b, w0, w1, w2, w3):
    """Cut of each output label into cuts (7): the max firing strength of the block's cells
    claiming it (mask: a row of 7 label flags per block cell)."""
    cuts[:] = 0.0
    for q in range(4):
        w = w0 if q == 0 else (w1 if q == 1 else (w2 if q == 2 else w3))
        for lab in range(7):
            if mask[(4 * b + q) * 7 + lab] != 0.0 and w > cuts[lab]:
                cuts[lab] = w
    return cuts


@kernel
def fc2_evaluate(t, work, e, ec, alpha, beta1, beta2):
    """(delta_d, delta_k) at crisp e, ec with universe scale alpha and output scales beta1, beta2
    (work: 14 floats of scratch, so that a step allocates nothing)."""
    vertex, inv_width = part(t, F2_VERTEX), part(t, F2_INV_WIDTH)
    i, t0, tt = _locate(e / alpha, vertex, inv_width)
    j, u0, u = _locate(ec / alpha, vertex, inv_width)
    b = j * 6 + i
    w0 = t0 if t0 < u0 else u0      # cell (e = i,   ec = j)
    w1 = t0 if t0 < u else u        # cell (e = i,   ec = j+1)
    w2 = tt if tt < u0 else u0      # cell (e = i+1, ec = j)
    w3 = tt if tt < u else u        # cell (e = i+1, ec = j+1)
    # delta_k's cuts mirror delta_d's in most blocks: then one centroid serves both
    mirror = part(t, F2_MIRROR)[b] != 0.0
    dd = dk = 0.0
    for out in range(1 if mirror else 2):   # one call site of the centroid, compiled in once
        cuts = _cuts(work[7 * out:7 * out + 7], part(t, F2_D_MASK if out == 0 else F2_K_MASK), b, w0, w1, w2, w3)
        value = centroid(t, cuts)
        if out == 0:
            dd = value
        else:
            dk = value
    if mirror:
        return beta1 * dd, -beta2 * dd
    return beta1 * dd, beta2 * dk


def _fc2_parts(rule_base: RuleBase) -> list:
    """The rule parts of an FC2 table: label masks per block cell, mirror flags, the vertices."""
    dd_cells = rule_base.consequents("delta_d")
    dk_cells = rule_base.consequents("delta_k")
    d_mask, k_mask, mirror = np.zeros((36 * 4, 7)), np.zeros((36 * 4, 7)), np.zeros((1, 36))
    for j in range(6):          # ec block
        for i in range(6):      # e block
            b = j * 6 + i
            cells = [(j, i), (j + 1, i), (j, i + 1), (j + 1, i + 1)]
            d = [dd_cells[r][c] for r, c in cells]
            k = [dk_cells[r][c] for r, c in cells]
            mirror[0, b] = all(tuple(sorted(6 - x for x in dc)) == kc for dc, kc in zip(d, k))
            for q in range(4):
                d_mask[4 * b + q, list(d[q])] = 1.0
                k_mask[4 * b + q, list(k[q])] = 1.0
    step = U_INIT / 3.0
    vertex = [(i - 3) * step for i in range(7)]          # as fuzzy.seven_sets defines them
    inv_width = [1.0 / (vertex[i + 1] - vertex[i]) for i in range(6)]
    return [d_mask, k_mask, mirror, [vertex], [inv_width]]


class Fc2:
    """(delta_d, delta_k) = (beta1 * FC2n_d, beta2 * FC2n_k) at (e / alpha, ec / alpha)."""

    def __init__(self, rule_base: RuleBase, grid_points: int = DEFAULT_GRID_POINTS) -> None:
        self.rule_base = rule_base
        self.grid_points = int(grid_points)
        self.centroid = centroid_for(self.grid_points)
        c = self.centroid.table()
        own = pack(_fc2_parts(rule_base))
        view = getattr(part2d, "py_func", part2d)   # the same function as Python: compiles nothing
        parts = [view(c, i) for i in range(C_PARTS)] + [view(own, i) for i in range(5)]
        self.table = pack(parts)

    def __call__(self, e: float, ec: float, alpha: float, beta1: float, beta2: float) -> Tuple[float, float]:
        return fc2_evaluate(self.table, np.empty(14), float(e), float(ec), float(alpha), float(beta1), float(beta2))

    evaluate = __call__


@lru_cache(maxsize=4)
def centroid_for(grid_points: int) -> SevenSetCentroid:
    """Shared fast centroid per grid size (building one takes a fraction of a second)."""
    return SevenSetCentroid(grid_points)


@lru_cache(maxsize=8)
def fc1_for(sigma_in: float, sigma_out: float, grid_points: int) -> Fc1:
    return Fc1(sigma_in, sigma_out, grid_points)


@lru_cache(maxsize=8)
def fc2_for(rule_base: str, grid_points: int) -> Fc2:
    """FC2 for a rule base name or path (loaded and validated once per process)."""
    return Fc2(load_rule_base(rule_base), grid_points)
