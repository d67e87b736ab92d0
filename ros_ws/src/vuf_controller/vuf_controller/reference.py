"""Nominal tool reference x_r(t) of the scenario and the commanded pose x_r + Δx (DESIGN §4, §6).

The tool starts at `vuf_description.model.start_tool_position(x_e)` (PRECONTACT_GAP short of the
surface) in `TOOL_ROTATION` and moves along +y at the tangential speed until it has gone the
path's `length` (default 0.5 m: a 25 s run at 0.02 m/s, the shipped scenarios), then holds
there (DESIGN §6): a graph started by hand and left running never drives the arm out of its
workspace. The impedance controller's offset Δx (Eq. 1: commanded x = x_r + Δx) shifts the
commanded position along +x.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Tuple

import numpy as np
from vuf_msgs_py.jit import kernel

from vuf_description.model import (PRECONTACT_GAP, START_Y, START_Z, TOOL_ROTATION,
                               start_tool_position)

DEFAULT_X_E = 0.4  # m, DESIGN §4

_R = np.array(TOOL_ROTATION, dtype=float)
_R.flags.writeable = False  # shared by every call: nobody may change it


def _meta(lo: float, hi: float, unit: str, description: str) -> dict:
    return {"range": (lo, hi), "unit": unit, "description": description}


@dataclass(frozen=True)
class ReferenceParams:
    """Start point and tangential speed of the nominal reference."""

    x_start: float = field(default=DEFAULT_X_E - PRECONTACT_GAP, metadata=_meta(
        -1.0, 1.0, "m", "tool x at t = 0 (surface x_e minus the pre-contact gap)"))
    y_start: float = field(default=START_Y, metadata=_meta(
        -1.0, 1.0, "m", "tool y at t = 0"))
    z_start: float = field(default=START_Z, metadata=_meta(
        -1.0, 1.0, "m", "tool z (constant)"))
    speed: float = field(default=0.02, metadata=_meta(
        0.0, 0.5, "m/s", "tangential speed along +y"))
    length: float = field(default=0.5, metadata=_meta(
        0.0, 1.0, "m", "path length along +y; the reference holds at its end (default 0.5 m: 25 s at 0.02 m/s)"))

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = f.metadata["range"]
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"ReferenceParams.{f.name}={v!r}: expected a finite value in "
                                 f"[{lo}, {hi}] {f.metadata['unit']}")

    @classmethod
    def from_surface(cls, x_e: float, speed: float = 0.02, length: float = 0.5) -> "ReferenceParams":
        """The scenario's start (`model.start_tool_position`): PRECONTACT_GAP short of a
        surface at x_e."""
        x, y, z = (float(v) for v in start_tool_position(x_e))
        return cls(x_start=x, y_start=y, z_start=z, speed=float(speed), length=float(length))

    @property
    def t_end(self) -> float:
        """Sim time at which the reference reaches the end of its path (inf if it stands)."""
        return self.length / self.speed if self.speed > 0.0 else math.inf


@kernel
def reference_position(t, x_start, y_start, z_start, speed, length, t_end, p):
    """x_r(t) into p (3,): at the start point up to t = 0, along +y at `speed`, at the end of
    the path from `t_end` (ReferenceParams.t_end) on; True while it moves."""
    p[0], p[2] = x_start, z_start
    if t <= 0.0:
        p[1] = y_start
    elif t >= t_end:
        p[1] = y_start + length
    else:
        p[1] = y_start + speed * t
    return t > 0.0 and t < t_end


def reference_pose(t: float, params: ReferenceParams) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_r(t): tool position p (3,), rotation R (3, 3, read-only) and velocity v (3,).

    Before t = 0 the reference rests at the start point, from `t_end` on at the end of its path.
    """
    if not math.isfinite(t):
        raise ValueError(f"reference_pose: t={t!r} must be finite")
    p = np.empty(3)
    moving = reference_position(float(t), float(params.x_start), float(params.y_start), float(params.z_start),
                                float(params.speed), float(params.length), float(params.t_end), p)
    return p, _R, np.array([0.0, params.speed, 0.0]) if moving else np.zeros(3)


def commanded_pose(t: float, delta_x: float, params: ReferenceParams
                   ) -> Tuple[np.ndarray, np.ndarray]:
    """Commanded tool pose: x_r(t) shifted by the impedance offset Δx along +x (Eq. 1)."""
    if not math.isfinite(delta_x):
        raise ValueError(f"commanded_pose: delta_x={delta_x!r} must be finite")
    p, R, _ = reference_pose(t, params)
    p[0] += delta_x
    return p, R
