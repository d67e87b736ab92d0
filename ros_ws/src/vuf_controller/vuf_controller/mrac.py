"""Model reference adaptive control of the force (Section 3.1, Eqs. 14-19).

Reference model (second order, unit DC gain):   y_m'' + 2 zeta omega_m y_m' + omega_m^2 y_m = omega_m^2 r
Error (Eq. 18):                                  e_d = (y' - y_m') + c (y - y_m),   c = 2
Adaptive law (Eq. 15/19), normalised:            k_a' = -Gamma r e_d / (eps + r^2)
Control (Eq. 14):                                u = k_a r,  k_a(0) = 1

Here r = f_r, y = f and y' a filtered derivative of f.  The paper prints k' = Gamma r e_d
without fixing the sign; the minus sign is the one that converges for a positive plant gain
(f rises with u).  Unnormalised, the loop gain grows with r^2 (and k_e); dividing by
eps + r^2 makes one Gamma behave alike for any f_r: then du/dt = -Gamma' e_d with
Gamma' = Gamma r^2 / (eps + r^2), a PI law on the force error of the reference model.

**Strict positive realness.** The error e_d is the output error filtered by (s + c); the
Lyapunov argument behind Eq. 15 needs (s + c) W_m(s) to be strictly positive real, with
W_m = omega_m^2 / (s^2 + 2 zeta omega_m s + omega_m^2).  Re[(jw + c) conj(jw^2 ...)] works out to
c omega_m^2 + (2 zeta omega_m - c) w^2, positive for every w iff 0 < c <= 2 zeta omega_m: the
reference model must satisfy zeta omega_m >= c / 2 = 1 rad/s.  `spr_reason` states it;
ControllerParams refuses parameters that break it.

**No lock-out.** u = k_a r must never pull (u < 0 would retract a tool that should press), and
a tool that lost contact must come back.  So:

* k_a stays in [k_a_min, k_a_max] with k_a_min > 0 (a projection of the adaptive law onto a
  positive interval: the Lyapunov decrease is kept, since projection never increases the
  distance to the ideal gain if that lies in the interval);
* out of contact (y <= the contact threshold) nothing is adapted from the force error (there is
  none to learn from: f = 0 says nothing about the plant gain), the reference model restarts
  from the measured force, and k_a relaxes toward its neutral value 1 with time constant
  `leak_tau`.  A k_a driven low by an overshoot on a stiff wall therefore recovers within a few
  leak_tau of losing contact, u = k_a r > 0 drives the tool back, and the impedance filter
  brings it to the surface (measured failure this prevents: k_a < 0 after an overshoot, frozen
  while f = 0, the tool retracting to the delta_x limit for good).

Discretisation: backward Euler for the reference model (stable for any omega_m dt); the leak
is exact over dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from vuf_msgs_py.jit import kernel

C_ERROR = 2.0  # c of Eq. 18, e_d = e' + c e


def spr_reason(zeta: float, omega_m: float, c: float = C_ERROR) -> Optional[str]:
    """Why (s + c) W_m(s) is not strictly positive real, or None when it is."""
    if not (zeta > 0.0 and omega_m > 0.0):
        return f"the reference model needs zeta > 0 and omega_m > 0 (got {zeta}, {omega_m})"
    if 2.0 * zeta * omega_m < c:
        return (f"(s + {c:g}) W_m(s) is not strictly positive real: it needs 2 zeta omega_m >= {c:g}, "
                f"got 2 * {zeta:g} * {omega_m:g} = {2.0 * zeta * omega_m:g} rad/s")
    return None


@dataclass(frozen=True)
class MracState:
    y_m: float = 0.0
    y_m_dot: float = 0.0
    k_a: float = 1.0


@dataclass(frozen=True)
class MracInputs:
    y: float          # plant output (measured force f)
    y_dot: float      # its filtered derivative
    r: float          # reference (f_r)
    active: bool = True   # in contact: adapt; else relax k_a toward 1


@dataclass(frozen=True)
class MracOutput:
    u: float
    k_a: float
    y_m: float
    e_d: float


@kernel
def reference_model(y_m: float, y_m_dot: float, r: float, zeta: float, omega_m: float,
                    dt: float) -> Tuple[float, float]:
    """One backward-Euler step of y_m'' + 2 zeta omega_m y_m' + omega_m^2 y_m = omega_m^2 r."""
    w2 = omega_m * omega_m
    v = (y_m_dot + dt * w2 * (r - y_m)) / (1.0 + dt * (2.0 * zeta * omega_m + dt * w2))
    return y_m + dt * v, v


@kernel
def mrac_update(y_m: float, y_m_dot: float, k_a: float, y: float, y_dot: float, r: float,
                active: bool, gamma: float, epsilon: float, zeta: float, omega_m: float,
                k_a_min: float, k_a_max: float, leak_tau: float,
                dt: float) -> Tuple[float, float, float, float, float]:
    """Kernel of `step`: returns (y_m, y_m_dot, k_a, u, e_d) after one period."""
    if not active:
        k_a = 1.0 + (k_a - 1.0) * math.exp(-dt / leak_tau)
        return y, 0.0, k_a, k_a * r, 0.0
    e_d = (y_dot - y_m_dot) + C_ERROR * (y - y_m)
    k_a -= dt * gamma * r * e_d / (epsilon + r * r)
    if k_a < k_a_min:
        k_a = k_a_min
    elif k_a > k_a_max:
        k_a = k_a_max
    y_m, y_m_dot = reference_model(y_m, y_m_dot, r, zeta, omega_m, dt)
    return y_m, y_m_dot, k_a, k_a * r, e_d


def step(state: MracState, inputs: MracInputs, params, dt: float) -> Tuple[MracState, MracOutput]:
    """MRAC step; `params` provides mrac_gamma, mrac_epsilon, mrac_zeta, mrac_omega_m, k_a_min,
    k_a_max and mrac_leak_tau."""
    y_m, y_m_dot, k_a, u, e_d = mrac_update(
        state.y_m, state.y_m_dot, state.k_a, inputs.y, inputs.y_dot, inputs.r, inputs.active,
        params.mrac_gamma, params.mrac_epsilon, params.mrac_zeta, params.mrac_omega_m,
        params.k_a_min, params.k_a_max, params.mrac_leak_tau, dt)
    return MracState(y_m, y_m_dot, k_a), MracOutput(u, k_a, y_m, e_d)
