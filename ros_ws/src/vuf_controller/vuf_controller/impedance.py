"""Position-based impedance filter (Eq. 1, Eq. 30) and the filtered force derivative.

    m * ddx'' + d * ddx' + k * ddx = u - f,      commanded x = x_r + ddx

ddx > 0 presses further into the surface (+x); u = f_r for constant impedance, u = k_a f_r
with MRAC.  Discretised by backward Euler (unconditionally stable for any d, k >= 0, and the
steady states are exact: d * ddx' = u - f for k = 0).  The updates are numba kernels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

from vuf_msgs_py.jit import kernel


@dataclass(frozen=True)
class ImpedanceState:
    delta_x: float = 0.0
    delta_xd: float = 0.0


@dataclass(frozen=True)
class ImpedanceInputs:
    u: float
    f: float
    d: float
    k: float


@kernel
def impedance_update(delta_x: float, delta_xd: float, u: float, f: float, m: float, d: float,
                     k: float, dt: float, limit: float) -> Tuple[float, float]:
    """One backward-Euler step of Eq. 30; |delta_x| is held within `limit`."""
    v = (m * delta_xd + dt * (u - f - k * delta_x)) / (m + dt * (d + dt * k))
    x = delta_x + dt * v
    if x > limit:
        x, v = limit, 0.0
    elif x < -limit:
        x, v = -limit, 0.0
    return x, v


def step(state: ImpedanceState, inputs: ImpedanceInputs, params, dt: float) -> Tuple[ImpedanceState, ImpedanceState]:
    """Filter step; `params` provides m and delta_x_limit (d, k come with the inputs)."""
    x, v = impedance_update(state.delta_x, state.delta_xd, inputs.u, inputs.f, params.m,
                            inputs.d, inputs.k, dt, params.delta_x_limit)
    new = ImpedanceState(x, v)
    return new, new


@kernel
def derivative_update(f: float, f_filt: float, tau: float, dt: float) -> Tuple[float, float]:
    """Filtered derivative s / (tau s + 1): returns (new low-pass state z, df/dt estimate).

    z follows tau z' = f - z, discretised exactly over dt (zero-order hold on f); the estimate
    is z's rate over the period, (z_new - z) / dt, which is unbiased on a ramp (slope exactly)
    for any dt / tau.
    """
    z = f_filt + (1.0 - math.exp(-dt / tau)) * (f - f_filt)
    return z, (z - f_filt) / dt
