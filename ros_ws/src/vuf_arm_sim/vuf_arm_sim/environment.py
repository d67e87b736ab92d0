"""Contact environments: the unknown surface the tool presses on (DESIGN §4).

The surface faces the robot with inward normal +x; its x position x_e(y, t) depends on the
tool's tangential coordinate y and on time. The penalty contact law along x is

    f = k_e·(x − x_e) + c_e·(ẋ − ẋ_e)   while x > x_e, clamped to f ≥ 0, else f = 0,

with ẋ_e = ∂x_e/∂y·ẏ + ∂x_e/∂t. The normal is the task axis x (as in the paper's force), not
the geometric normal of a tilted surface. Optional tangential friction along y is smooth
Coulomb: f_t = −mu·f·tanh(ẏ / v_tangential).

The law is one set of numba kernels on `EnvironmentParams.array` (the plant's compiled step
calls them at every RK stage); `surface_x`, `stiffness`, `contact_scalars`, `normal_force`
and `contact` are their Python entry points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Tuple

import numpy as np
from vuf_msgs_py.jit import kernel
from vuf_msgs_py.params import validate_fields

from vuf_description.model import START_Y

SURFACES: Tuple[str, ...] = ("plane", "incline", "sine", "step", "stiffness_step")
_TWO_PI = 2.0 * math.pi
PLANE, INCLINE, SINE, STEP, STIFFNESS_STEP = range(len(SURFACES))
# EnvironmentParams.array layout
(ENV_SURFACE, ENV_X_E, ENV_K_E, ENV_C_E, ENV_SLOPE, ENV_AMPLITUDE, ENV_WAVELENGTH, ENV_Y0, ENV_STEP_TIME,
 ENV_STEP_SIZE, ENV_K_E_AFTER, ENV_MU, ENV_V_TANGENTIAL) = range(13)
ENV_SIZE = 13


def _meta(lo: float, hi: float, unit: str, description: str) -> dict:
    return {"range": (lo, hi), "unit": unit, "description": description}


@dataclass(frozen=True)
class EnvironmentParams:
    """The surface and its contact law. Defaults: DESIGN §4 (paper: x_e0 0.4 m, k_e 320 N/m)."""

    surface: str = field(default="plane", metadata={
        "choices": SURFACES, "unit": "", "description": "surface shape x_e(y, t)"})
    x_e: float = field(default=0.4, metadata=_meta(
        -2.0, 2.0, "m", "surface x at y = y0 (x_e0) and, for step, before the step"))
    k_e: float = field(default=320.0, metadata=_meta(
        0.0, 5.0e4, "N/m", "contact stiffness (the plant is stable up to 5e4 N/m at dt 2 ms)"))
    c_e: float = field(default=0.0, metadata=_meta(
        0.0, 1000.0, "N*s/m", "contact damping on the penetration rate; never pulls"))
    slope: float = field(default=-0.25714, metadata=_meta(
        -2.0, 2.0, "1", "incline: tan(theta), x_e = x_e0 + slope*(y - y0)"))
    amplitude: float = field(default=0.01, metadata=_meta(
        0.0, 0.2, "m", "sine: amplitude A of x_e = x_e0 + A*sin(2*pi*(y - y0)/wavelength)"))
    wavelength: float = field(default=0.2, metadata=_meta(
        1e-3, 100.0, "m", "sine: wavelength along y"))
    y0: float = field(default=START_Y, metadata=_meta(
        -2.0, 2.0, "m", "tangential coordinate where x_e = x_e0 (the start point)"))
    step_time: float = field(default=12.5, metadata=_meta(
        0.0, 1.0e6, "s", "step / stiffness_step: time of the change"))
    step_size: float = field(default=0.005, metadata=_meta(
        -0.2, 0.2, "m", "step: jump of x_e at step_time (+ moves the surface away from the robot)"))
    k_e_after: float = field(default=1000.0, metadata=_meta(
        0.0, 5.0e4, "N/m", "stiffness_step: k_e from step_time on"))
    mu: float = field(default=0.0, metadata=_meta(
        0.0, 2.0, "1", "tangential Coulomb friction coefficient (0 = frictionless)"))
    v_tangential: float = field(default=0.005, metadata=_meta(
        1e-4, 1.0, "m/s", "tangential friction smoothing speed: f_t = -mu*f*tanh(ydot/v)"))

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        validate_fields(self)

    @cached_property  # read by every plant step: built once (the instance is frozen)
    def array(self) -> np.ndarray:
        """The parameters as the kernels read them (ENV_* indices), surface by its SURFACES index."""
        a = np.array([SURFACES.index(self.surface), self.x_e, self.k_e, self.c_e, self.slope, self.amplitude,
                      self.wavelength, self.y0, self.step_time, self.step_size, self.k_e_after, self.mu,
                      self.v_tangential], dtype=float)
        a.flags.writeable = False
        return a


@dataclass(frozen=True)
class ContactResult:
    """Contact at one instant. `force` acts ON THE TOOL (the surface pushes along −x)."""

    force: np.ndarray  # (3,) N, on the tool, base axes
    f: float  # N, normal force the tool applies to the surface, >= 0
    in_contact: bool  # the tool is inside the surface (f may still be 0 while it leaves)
    x_e: float  # m, surface x under the tool
    x_e_dot: float  # m/s, ẋ_e along the tool's motion
    penetration: float  # m, x − x_e (negative when apart)


@kernel
def surface_kernel(env, y, t):
    """(x_e, ∂x_e/∂y, ∂x_e/∂t) of the surface `env` (EnvironmentParams.array) at y, t.

    The step's time derivative is zero except at the jump, where it is a Dirac impulse that
    the damper does not see (the jump enters through x_e itself).
    """
    s = int(env[ENV_SURFACE])
    x_e0 = env[ENV_X_E]
    if s == PLANE or s == STIFFNESS_STEP:
        return x_e0, 0.0, 0.0
    if s == INCLINE:
        return x_e0 + env[ENV_SLOPE] * (y - env[ENV_Y0]), env[ENV_SLOPE], 0.0
    if s == SINE:
        w = _TWO_PI / env[ENV_WAVELENGTH]
        phase = w * (y - env[ENV_Y0])
        return x_e0 + env[ENV_AMPLITUDE] * math.sin(phase), env[ENV_AMPLITUDE] * w * math.cos(phase), 0.0
    if s == STEP:
        return x_e0 + (env[ENV_STEP_SIZE] if t >= env[ENV_STEP_TIME] else 0.0), 0.0, 0.0
    raise ValueError("unknown surface index")


@kernel
def stiffness_kernel(env, t):
    """k_e at time t (N/m)."""
    if int(env[ENV_SURFACE]) == STIFFNESS_STEP and t >= env[ENV_STEP_TIME]:
        return env[ENV_K_E_AFTER]
    return env[ENV_K_E]


@kernel
def contact_kernel(env, x, y, xd, yd, t):
    """The contact law on plain floats: (f, f_t, x_e, ẋ_e).

    f >= 0 is the normal force the tool applies (along +x); f_t is the tangential force ON the
    tool along y. The force on the tool is (−f, f_t, 0).
    """
    x_e, dxe_dy, dxe_dt = surface_kernel(env, y, t)
    xe_dot = dxe_dy * yd + dxe_dt
    penetration = x - x_e
    if penetration <= 0.0:
        return 0.0, 0.0, x_e, xe_dot
    f = stiffness_kernel(env, t) * penetration + env[ENV_C_E] * (xd - xe_dot)
    if f <= 0.0:  # the damper may slow the release but never pulls the tool in
        return 0.0, 0.0, x_e, xe_dot
    mu = env[ENV_MU]
    f_t = -mu * f * math.tanh(yd / env[ENV_V_TANGENTIAL]) if mu > 0.0 else 0.0
    return f, f_t, x_e, xe_dot


def surface_x(params: EnvironmentParams, y: float, t: float) -> Tuple[float, float, float]:
    """(x_e, ∂x_e/∂y, ∂x_e/∂t) of the surface at tangential coordinate y and time t."""
    return surface_kernel(params.array, float(y), float(t))


def stiffness(params: EnvironmentParams, t: float) -> float:
    """k_e at time t (N/m)."""
    return stiffness_kernel(params.array, float(t))


def contact_scalars(params: EnvironmentParams, x: float, y: float, xd: float, yd: float,
                    t: float) -> Tuple[float, float, float, float]:
    """(f, f_t, x_e, ẋ_e) of `contact_kernel`."""
    return contact_kernel(params.array, float(x), float(y), float(xd), float(yd), float(t))


def normal_force(params: EnvironmentParams, x: float, y: float, xd: float, yd: float,
                 t: float) -> float:
    """Normal force f >= 0 only (the first value of `contact_scalars`)."""
    return contact_scalars(params, x, y, xd, yd, t)[0]


def contact(params: EnvironmentParams, position: np.ndarray, velocity: np.ndarray,
            t: float) -> ContactResult:
    """Contact of a tool tip at `position` (3,) moving at `velocity` (3,) at time t (DESIGN §4)."""
    x, y = float(position[0]), float(position[1])
    f, f_t, x_e, xe_dot = contact_scalars(params, x, y, float(velocity[0]), float(velocity[1]), t)
    return ContactResult(np.array([-f, f_t, 0.0]), f, x > x_e, x_e, xe_dot, x - x_e)
