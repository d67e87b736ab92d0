"""Force/torque sensor between the flange and the tool (DESIGN §4).

Frames and sign. The sensor frame S is the tool frame ``tool0`` (the sensor sits at the tool
point with the tool's axes; R maps S to base axes). A wrench is [fx, fy, fz, τx, τy, τz],
force first, and it is the wrench the arm applies to the tool through the sensor, which in
static equilibrium is the wrench the tool applies to the surface plus the support of the
tool's weight: fx = f ≥ 0 while pressing on the surface (the contact wrench of the plant),
a tool hanging at rest reads f = −m·g (fz = +m·g in base axes for g = (0, 0, −9.81)).

The sensor measures in S. The measured wrench is published in BASE axes (frame_id
base_link), as a driver does that rotates its sensor reading with the arm's kinematics
(Universal Robots' TCP force is reported in base axes too): the controllers read force.x as
the surface normal, whatever the wrist does. In S, for a contact wrench w_c (base axes):

    raw_S  = blockdiag(Rᵀ, Rᵀ)·w_c + w_tool,  w_tool = [F_t; c × F_t],  F_t = −m·Rᵀ·g
    filt_S = low-pass(raw_S + noise)            noise: white Gaussian on the three force axes
    meas_S = filt_S + bias + drift(t)           drift: linear rate plus a seeded random walk
    meas   = blockdiag(R, R)·meas_S             (published)

so the tool's weight, constant in base axes, turns in S with the wrist, and bias and drift
(offsets of the gauge channels) are constant in S and turn with the wrist in base axes.
The tool's inertial forces are not modelled (the tool moves slowly; a static weight). The
plant's dynamics do not add `tool_mass`: Table 2's link-6 mass is taken to include the tool;
the sensor model only says how much of it hangs below the sensor.

The low-pass ẏ = ω_c (u − y), ω_c = 2π·cutoff_hz, is discretised exactly for an input held
over the sample: y_k = a·y_(k−1) + (1 − a)·u_k, a = exp(−ω_c·dt). The drift integrates
d_k = d_(k−1) + rate·dt + walk·√dt·N(0, 1) (a Wiener process of intensity `walk`), drawn from
its own generator (seed, 1), so switching drift on leaves the noise sequence as it was.

The maths of a sample is one numba kernel (`sample_kernel`, on `SensorParams.array`) that the
plant's compiled step calls too; the generators stay numpy's (their draws are made in Python
and handed in, so a seed gives the same sequence as before).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Tuple

import numpy as np

from vuf_msgs_py.jit import kernel
from vuf_msgs_py.params import validate_fields

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_ZERO6 = (0.0,) * 6
# SensorParams.array layout: scalars, then com (3), bias, drift rate, drift walk (6 each), flags
S_NOISE, S_CUTOFF, S_MASS, S_COM, S_BIAS, S_RATE, S_WALK, S_IDEAL, S_DRIFTING, S_WALKING = \
    0, 1, 2, 3, 6, 12, 18, 24, 25, 26
SENSOR_SIZE = 27
NO_DRAWS = np.zeros(9)  # (noise (3), walk (6)) when neither is drawn
NO_DRAWS.flags.writeable = False


def _float_tuples(params: object, names: Tuple[str, ...]) -> None:
    """Arrays given as lists or with integers ((0, 0, 0.05)) stored as tuples of floats, the
    parameter type; anything else is left for `validate` to refuse."""
    for name in names:
        value = getattr(params, name)
        if isinstance(value, (tuple, list)) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    for v in value):
            object.__setattr__(params, name, tuple(float(v) for v in value))


@dataclass(frozen=True)
class SensorParams:
    noise_std: float = field(default=0.0, metadata={
        "range": (0.0, 100.0), "unit": "N", "description": "std of white Gaussian noise on each force axis"})
    bias: Tuple[float, ...] = field(default=_ZERO6, metadata={
        "range": (-100.0, 100.0), "unit": "N, N*m",
        "description": "constant offset of each axis [fx, fy, fz, tx, ty, tz] in the sensor frame (tool0 axes; "
                       "it turns with the wrist in the published base axes)"})
    tool_mass: float = field(default=0.0, metadata={
        "range": (0.0, 50.0), "unit": "kg",
        "description": "mass of the tool below the sensor: its weight is read in the sensor frame"})
    tool_com: Tuple[float, ...] = field(default=(0.0, 0.0, 0.0), metadata={
        "range": (-1.0, 1.0), "unit": "m", "description": "tool centre of mass [x, y, z] in the sensor frame (tool0)"})
    drift_rate: Tuple[float, ...] = field(default=_ZERO6, metadata={
        "range": (-10.0, 10.0), "unit": "N/s, N*m/s",
        "description": "linear drift of each sensor-frame axis [fx, fy, fz, tx, ty, tz]"})
    drift_walk: Tuple[float, ...] = field(default=_ZERO6, metadata={
        "range": (0.0, 10.0), "unit": "N/sqrt(s), N*m/sqrt(s)",
        "description": "random-walk drift intensity of each sensor-frame axis (seeded by seed); 0 = none"})
    cutoff_hz: float = field(default=0.0, metadata={
        "range": (0.0, 1.0e4), "unit": "Hz", "description": "first-order low-pass cut-off; 0 = no filter"})
    seed: int = field(default=0, metadata={
        "range": (0, 2**31 - 1), "unit": "", "description": "seed of the noise and drift generators"})

    def __post_init__(self) -> None:
        _float_tuples(self, ("bias", "tool_com", "drift_rate", "drift_walk"))
        self.validate()

    def validate(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"SensorParams: seed = {self.seed!r} must be an integer")
        for name, n, what in (("bias", 6, "fx, fy, fz, tx, ty, tz"), ("tool_com", 3, "x, y, z"),
                              ("drift_rate", 6, "fx, fy, fz, tx, ty, tz"), ("drift_walk", 6, "fx, fy, fz, tx, ty, tz")):
            value = getattr(self, name)
            if not isinstance(value, (tuple, list)) or len(value) != n:
                count = len(value) if isinstance(value, (tuple, list)) else "not an array of"
                raise ValueError(f"SensorParams: {name} = {value!r} has {count} values: expected {n} ({what})")
        validate_fields(self)

    @cached_property  # read every step: built once (the instance is frozen)
    def arrays(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray, bool, bool]:
        """(bias, drift_rate, drift_walk) as arrays, whether it drifts at all, whether it walks."""
        return (np.array(self.bias), np.array(self.drift_rate), np.array(self.drift_walk),
                any(self.drift_rate) or any(self.drift_walk), any(self.drift_walk))

    @cached_property  # read every step: built once (the instance is frozen)
    def array(self) -> np.ndarray:
        """The parameters as the kernels read them (S_* indices)."""
        _bias, _rate, _walk, drifting, walking = self.arrays
        a = np.array([self.noise_std, self.cutoff_hz, self.tool_mass, *self.tool_com, *self.bias, *self.drift_rate,
                      *self.drift_walk, self.ideal, drifting, walking], dtype=float)
        a.flags.writeable = False
        return a

    @cached_property  # read every step: computed once (the instance is frozen)
    def ideal(self) -> bool:
        """True when the sensor reads the contact wrench exactly (no noise, filter, offset or tool)."""
        return (self.noise_std == 0.0 and self.cutoff_hz == 0.0 and self.tool_mass == 0.0
                and not any(self.bias) and not any(self.drift_rate) and not any(self.drift_walk))


@dataclass(frozen=True)
class SensorInputs:
    """What the sensor sees at one sample: the contact wrench (6,) in base axes, the sensor
    (tool) rotation R (3, 3), sensor frame → base, and gravity g (3,) in base axes (m/s²)."""

    contact: np.ndarray
    rotation: np.ndarray
    gravity: np.ndarray


@dataclass(frozen=True)
class SensorState:
    """Filter state (sensor frame, before bias and drift; None = no memory yet), drift (6,)
    in the sensor frame, the last measured wrench (base axes) and the generators.

    The generators are advanced in place by `step`: a state is used once, then replaced by
    the one `step` returns (copy it with `copy_state` to branch a run).
    """

    filtered: Optional[np.ndarray]
    drift: np.ndarray
    measured: np.ndarray
    rng: np.random.Generator
    drift_rng: np.random.Generator


@kernel
def tool_wrench_kernel(sp, R, g, out):
    """out += the tool's weight as the sensor reads it, sensor frame: F = −m·Rᵀ·g, τ = c × F."""
    m = sp[S_MASS]
    f0 = -m * (R[0, 0] * g[0] + R[1, 0] * g[1] + R[2, 0] * g[2])
    f1 = -m * (R[0, 1] * g[0] + R[1, 1] * g[1] + R[2, 1] * g[2])
    f2 = -m * (R[0, 2] * g[0] + R[1, 2] * g[1] + R[2, 2] * g[2])
    cx, cy, cz = sp[S_COM], sp[S_COM + 1], sp[S_COM + 2]
    out[0] += f0
    out[1] += f1
    out[2] += f2
    out[3] += cy * f2 - cz * f1
    out[4] += cz * f0 - cx * f2
    out[5] += cx * f1 - cy * f0


