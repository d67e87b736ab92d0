"""Model reference adaptive control of the force (Section 3.1, Eqs. 14-19).

Reference model (second order, unit DC gain):   y_m'' + 2 zeta omega_m y_m' + omega_m^2 y_m = omega_m^2 r
Error (Eq. 18):                                  e_d = (y' - y_m') + 2 (y - y_m)
Adaptive law (Eq. 15/19), normalised:            k_a' = -Gamma r e_d / (eps + r^2)
Control (Eq. 14):                                u = k_a r,  k_a(0) = 1

Here r = f_r, y = f and y' a filtered derivative of f.  The paper prints k' = Gamma r e_d
without fixing the sign; the minus sign is the one that converges for a positive plant gain
(f rises with u).  Unnormalised, the loop gain grows with r^2 (and k_e); dividing by
eps + r^2 makes one Gamma behave alike for any f_r: then du/dt = -Gamma' e_d with
Gamma' = Gamma r^2 / (eps + r^2), a PI law on the force error of the reference model.

Before contact (y below `contact_force`) nothing adapts and the reference model restarts
from the measured force at rest, so that k_a does not wind up during free motion.
Discretisation: backward Euler for the reference model (stable for any omega_m dt).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple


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
    active: bool = True


@dataclass(frozen=True)
class MracOutput:
    u: float
    k_a: float
    y_m: float
    e_d: float


def reference_model(y_m: float, y_m_dot: float, r: float, zeta: float, omega_m: float,
                    dt: float) -> Tuple[float, float]:
    """One backward-Euler step of y_m'' + 2 zeta omega_m y_m' + omega_m^2 y_m = omega_m^2 r."""
    w2 = omega_m * omega_m
    v = (y_m_dot + dt * w2 * (r - y_m)) / (1.0 + dt * (2.0 * zeta * omega_m + dt * w2))
    return y_m + dt * v, v


def mrac_update(y_m: float, y_m_dot: float, k_a: float, y: float, y_dot: float, r: float,
                active: bool, gamma: float, epsilon: float, zeta: float, omega_m: float,
                k_a_min: float, k_a_max: float, dt: float) -> Tuple[float, float, float, float, float]:
    """Kernel of `step`: returns (y_m, y_m_dot, k_a, u, e_d) after one period."""
    if not active:
        return y, 0.0, k_a, k_a * r, 0.0
    e_d = (y_dot - y_m_dot) + 2.0 * (y - y_m)
    k_a -= dt * gamma * r * e_d / (epsilon + r * r)
    if k_a < k_a_min:
        k_a = k_a_min
    elif k_a > k_a_max:
        k_a = k_a_max
    y_m, y_m_dot = reference_model(y_m, y_m_dot, r, zeta, omega_m, dt)
    return y_m, y_m_dot, k_a, k_a * r, e_d


def step(state: MracState, inputs: MracInputs, params, dt: float) -> Tuple[MracState, MracOutput]:
    """MRAC step; `params` provides mrac_gamma, mrac_epsilon, mrac_zeta, mrac_omega_m, k_a_min, k_a_max."""
    y_m, y_m_dot, k_a, u, e_d = mrac_update(
        state.y_m, state.y_m_dot, state.k_a, inputs.y, inputs.y_dot, inputs.r, inputs.active,
        params.mrac_gamma, params.mrac_epsilon, params.mrac_zeta, params.mrac_omega_m,
        params.k_a_min, params.k_a_max, dt)
    return MracState(y_m, y_m_dot, k_a), MracOutput(u, k_a, y_m, e_d)
