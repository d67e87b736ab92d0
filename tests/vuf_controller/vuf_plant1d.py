"""1-D test plant for the controller tests: no arm, a spring wall along x.

The commanded tool position x_c = x_r + delta_x is either tracked ideally (x = x_c) or drives a
point mass through a stiff PD position servo.  The wall is at x_e(t) = x_e0 + v t + A sin(2 pi t / T) and pushes back
with f = k_e (x - x_e) while penetrated (never pulls).  The force measured at step n comes from
the position reached at step n, so the controller sees it one period late, as on the real loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np

from vuf_controller.params import ControllerParams
from vuf_controller.strategies import ControllerInputs, initial_state, step


@dataclass
class Wall:
    k_e: float = 320.0
    x_e0: float = 0.4
    v: float = 0.0           # wall velocity along +x (away from the tool when > 0)
    amplitude: float = 0.0   # plus a sine amplitude * sin(2 pi t / period) (a wavy surface passing by)
    period: float = 10.0

    def x_e(self, t: float) -> float:
        return self.x_e0 + self.v * t + self.amplitude * math.sin(2.0 * math.pi * t / self.period)


@dataclass
class Servo:
    """Point mass under a PD position servo: mass x'' = kp (x_c - x) - kd x' - f."""

    mass: float = 1.0
    kp: float = 4.0e4
    kd: float = 400.0
    substeps: int = 10


def run(params: ControllerParams, wall: Wall, duration: float, dt: float = 0.002, gap: float = 0.005,
        servo: Optional[Servo] = None, f_r: Optional[float] = None) -> Dict[str, np.ndarray]:
    """Simulate; the tool starts `gap` short of the wall at rest.  Returns time series."""
    x_r = wall.x_e0 - gap
    state = initial_state(params)
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    keys = ("f", "delta_x", "d", "k", "k_a", "y_m", "alpha", "delta_d", "delta_k", "guard_active")
    out = {key: np.zeros(n) for key in keys}
    x, xd = x_r, 0.0
    for i in range(n):
        x_e = wall.x_e(t[i])
        f = max(0.0, wall.k_e * (x - x_e))
        state, o = step(state, ControllerInputs(f, f_r), params, dt)
        for key in keys:
            out[key][i] = getattr(o, key)
        x_c = x_r + o.delta_x
        if servo is None:
            x = x_c
        else:
            h = dt / servo.substeps
            for j in range(servo.substeps):
                xe_j = wall.x_e(t[i] + j * h)
                fc = max(0.0, wall.k_e * (x - xe_j))
                xd += h * (servo.kp * (x_c - x) - servo.kd * xd - fc) / servo.mass
                x += h * xd
    out["t"] = t
    return out


def steady_error(result: Dict[str, np.ndarray], f_r: float, last: float = 2.0) -> float:
    """Mean of f_r - f over the last `last` seconds."""
    t = result["t"]
    return float(np.mean(f_r - result["f"][t >= t[-1] - last]))