@kernel
def raw_kernel(sp, contact, R, g, out):
    """out = contact wrench (base axes) in the sensor frame, blockdiag(Rᵀ, Rᵀ)·w_c, plus the
    tool's weight: the reading before noise."""
    for k in range(3):
        out[k] = R[0, k] * contact[0] + R[1, k] * contact[1] + R[2, k] * contact[2]
        out[3 + k] = R[0, k] * contact[3] + R[1, k] * contact[4] + R[2, k] * contact[5]
    if sp[S_MASS] > 0.0:
        tool_wrench_kernel(sp, R, g, out)


@kernel
def measured_kernel(sp, filtered, drift, R, out):
    """out = blockdiag(R, R)·(filtered + bias + drift): the published reading, base axes."""
    f0, f1, f2 = (filtered[0] + sp[S_BIAS] + drift[0], filtered[1] + sp[S_BIAS + 1] + drift[1],
                  filtered[2] + sp[S_BIAS + 2] + drift[2])
    n0, n1, n2 = (filtered[3] + sp[S_BIAS + 3] + drift[3], filtered[4] + sp[S_BIAS + 4] + drift[4],
                  filtered[5] + sp[S_BIAS + 5] + drift[5])
    for r in range(3):
        out[r] = R[r, 0] * f0 + R[r, 1] * f1 + R[r, 2] * f2
        out[3 + r] = R[r, 0] * n0 + R[r, 1] * n1 + R[r, 2] * n2


