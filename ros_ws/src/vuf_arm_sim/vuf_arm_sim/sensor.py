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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Tuple

import numpy as np

from vuf_msgs_py.params import validate_fields

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_ZERO6 = (0.0,) * 6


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


def _rotate(R: np.ndarray, w: np.ndarray) -> np.ndarray:
    """blockdiag(R, R)·w: a wrench (force, torque) in the axes R maps to (both rows at once:
    [f; τ]·Rᵀ, one small matmul instead of two products and a concatenation)."""
    return w.reshape(2, 3).dot(R.T).ravel()


def tool_wrench(params: SensorParams, rotation: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """The tool's weight as the sensor reads it (6,), sensor frame: F = −m·Rᵀ·g, τ = c × F."""
    fx, fy, fz = (-params.tool_mass * np.asarray(rotation, dtype=float).T.dot(np.asarray(gravity, dtype=float))).tolist()
    cx, cy, cz = params.tool_com
    # c × F written out: np.cross costs ~30 µs on 3-vectors (its general axis handling), this ~1 µs
    return np.array([fx, fy, fz, cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx])


def _raw(params: SensorParams, inputs: SensorInputs) -> np.ndarray:
    """Contact wrench plus tool weight, sensor frame, before noise."""
    R = np.asarray(inputs.rotation, dtype=float)
    w = _rotate(R.T, np.asarray(inputs.contact, dtype=float).reshape(6))
    return w + tool_wrench(params, R, inputs.gravity) if params.tool_mass > 0.0 else w


def _measured(params: SensorParams, filtered: np.ndarray, drift: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return _rotate(np.asarray(rotation, dtype=float), filtered + params.arrays[0] + drift)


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


def filter_coefficient(cutoff_hz: float, dt: float) -> float:
    """a = exp(−2π·cutoff_hz·dt); 0 (no memory) when the filter is off."""
    return math.exp(-2.0 * math.pi * cutoff_hz * dt) if cutoff_hz > 0.0 else 0.0


def step(state: SensorState, inputs: SensorInputs, params: SensorParams,
         dt: float) -> Tuple[SensorState, np.ndarray]:
    """Sample after a period dt: (new state, measured wrench (6,), base axes)."""
    if params.ideal:  # the exact contact wrench (no rotation round trip); the filter forgets
        measured = np.array(inputs.contact, dtype=float).reshape(6)
        return SensorState(None, state.drift, measured, state.rng, state.drift_rng), measured.copy()
    raw = _raw(params, inputs)
    if params.noise_std > 0.0:
        raw[:3] += state.rng.normal(0.0, params.noise_std, 3)
    if params.cutoff_hz > 0.0 and state.filtered is not None:
        a = filter_coefficient(params.cutoff_hz, dt)
        raw = state.filtered + (1.0 - a) * (raw - state.filtered)
    drift = state.drift
    _bias, rate, walk, drifting, walking = params.arrays
    if drifting:
        drift = drift + rate * dt
        if walking:
            drift = drift + walk * (math.sqrt(dt) * state.drift_rng.standard_normal(6))
    measured = _measured(params, raw, drift, inputs.rotation)
    return SensorState(raw, drift, measured, state.rng, state.drift_rng), measured.copy()
