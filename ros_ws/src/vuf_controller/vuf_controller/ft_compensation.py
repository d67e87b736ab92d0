"""F/T sensor zeroing and tool gravity compensation (DESIGN §4), the controller's side.

The reading arrives in base axes (frame_id base_link, /ft_sensor/wrench) with the tool
rotation R (sensor frame = tool0 → base, from /ee_pose of the same stamp). It is the wrench
the arm applies to the tool through the sensor: fx = f ≥ 0 pressing, a hanging tool reads
its weight as f = −m·g. A sensor's offsets are constant in its own frame and the tool's
weight is constant in base axes, so both are handled in the sensor frame S:

    w_S   = blockdiag(Rᵀ, Rᵀ)·w                       the reading in S
    ŵ_g   = [F̂; ĉ × F̂],  F̂ = −m̂·Rᵀ·g,  g = (0, 0, −g) the tool weight the model predicts
    b̂     = mean over N samples out of contact of (w_S − ŵ_g)      (zeroing)
    w_c   = blockdiag(R, R)·(w_S − b̂ − ŵ_g)            the contact wrench, base axes

so the controllers read w_c[0] as the contact force whatever the wrist does. m̂, ĉ are the
controller's own parameters (its belief about the tool); with m̂ = 0 a zeroing still removes
the weight at the pose where it was taken, as a plain tare does.

Zeroing runs at start-up (`zero_on_start`, the tool is assumed out of contact there, as
DESIGN §4's start pose is) and on request (`request_zero`, the ~/zero_ft service), which the
caller refuses while in contact. A window whose normal force moves away from its first sample
by more than `zero_tolerance` (a touch during it) is aborted and the old estimate kept; so is
one whose force estimate exceeds `bias_limit` (a controller started while the tool presses:
taring that press away would make the controller press twice as hard, unseen).
numpy and one numba kernel (`compensate`): the impedance_controller node and the core backend
step the same object.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Tuple

import numpy as np
from vuf_msgs_py.jit import kernel

_AXES = "fx, fy, fz, tx, ty, tz"


@dataclass(frozen=True)
class FtParams:
    zero_on_start: bool = field(default=True, metadata={
        "unit": "", "description": "zero the sensor on the first zero_samples samples (the tool is out of contact "
                                   "at start-up); the strategy holds its offset until then"})
    zero_samples: int = field(default=50, metadata={
        "range": (1, 100000), "unit": "", "description": "samples averaged by one zeroing (start-up or ~/zero_ft)"})
    zero_tolerance: float = field(default=1.0, metadata={
        "range": (1e-6, 1e4), "unit": "N",
        "description": "a zeroing sample whose fx differs from the window's first by more than this aborts the "
                       "zeroing (a touch during it); set it above ~5x the sensor noise"})
    bias_limit: float = field(default=20.0, metadata={
        "range": (1e-6, 1e5), "unit": "N",
        "description": "a zeroing whose force estimate (norm over fx, fy, fz, after the modelled tool weight) is "
                       "larger is refused and the old estimate kept: the tool presses on something (a controller "
                       "started in contact), or a heavy tool's mass is not configured"})
    tool_pose: bool = field(default=True, metadata={
        "unit": "", "read_only": True,
        "description": "pair each wrench with the /ee_pose of the same stamp (sensor frame = tool0); false: the "
                       "sensor frame is taken as base_link axes (a wrist that does not turn) and /ee_pose is not read"})
    tool_mass: float = field(default=0.0, metadata={
        "range": (0.0, 50.0), "unit": "kg", "description": "tool mass below the sensor, for gravity compensation"})
    tool_com: Tuple[float, ...] = field(default=(0.0, 0.0, 0.0), metadata={
        "range": (-1.0, 1.0), "unit": "m", "description": "tool centre of mass [x, y, z] in the sensor frame (tool0)"})
    gravity: float = field(default=9.81, metadata={
        "range": (0.0, 100.0), "unit": "m/s^2", "description": "gravity magnitude, along -z of base_link"})

    def __post_init__(self) -> None:
        com = self.tool_com  # (0, 0, 0.05) or a list: stored as the parameter type, a tuple of floats
        if isinstance(com, (tuple, list)) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in com):
            object.__setattr__(self, "tool_com", tuple(float(v) for v in com))
        self.validate()
        object.__setattr__(self, "com", np.array(self.tool_com, dtype=float))  # ĉ as the kernel takes it

    def validate(self) -> None:
        from vuf_msgs_py.params import validate_fields

        for name in ("zero_on_start", "tool_pose"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"FtParams: {name} = {getattr(self, name)!r} must be a bool")
        if isinstance(self.zero_samples, bool) or not isinstance(self.zero_samples, int):
            raise ValueError(f"FtParams: zero_samples = {self.zero_samples!r} must be an integer")
        if not isinstance(self.tool_com, (tuple, list)) or len(self.tool_com) != 3:
            raise ValueError(f"FtParams: tool_com = {self.tool_com!r}: expected 3 values (x, y, z)")
        validate_fields(self)


@dataclass(frozen=True)
class FtState:
    """The bias estimate b̂ (6,), sensor frame, and the zeroing window in progress."""

    bias: np.ndarray
    zeroed: bool = False  # a zeroing has completed
    pending: int = 0  # samples the present window still needs (0: not zeroing)
    total: np.ndarray = field(default_factory=lambda: np.zeros(6))  # Σ (w_S − ŵ_g) over the window
    count: int = 0
    first_fx: float = 0.0  # fx (base axes) of the window's first sample
    zeroings: int = 0  # completed zeroings


@dataclass(frozen=True)
class FtInputs:
    wrench: np.ndarray  # (6,) measured, base axes
    rotation: np.ndarray  # (3, 3) sensor (tool0) → base


@dataclass(frozen=True)
class FtOutput:
    wrench: np.ndarray  # (6,) compensated contact wrench, base axes
    bias: np.ndarray  # (6,) the bias estimate in base axes (R·b̂)
    weight: np.ndarray  # (6,) the modelled tool weight in base axes
    zeroing: bool  # a window is in progress
    event: str  # "" or what happened to a window at this sample (completed, aborted)


def initial_state(params: FtParams) -> FtState:
    state = FtState(np.zeros(6))
    return start(state, params) if params.zero_on_start else state


def start(state: FtState, params: FtParams) -> FtState:
    """Begin a zeroing window of params.zero_samples samples."""
    return replace(state, pending=params.zero_samples, total=np.zeros(6), count=0)


def request_zero(state: FtState, params: FtParams, in_contact: str) -> Tuple[FtState, bool, str]:
    """~/zero_ft: (state, accepted, message). `in_contact` is the caller's reason the tool is
    in contact ("" = it is not): then the request is refused with that reason."""
    if in_contact:
        return state, False, f"refused: in contact ({in_contact}); zero the sensor out of contact"
    if state.pending:
        return state, False, (f"refused: a zeroing is already running ({state.count} of "
                              f"{state.count + state.pending} samples)")
    return start(state, params), True, f"zeroing: averaging the next {params.zero_samples} samples"


@kernel
def compensate(R, w, bias, mg, com, out):
    """One sample's frames (module docstring), written out: numpy's small matmuls and np.cross
    cost ~3-30 us each on 3-vectors, a step made six of them. Fills out (5, 6):
    [0] w_S = blockdiag(Rᵀ, Rᵀ)·w; [1] ŵ_g = [F̂; ĉ × F̂], F̂ = m̂·g·Rᵀ·ẑ (row 2 of R);
    [2] w_c = blockdiag(R, R)·(w_S − b̂ − ŵ_g); [3] R·b̂; [4] R·ŵ_g (base axes)."""
    for h in range(2):
        for i in range(3):
            out[0, 3 * h + i] = R[0, i] * w[3 * h] + R[1, i] * w[3 * h + 1] + R[2, i] * w[3 * h + 2]
    fx, fy, fz = mg * R[2, 0], mg * R[2, 1], mg * R[2, 2]
    cx, cy, cz = com[0], com[1], com[2]
    out[1, 0], out[1, 1], out[1, 2] = fx, fy, fz
    out[1, 3], out[1, 4], out[1, 5] = cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx
    for h in range(2):
        for i in range(3):
            acc_c = 0.0
            acc_b = 0.0
            acc_g = 0.0
            for k in range(3):
                j = 3 * h + k
                acc_c += R[i, k] * (out[0, j] - bias[j] - out[1, j])
                acc_b += R[i, k] * bias[j]
                acc_g += R[i, k] * out[1, j]
            out[2, 3 * h + i], out[3, 3 * h + i], out[4, 3 * h + i] = acc_c, acc_b, acc_g


def tool_weight(params: FtParams, rotation: np.ndarray) -> np.ndarray:
    """ŵ_g (6,), sensor frame: F̂ = −m̂·Rᵀ·(0, 0, −g) = m̂·g·Rᵀ·ẑ, τ̂ = ĉ × F̂."""
    out = np.empty((5, 6))
    compensate(np.asarray(rotation, dtype=float), np.zeros(6), np.zeros(6), params.tool_mass * params.gravity,
               np.asarray(params.tool_com, dtype=float), out)
    return out[1]


def step(state: FtState, inputs: FtInputs, params: FtParams, dt: float) -> Tuple[FtState, FtOutput]:
    """One sample: (state, compensated wrench and what was removed). `dt` is unused (the
    window counts samples) and kept for the common step signature."""
    R = np.asarray(inputs.rotation, dtype=float)
    w = np.asarray(inputs.wrench, dtype=float).reshape(6)
    frames = np.empty((5, 6))
    compensate(R, w, state.bias, params.tool_mass * params.gravity, params.com, frames)
    w_s, weight = frames[0], frames[1]
    event = ""
    if state.pending:
        fx = float(w[0])
        if state.count and abs(fx - state.first_fx) > params.zero_tolerance:
            event = (f"zeroing aborted after {state.count} samples: fx moved {fx - state.first_fx:+.3f} N "
                     f"(> zero_tolerance {params.zero_tolerance:g} N; contact?); the bias estimate stays "
                     f"{_fmt(state.bias)}")
            state = replace(state, pending=0, total=np.zeros(6), count=0)
        else:
            total, count = state.total + (w_s - weight), state.count + 1
            first = fx if state.count == 0 else state.first_fx
            state = replace(state, pending=state.pending - 1, total=total, count=count, first_fx=first)
            if state.pending == 0:
                bias = total / count
                size = float(np.linalg.norm(bias[:3]))
                if size > params.bias_limit:  # not an offset: a contact force or an unmodelled weight
                    event = (f"zeroing refused after {count} samples: the force estimate {size:.3f} N exceeds "
                             f"bias_limit {params.bias_limit:g} N (in contact? ft.tool_mass not set?); the bias "
                             f"estimate stays {_fmt(state.bias)}")
                    state = replace(state, total=np.zeros(6), count=0)
                else:
                    state = FtState(bias, True, 0, np.zeros(6), 0, 0.0, state.zeroings + 1)
                    event = f"zeroed on {count} samples: bias estimate (sensor frame) {_fmt(bias)}"
                    frames = np.empty((5, 6))  # compensated with the new estimate, from this sample on
                    compensate(R, w, bias, params.tool_mass * params.gravity, params.com, frames)
    return state, FtOutput(frames[2], frames[3], frames[4], bool(state.pending), event)


def _fmt(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:+.4f}" for v in values) + f"] ({_AXES})"
