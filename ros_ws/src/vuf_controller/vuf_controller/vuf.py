"""Variable-universe fuzzy control: FC1 (universe contraction alpha) and FC2 (delta_d, delta_k).

FC1 (Section 3.2.2, Fig. 7-8, Eq. 23): two single-input Mamdani systems x_i -> alpha_i with
x_1 = |e|, x_2 = |ec| (each times an input gain, clipped to [0, 6]); Gaussian S, M, B centred
0, 3, 6 on the input, 0, 0.5, 1 on the output [0, 1]; rules S->S, M->M, B->B; centroid on the
output grid; alpha = max(alpha_1, alpha_2, alpha_floor).  alpha_i is a smooth function of one
clipped scalar, so it is tabulated once from the general engine (2401 points, linear
interpolation; within 2e-7 of the engine and of skfuzzy, see the oracle test).

FC2 (Table 1, Eqs. 24-29): inputs e = f_r - f and ec = df_r/dt - df/dt on [-5 alpha, 5 alpha];
outputs on [-3 beta_i, 3 beta_i]; seven evenly spaced triangles NB..PB, NB and PB shoulders;
min/min/max, centroid on the grid.  Scaling the universes is exact normalisation:
FC2(e, ec; alpha, beta) = beta * FC2n(e / alpha, ec / alpha), FC2n on [-5, 5] -> [-3, 3].
At most 2 x 2 rules fire; delta_d and delta_k share the firing strengths.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable, Tuple

import numpy as np

from .centroid import SevenSetCentroid
from .fuzzy import DEFAULT_GRID_POINTS, Gaussian, MamdaniSystem, Rule, Variable, seven_sets
from .rulebase import LABELS, RuleBase, load_rule_base

FC1_INPUT_MAX = 6.0
U_INIT = 5.0   # FC2 input universe [-5, 5] before scaling (Eq. 25)
V_INIT = 3.0   # FC2 output universe [-3, 3] before scaling (Eq. 25)
#: sigma such that neighbouring Gaussians (spacing 3 on the input, 0.5 on the output) cross at 0.5
SIGMA_IN_DEFAULT = 1.5 / math.sqrt(2.0 * math.log(2.0))
SIGMA_OUT_DEFAULT = 0.25 / math.sqrt(2.0 * math.log(2.0))
FC1_TABLE_POINTS = 2401


def beta(error: float, omega: float) -> float:
    """Output universe scale, Eq. 24: beta_i = |e_i| / U_init + omega."""
    return abs(error) / U_INIT + omega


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


def adapt_impedance(d: float, k: float, delta_d: float, delta_k: float, contact: bool, u: float, params,
                    dt: float) -> Tuple[float, float]:
    """Eq. 30's d(t), k(t) from FC2's normalised outputs (delta_d, delta_k in [-3 beta, 3 beta]).

    The paper's V_init = [-3, 3] is a normalised universe; its physical meaning is ours:

    * ``integrate`` (default): in contact, d' = g_d d delta_d and k' = g_k k delta_k (the paper's
      "incremental values" read as relative rates), exact over dt: d <- d exp(g_d delta_d dt).
      Relative, because the damping a surface needs scales with its unknown stiffness (critical
      damping of m s^2 + d s + k_e is 2 sqrt(m k_e): 28 N*s/m at 100 N/m, 283 at 10^4), so the
      adaptation must cover decades at one rate.  Out of contact nothing adapts.  k0 = 0 keeps
      k = 0 (stiffness only rescales a stiffness the user chose).
    * ``offset``: d = d0 (1 + fc2_scale delta_d), k = k0 (1 + fc2_scale delta_k) (Eq. 30 read literally).

    Contact search (both modes): out of contact d >= max(approach_damping, |u| / approach_speed),
    so the tool approaches at u / d <= min(u / approach_damping, approach_speed) and first touches
    a surface of unknown stiffness slowly; from contact on, the rules take d where the surface
    needs it.  Bounds: d_min <= d <= d_max, 0 <= k <= k_max.
    """
    if params.mode == "offset":
        d = params.d * (1.0 + params.fc2_scale * delta_d)
        k = params.k * (1.0 + params.fc2_scale * delta_k)
    elif contact:
        # beta (Eq. 24) grows with |e| without bound: at most a factor e^(1/2) per step
        a = dt * params.g_d * delta_d
        b = dt * params.g_k * delta_k
        d = d * math.exp(-0.5 if a < -0.5 else (0.5 if a > 0.5 else a))
        k = k * math.exp(-0.5 if b < -0.5 else (0.5 if b > 0.5 else b))
    if not contact:
        d_search = params.approach_damping
        if params.approach_speed > 0.0 and abs(u) > d_search * params.approach_speed:
            d_search = abs(u) / params.approach_speed
        if d < d_search:
            d = d_search
    d_min, d_max, k_max = params.d_min, params.d_max, params.k_max
    d = d_min if d < d_min else (d_max if d > d_max else d)
    k = 0.0 if k < 0.0 else (k_max if k > k_max else k)
    return d, k


def stiffness_seen(s_ff: float, s_xx: float, f_dot: float, x_rate: float, contact: bool, params,
                   dt: float) -> Tuple[float, float, float]:
    """The contact stiffness the force loop sees, k^ = sqrt(<f'^2> / <x'^2>) over a window of
    `stiffness_tau` (exponential), from the force rate f' and the commanded offset rate x'
    relative to the surface's estimated rate (`surface_rate`), since f' = k_e (x' - x_e').

    Returns (s_ff, s_xx, k^).  Why: the force loop's speed is k_e / d (f' = (k_e / d)(u - f) on a
    resting surface) and above a few tens of rad/s the inner loop's lag makes it ring; the
    surface's stiffness is unknown, so the controller measures the gain it acts through.  A
    ratio of magnitudes, not a correlation: when the loop rings, f' and x' are near quadrature
    (the arm lags its command by ~90 degrees there) and <f' x'> vanishes.  Only samples in contact
    with |x'| > 0.2 mm/s carry information (else the sums are held).  While the surface-rate
    estimate lags a surface's real rate, k^ is off either way (high when x' crosses zero against
    a surface still moving, low while the tool follows it); the window and the 0.2 mm/s gate
    bound how long and how far.
    """
    if contact and x_rate * x_rate > 4e-8:
        a = math.exp(-dt / params.stiffness_tau)
        s_ff = a * s_ff + (1.0 - a) * f_dot * f_dot
        s_xx = a * s_xx + (1.0 - a) * x_rate * x_rate
    k_seen = math.sqrt(s_ff / s_xx) if s_xx > 0.0 else 0.0
    return s_ff, s_xx, k_seen


def surface_rate(v_e: float, x_rate: float, f_dot: float, k_seen: float, contact: bool, tau: float,
                 dt: float) -> float:
    """The surface's normal velocity x_e', estimated in contact as delta_x' - f' / k^ (the
    offset rate less the penetration rate the force shows, since f' = k_e (x' - x_e')),
    low-passed over `tau`; 0 out of contact (tau = 0: off, always 0).  While k^ is not yet
    known (0) the offset rate alone is used.

    Why: Eq. 30 damps the tool's own velocity, so on a surface moving at x_e' the steady force
    is u - d x_e' and an adaptive law must fight d x_e' through u; with d raised for a stiff
    surface that can need u < 0 (incline coming at 5.1 mm/s, d = 400: 2 N above f_r with u = 0).
    Damping the velocity relative to the surface's, d (delta_x' - v_e), removes that term.
    The correction -f' / k^ is what lets the estimate follow the surface rather than the tool:
    a low-pass of delta_x' alone lags the surface whenever the tool does not follow it (at the
    first touch, while the force changes), and with a stiff surface's high d that lag is force
    (d |x_e' - v_e|: ~1 N at 9,587 N/m on the 10 s sine with tau = 0.5 s, measured). With the
    correction, delta_x' - v_e is the penetration rate f' / k_e plus the surface's change over
    tau, so tau can be short (0.1 s) without cancelling the damping of the tool's own
    transients. The contact loop (m s^2 + d s tau s / (1 + tau s) + k_e) stays stable for any
    d, tau > 0 (Routh: (m + d tau) k_e tau > m tau k_e).
    """
    if tau <= 0.0 or not contact:
        return 0.0
    if k_seen > 0.0:
        x_rate = x_rate - f_dot / k_seen
    return v_e + (1.0 - math.exp(-dt / tau)) * (x_rate - v_e)


class Fc1:
    """alpha = max(phi(x1), phi(x2), floor), phi tabulated from `fc1_system`."""

    def __init__(self, sigma_in: float = SIGMA_IN_DEFAULT, sigma_out: float = SIGMA_OUT_DEFAULT,
                 grid_points: int = DEFAULT_GRID_POINTS, table_points: int = FC1_TABLE_POINTS) -> None:
        self.system = fc1_system(sigma_in, sigma_out, grid_points)
        x = np.linspace(0.0, FC1_INPUT_MAX, table_points)
        self.table = self.system.evaluate(x=x)["alpha"].tolist()
        self.table.append(self.table[-1])  # so that x = 6 needs no special case
        self.inv_dx = (table_points - 1) / FC1_INPUT_MAX
        self.phi = self._make_phi()

    def _make_phi(self) -> Callable[[float], float]:
        table, inv_dx, top = self.table, self.inv_dx, FC1_INPUT_MAX

        def phi(x: float) -> float:
            """alpha_i for one FC1 input x (clipped to [0, 6])."""
            if x <= 0.0:
                return table[0]
            if x >= top:
                return table[-1]
            p = x * inv_dx
            k = int(p)
            y0 = table[k]
            return y0 + (table[k + 1] - y0) * (p - k)

        return phi

    def alpha(self, x1: float, x2: float, floor: float) -> float:
        """Eq. 23 with a floor: alpha = max(alpha_1, alpha_2, floor)."""
        a1, a2 = self.phi(x1), self.phi(x2)
        a = a1 if a1 > a2 else a2
        return a if a > floor else floor


class Fc2:
    """(delta_d, delta_k) = (beta1 * FC2n_d, beta2 * FC2n_k) at (e / alpha, ec / alpha)."""

    def __init__(self, rule_base: RuleBase, grid_points: int = DEFAULT_GRID_POINTS) -> None:
        self.rule_base = rule_base
        self.grid_points = int(grid_points)
        self.centroid = centroid_for(self.grid_points)
        self.evaluate = self._make_evaluate()

    def __call__(self, e: float, ec: float, alpha: float, beta1: float, beta2: float) -> Tuple[float, float]:
        return self.evaluate(e, ec, alpha, beta1, beta2)

    def _make_evaluate(self) -> Callable[[float, float, float, float, float], Tuple[float, float]]:
        dd_cells = self.rule_base.consequents("delta_d")
        dk_cells = self.rule_base.consequents("delta_k")
        blocks = []
        for j in range(6):          # ec block
            for i in range(6):      # e block
                cells = [(j, i), (j + 1, i), (j, i + 1), (j + 1, i + 1)]
                d = tuple(dd_cells[r][c] for r, c in cells)
                k = tuple(dk_cells[r][c] for r, c in cells)
                mirror = all(tuple(sorted(6 - x for x in dc)) == kc for dc, kc in zip(d, k))
                d_labels = tuple(sorted({x for dc in d for x in dc}))
                k_labels = tuple(sorted({x for kc in k for x in kc}))
                single = all(len(c) <= 1 for c in d + k)
                # one label (or -1) per cell and output: the common case, unrolled below
                d1 = tuple(c[0] if c else -1 for c in d)
                k1 = tuple(c[0] if c else -1 for c in k)
                blocks.append((d, k, d_labels, k_labels, mirror, single, d1, k1))
        fast = self.centroid.fast
        step = U_INIT / 3.0
        vertex = [(i - 3) * step for i in range(7)]          # as fuzzy.seven_sets defines them
        inv_width = [1.0 / (vertex[i + 1] - vertex[i]) for i in range(6)]
        scale = 1.0 / step
        lo, hi = -U_INIT, U_INIT

        def evaluate(e: float, ec: float, alpha: float, beta1: float, beta2: float) -> Tuple[float, float]:
            """FC2 at crisp inputs e, ec with universe scale alpha and output scales beta1, beta2.

            Each input's block i (vertex[i] <= x <= vertex[i+1]) and its two memberships, measured
            from their own vertex as the triangles define them (so 1e-12 keeps its precision)."""
            x = e / alpha
            x = lo if x < lo else (hi if x > hi else x)
            i = int((x - lo) * scale)
            if i > 5:
                i = 5
            if x < vertex[i]:
                i -= 1
            elif x > vertex[i + 1]:
                i += 1
            t0 = (vertex[i + 1] - x) * inv_width[i]
            t = (x - vertex[i]) * inv_width[i]
            y = ec / alpha
            y = lo if y < lo else (hi if y > hi else y)
            j = int((y - lo) * scale)
            if j > 5:
                j = 5
            if y < vertex[j]:
                j -= 1
            elif y > vertex[j + 1]:
                j += 1
            u0 = (vertex[j + 1] - y) * inv_width[j]
            u = (y - vertex[j]) * inv_width[j]
            d, k, d_labels, k_labels, mirror, single, d1, k1 = blocks[j * 6 + i]
            w0 = t0 if t0 < u0 else u0      # cell (e = i,   ec = j)
            w1 = t0 if t0 < u else u        # cell (e = i,   ec = j+1)
            w2 = t if t < u0 else u0        # cell (e = i+1, ec = j)
            w3 = t if t < u else u          # cell (e = i+1, ec = j+1)
            cd = [0.0] * 7
            if single:
                a, b, c, g = d1
                if a >= 0 and w0 > cd[a]:
                    cd[a] = w0
                if b >= 0 and w1 > cd[b]:
                    cd[b] = w1
                if c >= 0 and w2 > cd[c]:
                    cd[c] = w2
                if g >= 0 and w3 > cd[g]:
                    cd[g] = w3
                dd = fast(d_labels, cd) if d_labels else 0.0
                if mirror:
                    return beta1 * dd, -beta2 * dd
                ck = [0.0] * 7
                a, b, c, g = k1
                if a >= 0 and w0 > ck[a]:
                    ck[a] = w0
                if b >= 0 and w1 > ck[b]:
                    ck[b] = w1
                if c >= 0 and w2 > ck[c]:
                    ck[c] = w2
                if g >= 0 and w3 > ck[g]:
                    ck[g] = w3
            else:
                ck = [0.0] * 7
                for w, dc, kc in zip((w0, w1, w2, w3), d, k):
                    for lab in dc:
                        if w > cd[lab]:
                            cd[lab] = w
                    for lab in kc:
                        if w > ck[lab]:
                            ck[lab] = w
                dd = fast(d_labels, cd) if d_labels else 0.0
                if mirror:
                    return beta1 * dd, -beta2 * dd
            dk = fast(k_labels, ck) if k_labels else 0.0
            return beta1 * dd, beta2 * dk

        return evaluate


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


__all__ = ["LABELS", "adapt_impedance", "Fc1", "Fc2", "beta", "fc1_system", "fc2_system", "fc1_for", "fc2_for", "centroid_for"]