@kernel
def filter_coefficient(cutoff_hz, dt):
    """a = exp(−2π·cutoff_hz·dt); 0 (no memory) when the filter is off."""
    return math.exp(-2.0 * math.pi * cutoff_hz * dt) if cutoff_hz > 0.0 else 0.0


@kernel
def sample_kernel(sp, contact, R, g, filtered_prev, has_prev, drift_prev, draws, dt, filtered, drift, measured):
    """One sample of a sensor that is not ideal: filtered (sensor frame, before bias and
    drift), drift and measured (base axes) written. draws = (noise (3), walk (6)) from the
    generators, read only when noise_std > 0 / the drift walks."""
    raw_kernel(sp, contact, R, g, filtered)
    if sp[S_NOISE] > 0.0:
        for k in range(3):
            filtered[k] += draws[k]
    if sp[S_CUTOFF] > 0.0 and has_prev:
        b = 1.0 - filter_coefficient(sp[S_CUTOFF], dt)
        for k in range(6):
            filtered[k] = filtered_prev[k] + b * (filtered[k] - filtered_prev[k])
    root_dt = math.sqrt(dt)
    for k in range(6):
        d = drift_prev[k]
        if sp[S_DRIFTING] > 0.0:
            d = d + sp[S_RATE + k] * dt
            if sp[S_WALKING] > 0.0:
                d = d + sp[S_WALK + k] * (root_dt * draws[3 + k])
        drift[k] = d
    measured_kernel(sp, filtered, drift, R, measured)


