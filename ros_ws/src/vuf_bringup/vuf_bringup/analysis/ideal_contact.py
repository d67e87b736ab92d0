"""The impedance law on a perfect arm: the 1-D closed loop that bounds what any plant can do.

With ideal position tracking the tool obeys the impedance law itself,
m·ẍ + d·ẋ + k·x = f_r − f (Eq. 1 with x the offset from the start), and the wall gives
f = k_e·(x − gap) once x passes the gap (DESIGN §4). From rest the tool accelerates towards
the wall in free space, then rings on the spring k_e. Both phases are linear, so each is solved
exactly with the matrix exponential; the overshoot is the peak force above f_r. `vuf paper`
reports it next to the plane claim: an overshoot the perfect loop already has is physics of the
approach (gap and entry speed), not of our arm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq, minimize_scalar


@dataclass(frozen=True)
class IdealContact:
    entry_time_s: float
    entry_speed_m_s: float
    peak_force_N: float  # supremum of the contact force over all time
    overshoot_N: float  # peak force − f_r (0 when the force never exceeds f_r)


def _phase(m: float, d: float, stiffness: float, forcing: float):
    """x(t), ẋ(t) of m·ẍ + d·ẋ + stiffness·x = forcing from a given state, exactly."""
    a = np.array([[0.0, 1.0, 0.0], [-stiffness / m, -d / m, forcing / m], [0.0, 0.0, 0.0]])

    def at(t: float, x0: float, v0: float):
        x, v, _ = expm(a * t) @ np.array([x0, v0, 1.0])
        return float(x), float(v)
    return at


def ideal_contact(m: float, d: float, k: float, k_e: float, f_r: float, gap: float,
                  horizon_s: float = 30.0) -> IdealContact:
    """The perfect-tracking contact from rest, `gap` (m) short of a wall of stiffness k_e."""
    for name, value in (("m", m), ("d", d), ("k_e", k_e), ("f_r", f_r), ("gap", gap)):
        if not value > 0.0:
            raise ValueError(f"{name} = {value!r}: expected > 0")
    if k < 0.0:
        raise ValueError(f"k = {k!r}: expected >= 0")
    if k > 0.0 and f_r / k <= gap:
        raise ValueError(f"with k = {k} the free tool rests at {f_r / k} m, short of the {gap} m gap: no contact")
    free = _phase(m, d, k, f_r)
    grid = np.linspace(0.0, horizon_s, 3001)
    reached = [t for t in grid if free(t, 0.0, 0.0)[0] >= gap]
    if not reached:
        raise ValueError(f"the tool does not reach the wall within {horizon_s} s")
    hi = reached[0]
    t_c = brentq(lambda t: free(t, 0.0, 0.0)[0] - gap, hi - (grid[1] - grid[0]), hi, xtol=1e-14)
    v_c = free(t_c, 0.0, 0.0)[1]
    # In contact: m·ẍ + d·ẋ + (k + k_e)·x = f_r + k_e·gap, with z = x − gap from the wall.
    pressed = _phase(m, d, k + k_e, f_r + k_e * gap - (k + k_e) * gap)

    def force(t: float) -> float:
        return k_e * pressed(t, 0.0, v_c)[0]
    period = 2.0 * np.pi * np.sqrt(m / (k + k_e))
    ts = np.linspace(0.0, 2.0 * period, 4001)
    forces = [force(t) for t in ts]
    i = int(np.argmax(forces))
    lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
    best = minimize_scalar(lambda t: -force(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    # the supremum over all time: a ring that never comes back above its rest force (over-
    # damped) creeps up to it
    rest = k_e * (f_r - k * gap) / (k + k_e)
    peak = max(-best.fun, forces[i], rest)
    return IdealContact(float(t_c), float(v_c), float(peak), max(0.0, float(peak) - f_r))
