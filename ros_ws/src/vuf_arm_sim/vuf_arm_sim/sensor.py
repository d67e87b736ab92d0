"""Force/torque sensor at the tool: true wrench + white Gaussian noise → first-order low-pass
→ + bias.

The wrench is the one the tool applies to the surface, base axes: [fx, fy, fz, τx, τy, τz],
fx = f ≥ 0 while pressing. Noise is added to the three force axes, the bias to fx (the normal
axis the controllers read). The low-pass ẏ = ω_c (u − y), ω_c = 2π·cutoff_hz, is discretised
exactly for an input held over the sample: y_k = a·y_(k−1) + (1 − a)·u_k, a = exp(−ω_c·dt).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from .environment import validate_fields


@dataclass(frozen=True)
class SensorParams:
    noise_std: float = field(default=0.0, metadata={
        "range": (0.0, 100.0), "unit": "N", "description": "std of white Gaussian noise on each force axis"})
    bias: float = field(default=0.0, metadata={
        "range": (-100.0, 100.0), "unit": "N", "description": "constant offset on the normal force fx"})
    cutoff_hz: float = field(default=0.0, metadata={
        "range": (0.0, 1.0e4), "unit": "Hz", "description": "first-order low-pass cut-off; 0 = no filter"})
    seed: int = field(default=0, metadata={
        "range": (0, 2**31 - 1), "unit": "", "description": "seed of the noise generator"})

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"SensorParams: seed = {self.seed!r} must be an integer")
        validate_fields(self)


@dataclass(frozen=True)
class SensorState:
    """Filter state (the wrench before bias) and the noise generator.

    The generator is advanced in place by `step`: a state is used once, then replaced by the
    one `step` returns (copy it with `copy_state` to branch a run).
    """

    filtered: np.ndarray  # (6,)
    rng: np.random.Generator


def initial_sensor_state(params: SensorParams, wrench: Optional[np.ndarray] = None) -> SensorState:
    """A sensor at rest reading `wrench` (default zero) with no filter transient."""
    w = np.zeros(6) if wrench is None else np.array(wrench, dtype=float).reshape(6)
    return SensorState(w, np.random.default_rng(params.seed))


def copy_state(state: SensorState) -> SensorState:
    rng = np.random.default_rng()
    rng.bit_generator.state = state.rng.bit_generator.state
    return SensorState(state.filtered.copy(), rng)


def read(state: SensorState, params: SensorParams) -> np.ndarray:
    """The measured wrench (6,) held in `state`: filter output plus bias."""
    out = state.filtered.copy()
    out[0] += params.bias
    return out


def filter_coefficient(cutoff_hz: float, dt: float) -> float:
    """a = exp(−2π·cutoff_hz·dt); 0 (no memory) when the filter is off."""
    return math.exp(-2.0 * math.pi * cutoff_hz * dt) if cutoff_hz > 0.0 else 0.0


def step(state: SensorState, f_true: np.ndarray, params: SensorParams,
         dt: float) -> Tuple[SensorState, np.ndarray]:
    """Sample the true wrench `f_true` (6,) after a period dt: (new state, measured wrench)."""
    raw = np.array(f_true, dtype=float)
    if params.noise_std > 0.0:
        raw[:3] += state.rng.normal(0.0, params.noise_std, 3)
    if params.cutoff_hz > 0.0:
        a = filter_coefficient(params.cutoff_hz, dt)
        raw = state.filtered + (1.0 - a) * (raw - state.filtered)
    new = SensorState(raw, state.rng)
    if params.bias == 0.0:
        return new, raw.copy()
    return new, read(new, params)