def _float64(x) -> np.ndarray:
    return x if type(x) is np.ndarray and x.dtype == np.float64 else np.asarray(x, dtype=float)


def tool_wrench(params: SensorParams, rotation: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """The tool's weight as the sensor reads it (6,), sensor frame: F = −m·Rᵀ·g, τ = c × F."""
    out = np.zeros(6)
    tool_wrench_kernel(params.array, _float64(rotation), _float64(gravity).reshape(3), out)
    return out


def _raw(params: SensorParams, inputs: SensorInputs) -> np.ndarray:
    """Contact wrench plus tool weight, sensor frame, before noise."""
    out = np.empty(6)
    raw_kernel(params.array, _float64(inputs.contact).reshape(6), _float64(inputs.rotation),
               _float64(inputs.gravity).reshape(3), out)
    return out


def _measured(params: SensorParams, filtered: np.ndarray, drift: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    out = np.empty(6)
    measured_kernel(params.array, filtered, drift, _float64(rotation), out)
    return out


def draws(state: SensorState, params: SensorParams, samples: Optional[int] = None) -> np.ndarray:
    """(noise (3), walk (6)) for the next sample, drawn from the state's generators as the
    sensor needs them (NO_DRAWS when it needs none); `samples`: the next that many at once,
    (samples, 9), the same numbers as that many calls (numpy's generators draw element by element)."""
    _bias, _rate, _walk, _drifting, walking = params.arrays
    shape = (9,) if samples is None else (samples, 9)
    if params.noise_std <= 0.0 and not walking:
        return NO_DRAWS if samples is None else np.zeros(shape)
    out = np.zeros(shape)
    if params.noise_std > 0.0:
        out[..., :3] = state.rng.normal(0.0, params.noise_std, out[..., :3].shape)
    if walking:
        out[..., 3:] = state.drift_rng.standard_normal(out[..., 3:].shape)
    return out


def initial_sensor_state(params: SensorParams, inputs: Optional[SensorInputs] = None) -> SensorState:
    """A sensor at rest on `inputs` (default: no contact, upright, no gravity) with no filter
    transient and no drift yet."""
    if inputs is None:
        inputs = SensorInputs(np.zeros(6), np.eye(3), np.zeros(3))
    filtered = _raw(params, inputs)
    drift = np.zeros(6)
    measured = np.asarray(inputs.contact, dtype=float).reshape(6).copy() if params.ideal else \
        _measured(params, filtered, drift, inputs.rotation)
    return SensorState(filtered, drift, measured, np.random.default_rng(params.seed),
                       np.random.default_rng((params.seed, 1)))


def copy_state(state: SensorState) -> SensorState:
    rngs = []
    for source in (state.rng, state.drift_rng):
        rng = np.random.default_rng()
        rng.bit_generator.state = source.bit_generator.state
        rngs.append(rng)
    filtered = None if state.filtered is None else state.filtered.copy()
    return SensorState(filtered, state.drift.copy(), state.measured.copy(), *rngs)


def read(state: SensorState) -> np.ndarray:
    """The measured wrench (6,), base axes, held in `state`."""
    return state.measured.copy()


def step(state: SensorState, inputs: SensorInputs, params: SensorParams,
         dt: float) -> Tuple[SensorState, np.ndarray]:
    """Sample after a period dt: (new state, measured wrench (6,), base axes)."""
    if params.ideal:  # the exact contact wrench (no rotation round trip); the filter forgets
        measured = np.array(inputs.contact, dtype=float).reshape(6)
        return SensorState(None, state.drift, measured, state.rng, state.drift_rng), measured.copy()
    random = draws(state, params)
    filtered, drift, measured = np.empty(6), np.empty(6), np.empty(6)
    previous = state.filtered
    sample_kernel(params.array, _float64(inputs.contact).reshape(6), _float64(inputs.rotation),
                  _float64(inputs.gravity).reshape(3), previous if previous is not None else NO_DRAWS,
                  previous is not None, state.drift, random, float(dt), filtered, drift, measured)
    return SensorState(filtered, drift, measured, state.rng, state.drift_rng), measured.copy()
