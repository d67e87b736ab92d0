"""Fuzzy terminal sliding-mode adaptive impedance control: a RECONSTRUCTION (DESIGN §5).

The paper compares against its reference [15] without printing the law; this is the standard
structure DESIGN §5 prescribes, not the original:

    e = f_r - f,   sigma = integral of e dt   (anti-windup below; |sigma| <= sigma_max)
    s = sigma + (1 / beta_s) |e|^(p/q) sign(e),      p/q = 5/3   (nonsingular terminal surface)
    reaching law  s' = -k1 s - K_sw sat(s / phi)
    =>  e'* = -(q beta_s / p) |e|^(1 - p/q) (e + k1 s + K_sw sat(s / phi))
    command  x_c' = x_e'^ + (f_r' - e'*) / k_e^        (rough estimates k_e^, x_e'^, not the true ones)

since f = k_e (x - x_e) gives e' = f_r' - k_e (x' - x_e').  |e|^(1 - p/q) = |e|^(-2/3) is
singular at e = 0; it is held at e_eps^(-2/3) for |e| < e_eps (our choice).  |x_c'| <= v_max
in contact, <= min(v_max, v_approach) out of contact (f <= contact_force), and x_c' is
integrated into delta_x (commanded x = x_r + delta_x; x_r has no x motion here).

Anti-windup on sigma (our choices, DESIGN §5 asks for one "before and at contact"):

* before contact and after a loss of contact sigma = 0: nothing integrates free air;
* after a touch, sigma = 0 until |e| <= int_band |f_r| for the first time, then it integrates
  (conditional integration).  Why: with k_e^ != k_e the plant realises r e'* with
  r = k_e / k_e^, so on the rise s' = (1 - r) e - r k1 s; for r < 1 (k_e^ too high) an
  integrating sigma stores a positive s during the rise that only a negative e (an overshoot)
  can discharge: 33-37 % on the paper's surfaces with sigma integrating from the touch.  With
  sigma = 0 the rise follows (for |e| >= e_eps, K_sw held)
      e' = -r (q beta_s / p) (sign(e) |e|^(1/3) + k1 e / beta_s + |e|^(-2/3) K_sw sat(s / phi)),
  whose sign is that of -e for any r > 0: monotone but for the arm's lag and the sampling;
* while |x_c'| is saturated in the direction that e pushes it, sigma does not integrate.

K_sw in [0, K_max] adapts through a small Mamdani system on x1 = |s| / s_scale in [0, 1]
(S, M, B) and x2 = s s' / sdot_scale in [-1, 1] (N, Z, P) with output rate in [-1, 1]:
|s| B -> P;  s s' P -> P;  |s| S and s s' N or Z -> N;  |s| M and s s' N or Z -> Z.
So a large |s| or a growing |s| raises K_sw, a small |s| lowers it against chattering:
K_sw' = k_rate * K_max * rate.  The system is tabulated once (41 x 41, bilinear).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Tuple

import numpy as np

from vuf_msgs_py.jit import kernel

from .fuzzy import MamdaniSystem, Rule, Trapezoidal, Triangular, Variable

P_OVER_Q = 5.0 / 3.0
_TABLE_N = 41


def k_sw_system() -> MamdaniSystem:
    """The K_sw adaptation system (inputs s_abs, s_sdot; output rate)."""
    inf = math.inf
    x1 = Variable("s_abs", 0.0, 1.0, (("S", Trapezoidal(-inf, -inf, 0.0, 0.5)), ("M", Triangular(0.0, 0.5, 1.0)),
                                      ("B", Trapezoidal(0.5, 1.0, inf, inf))))
    three = (("N", Trapezoidal(-inf, -inf, -1.0, 0.0)), ("Z", Triangular(-1.0, 0.0, 1.0)),
             ("P", Trapezoidal(0.0, 1.0, inf, inf)))
    x2 = Variable("s_sdot", -1.0, 1.0, three)
    out = Variable("rate", -1.0, 1.0, three)
    rules = [Rule((("s_abs", "B"),), (("rate", "P"),)),
             Rule((("s_sdot", "P"),), (("rate", "P"),))]
    for size, level in (("S", "N"), ("M", "Z")):
        for trend in ("N", "Z"):
            rules.append(Rule((("s_abs", size), ("s_sdot", trend)), (("rate", level),)))
    return MamdaniSystem([x1, x2], [out], rules, grid_points=201)


@lru_cache(maxsize=1)
def k_sw_table() -> np.ndarray:
    """`k_sw_system` on a 41 x 41 grid (s_abs in [0, 1] by s_sdot in [-1, 1]), its last row and
    column repeated so that an input at the top needs no special case."""
    a = np.linspace(0.0, 1.0, _TABLE_N)
    b = np.linspace(-1.0, 1.0, _TABLE_N)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    table = k_sw_system().evaluate(s_abs=aa, s_sdot=bb)["rate"]
    table = np.concatenate([table, table[:, -1:]], axis=1)
    return np.ascontiguousarray(np.concatenate([table, table[-1:]], axis=0))


@kernel
def k_sw_rate_kernel(rows, x1, x2):
    """Bilinear interpolation of the table; inputs are clipped (NaN raises, as int(NaN) does)."""
    n1 = _TABLE_N - 1
    p = (0.0 if x1 < 0.0 else (1.0 if x1 > 1.0 else x1)) * n1
    q = ((-1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)) + 1.0) * 0.5 * n1
    if not (p == p and q == q):
        raise ValueError("K_sw fuzzy input is NaN")
    i, j = int(p), int(q)
    s, t = p - i, q - j
    lo = rows[i, j] + (rows[i + 1, j] - rows[i, j]) * s
    hi = rows[i, j + 1] + (rows[i + 1, j + 1] - rows[i, j + 1]) * s
    return lo + (hi - lo) * t


def k_sw_rate() -> Callable[[float, float], float]:
    """Bilinear interpolation of `k_sw_system` on a 41 x 41 table; inputs are clipped."""
    rows = k_sw_table()
    return lambda x1, x2: k_sw_rate_kernel(rows, float(x1), float(x2))


@dataclass(frozen=True)
class FtsmcState:
    sigma: float = 0.0
    k_sw: float = 0.0
    s_prev: float = 0.0
    started: bool = False
    touched: bool = False   # sigma integrates (in contact, |e| has come within int_band |f_r|)
    delta_x: float = 0.0


@dataclass(frozen=True)
class FtsmcInputs:
    f: float
    f_r: float
    f_r_dot: float = 0.0


@dataclass(frozen=True)
class FtsmcOutput:
    delta_x: float
    delta_xd: float
    s: float
    k_sw: float
    e: float
    edot_star: float


def ftsmc_update(sigma: float, k_sw: float, s_prev: float, started: bool, touched: bool, delta_x: float,
                 f: float, f_r: float, f_r_dot: float, params, dt: float) -> Tuple[float, ...]:
    """Kernel: returns (sigma, k_sw, s, delta_x, delta_xd, e, edot_star, touched).

    `touched` means "sigma integrates": set when, in contact (f > contact_force), |e| first
    comes within ftsmc_int_band * |f_r| of zero; cleared when contact is lost.  Until then sigma
    is 0 and K_sw is held (nothing integrates the approach and the rise), and out of contact the
    command is capped at the approach speed.  While the command is saturated in the error's
    direction sigma does not integrate (conditional integration).
    """
    p = params
    return ftsmc_kernel(sigma, k_sw, s_prev, started, touched, delta_x, f, f_r, f_r_dot, dt, k_sw_table(),
                        p.ftsmc_beta, p.contact_force, p.ftsmc_int_band, p.ftsmc_sigma_max, p.ftsmc_k_max,
                        p.ftsmc_k_rate, p.ftsmc_s_scale, p.ftsmc_sdot_scale, p.ftsmc_e_eps, p.ftsmc_phi,
                        p.ftsmc_k1, p.ftsmc_xe_dot_hat, p.ftsmc_k_e_hat, p.ftsmc_v_max, p.ftsmc_v_approach,
                        p.delta_x_limit)


@kernel
def ftsmc_kernel(sigma, k_sw, s_prev, started, touched, delta_x, f, f_r, f_r_dot, dt, rate_table, beta,
                 contact_force, int_band, sigma_max, k_max, k_rate, s_scale, sdot_scale, e_eps, phi, k1,
                 xe_dot_hat, k_e_hat, v_max, v_approach, limit):
    """`ftsmc_update` on scalars (the ftsmc_* parameters without their prefix) and the K_sw table."""
    e = f_r - f
    ae = abs(e)
    in_contact = f > contact_force
    integrating = in_contact and (touched or ae <= int_band * abs(f_r))
    if integrating:
        sigma += e * dt
    else:
        sigma = 0.0
    sigma = -sigma_max if sigma < -sigma_max else (sigma_max if sigma > sigma_max else sigma)
    powered = ae ** P_OVER_Q
    if math.isinf(powered) and not math.isinf(ae):   # Python's float power raises here, numba's gives inf
        raise OverflowError("numerical result out of range")
    s = sigma + math.copysign(powered, e) / beta
    if integrating:
        s_dot = (s - s_prev) / dt if (started and touched) else 0.0
        k_sw += dt * k_rate * k_max * k_sw_rate_kernel(rate_table, abs(s) / s_scale, s * s_dot / sdot_scale)
        k_sw = 0.0 if k_sw < 0.0 else (k_max if k_sw > k_max else k_sw)
    gain = (ae if ae > e_eps else e_eps) ** (1.0 - P_OVER_Q)
    ratio = s / phi
    sat = -1.0 if ratio < -1.0 else (1.0 if ratio > 1.0 else ratio)
    edot_star = -(beta / P_OVER_Q) * gain * (e + k1 * s + k_sw * sat)
    v = xe_dot_hat + (f_r_dot - edot_star) / k_e_hat
    v_max = v_max if in_contact else (v_approach if v_approach < v_max else v_max)
    if v > v_max or v < -v_max:
        v = math.copysign(v_max, v)
        if integrating and (v > 0.0) == (e > 0.0):
            sigma -= e * dt                 # conditional integration: no windup while saturated
    x = delta_x + dt * v
    if x > limit or x < -limit:
        x, v = math.copysign(limit, x), 0.0
    return sigma, k_sw, s, x, v, e, edot_star, integrating


def step(state: FtsmcState, inputs: FtsmcInputs, params, dt: float) -> Tuple[FtsmcState, FtsmcOutput]:
    """FTSMC step on its own (the controller's `strategies.step` uses the same kernel)."""
    sigma, k_sw, s, x, v, e, edot_star, touched = ftsmc_update(
        state.sigma, state.k_sw, state.s_prev, state.started, state.touched, state.delta_x,
        inputs.f, inputs.f_r, inputs.f_r_dot, params, dt)
    return FtsmcState(sigma, k_sw, s, True, touched, x), FtsmcOutput(x, v, s, k_sw, e, edot_star)
