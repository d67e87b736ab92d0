"""Variable-universe fuzzy control: FC1 (universe contraction alpha), FC2 (delta_d, delta_k)
and how their outputs act on the impedance (Eq. 30), with the contact-stiffness and surface-rate
estimates the adaptation is floored by.  FC1 and FC2 themselves live in `vuf_fuzzy` (re-exported
here); every function a step runs is a numba kernel (`vuf_msgs_py.jit`), and the public
functions that take a params object only unpack it for their kernel.
"""
from __future__ import annotations

import math
from typing import Tuple

from vuf_msgs_py.jit import kernel

from .rulebase import LABELS
from .vuf_fuzzy import (FC1_INPUT_MAX, FC1_TABLE_POINTS, SIGMA_IN_DEFAULT, SIGMA_OUT_DEFAULT, U_INIT, V_INIT,
                        Fc1, Fc2, centroid_for, fc1_alpha, fc1_for, fc1_phi, fc1_system, fc2_evaluate, fc2_for,
                        fc2_system)


def beta(error: float, omega: float) -> float:
    """Output universe scale, Eq. 24: beta_i = |e_i| / U_init + omega."""
    return abs(error) / U_INIT + omega


@kernel
def sqrt(x):
    """math.sqrt as Python has it: a negative argument raises (numba's would return NaN)."""
    if x < 0.0:
        raise ValueError("math domain error")
    return math.sqrt(x)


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
    return adapt_impedance_kernel(d, k, delta_d, delta_k, contact, u, params.mode == "offset", params.d, params.k,
                                  params.fc2_scale, params.g_d, params.g_k, params.approach_damping,
                                  params.approach_speed, params.d_min, params.d_max, params.k_max, dt)


@kernel
def adapt_impedance_kernel(d, k, delta_d, delta_k, contact, u, offset, d0, k0, fc2_scale, g_d, g_k,
                           approach_damping, approach_speed, d_min, d_max, k_max, dt):
    """`adapt_impedance` on scalars (offset: the mode is offset; d0, k0: params.d, params.k)."""
    if offset:
        d = d0 * (1.0 + fc2_scale * delta_d)
        k = k0 * (1.0 + fc2_scale * delta_k)
    elif contact:
        # beta (Eq. 24) grows with |e| without bound: at most a factor e^(1/2) per step
        a = dt * g_d * delta_d
        b = dt * g_k * delta_k
        d = d * math.exp(-0.5 if a < -0.5 else (0.5 if a > 0.5 else a))
        k = k * math.exp(-0.5 if b < -0.5 else (0.5 if b > 0.5 else b))
    if not contact:
        d_search = approach_damping
        if approach_speed > 0.0 and abs(u) > d_search * approach_speed:
            d_search = abs(u) / approach_speed
        if d < d_search:
            d = d_search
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
    return stiffness_seen_kernel(s_ff, s_xx, f_dot, x_rate, contact, params.stiffness_tau, dt)


@kernel
def stiffness_seen_kernel(s_ff, s_xx, f_dot, x_rate, contact, stiffness_tau, dt):
    """`stiffness_seen` on scalars."""
    if contact and x_rate * x_rate > 4e-8:
        a = math.exp(-dt / stiffness_tau)
        s_ff = a * s_ff + (1.0 - a) * f_dot * f_dot
        s_xx = a * s_xx + (1.0 - a) * x_rate * x_rate
    k_seen = sqrt(s_ff / s_xx) if s_xx > 0.0 else 0.0
    return s_ff, s_xx, k_seen


@kernel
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


__all__ = ["LABELS", "adapt_impedance", "Fc1", "Fc2", "beta", "fc1_system", "fc2_system", "fc1_for", "fc2_for",
           "centroid_for", "stiffness_seen", "surface_rate", "FC1_INPUT_MAX", "FC1_TABLE_POINTS", "SIGMA_IN_DEFAULT",
           "SIGMA_OUT_DEFAULT", "U_INIT", "V_INIT", "fc1_alpha", "fc1_phi", "fc2_evaluate"]
