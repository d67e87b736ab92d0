"""The impedance controller core: one `step(state, inputs, params, dt) -> (state, output)`.

Strategies (params.strategy, switchable between steps):

* ``constant``  : u = f_r, fixed d, k (Eq. 1).
* ``vuf_mraic`` : FC1 -> alpha, FC2 -> (delta_d, delta_k) on inputs relative to f_r, MRAC -> u = k_a f_r,
  then Eq. 30 with d, k adapted as `vuf.adapt_impedance` says (integrate: relative rates, default;
  offset: d0 (1 + fc2_scale delta_d)), floored by the stiffness the loop sees (`vuf.stiffness_seen`),
  damping the velocity relative to the surface's (`vuf.surface_rate`; with the tool's measured
  position, k^ and the surface's rate from the fit of `surface_id`), bounded and passed through
  the stability guard.
* ``ftsmc``     : the terminal sliding-mode reconstruction of `ftsmc.py`.

Switching strategy is bumpless: delta_x and delta_xd carry over; MRAC restarts at k_a = 1 with
y_m = f, integrate mode at d0/k0, FTSMC with sigma = 0.  A non-finite f, f_r or f_r' is not
used: the last good f is held (f_r falls back to params.f_r, f_r' to 0), and the output says
``input_ok = False``; a non-finite or non-positive dt leaves the state unchanged.  Nothing
non-finite leaves `step`: if a result is not finite the previous state is kept (``fault``).

The numerics are one numba kernel (`controller_kernel.step_kernel`).  `step` hands it the
previous state's buffer, the table of `params` (built once per params value, `prepare`) and
a fresh buffer that it fills with the new state and the output; the state and output `step`
returns are thin views of that buffer (subclasses of the dataclasses whose fields read it), so
a step costs the kernel call and two small objects.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from typing import Dict, Optional, Tuple

import numpy as np
from vuf_msgs_py.state_layout import STRATEGY_IDS

from . import controller_kernel as ck
from . import table_cache
from .packed import pack
from .ftsmc import k_sw_table
from .guard import MODES as GUARD_MODES
from .params import ControllerParams
from .rulebase import load_rule_base
from .vuf import fc1_for, fc2_for

@dataclass(slots=True)
class ControllerState:
    """Everything that carries over between steps (treat as immutable: `step` returns a new one)."""

    strategy: str = ""
    delta_x: float = 0.0
    delta_xd: float = 0.0
    f_last: float = 0.0
    f_filt: float = 0.0
    have_f: bool = False
    y_m: float = 0.0
    y_m_dot: float = 0.0
    k_a: float = 1.0
    d: float = 0.0          # applied d and k of the last step (guard history, integrate state)
    k: float = 0.0
    guard_violations: int = 0
    sigma: float = 0.0
    k_sw: float = 0.0
    s_prev: float = 0.0
    s_started: bool = False
    touched: bool = False   # FTSMC: sigma integrates (set in contact once |e| is small, cleared when contact is lost)
    rejected: int = 0       # steps whose inputs were not finite (held)
    s_ff: float = 0.0       # vuf_mraic: windowed means of f'^2 and delta_x'^2 (vuf.stiffness_seen)
    s_xx: float = 0.0
    v_e: float = 0.0        # vuf_mraic: the surface's normal rate as the tool follows it (low-passed delta_x')
    # vuf_mraic with the measured tool position: surface_id's forgotten sums over [xi, 1, s] and f,
    # the tool's position at the touch and the k^ last taken (0: none)
    id_xx: float = 0.0
    id_x1: float = 0.0
    id_xs: float = 0.0
    id_11: float = 0.0
    id_1s: float = 0.0
    id_ss: float = 0.0
    id_fx: float = 0.0
    id_f1: float = 0.0
    id_fs: float = 0.0
    id_ff: float = 0.0
    id_x_touch: float = 0.0
    id_k: float = 0.0


@dataclass(slots=True)
class ControllerInputs:
    """One period's inputs (not frozen only because a frozen init costs 1 us per step)."""

    f: float                         # measured contact force, N (>= 0 when pressing)
    f_r: Optional[float] = None      # desired force, N (None: params.f_r)
    f_r_dot: float = 0.0             # its rate, N/s
    x_tool: float = math.nan         # the tool's measured position along the force axis, m (NaN: none)


@dataclass(slots=True)
class ControllerOutput:
    delta_x: float
    delta_xd: float
    d: float
    k: float
    delta_d: float
    delta_k: float
    alpha: float
    beta1: float
    beta2: float
    k_a: float
    y_m: float
    e: float
    ec: float
    guard_violations: int
    guard_active: bool
    f: float
    f_r: float
    f_dot: float
    u: float
    s: float
    k_sw: float
    input_ok: bool
    fault: bool
    strategy: str

    def values(self) -> Dict[str, float]:
        """All fields as floats (strategy excluded), for the labelled /impedance/state array."""
        out = asdict(self)
        del out["strategy"]
        return {key: float(value) for key, value in out.items()}


def initial_state(params: ControllerParams) -> ControllerState:
    """State before the first step: at rest, k_a = 1, d and k at d0 and k0."""
    return ControllerState(strategy=params.strategy, d=params.d, k=params.k)


assert tuple(f.name for f in fields(ControllerState)) == ck.STATE_FIELDS
assert tuple(f.name for f in fields(ControllerOutput)) == ck.OUTPUT_FIELDS
assert all(STRATEGY_IDS[name] == code for name, code in (("constant", ck.CONSTANT), ("vuf_mraic", ck.VUF_MRAIC),
                                                         ("ftsmc", ck.FTSMC)))
_STRATEGY_NAMES = {code: name for name, code in STRATEGY_IDS.items()}


def _field(i: int, kind):
    """A read-only field of a step buffer: float, bool, int, or strategy name (kind None)."""
    if kind is float:
        return property(lambda self: self._buf.item(i))
    if kind is bool:
        return property(lambda self: self._buf.item(i) != 0.0)
    if kind is int:
        return property(lambda self: int(self._buf.item(i)))
    return property(lambda self: _STRATEGY_NAMES.get(int(self._buf.item(i)), ""))


def _view_class(base, offset: int):
    """A subclass of `base` whose fields read a step buffer from `offset` (`_buf`).  Calling it
    (dataclasses.replace does) makes a plain `base` from the values given."""
    kinds = {"float": float, "bool": bool, "int": int, "str": None}
    names = tuple(f.name for f in fields(base))
    namespace = {"__slots__": ("_buf",), "__new__": lambda cls, *a, **kw: base(*a, **kw),
                 "__reduce__": lambda self: (base, tuple(getattr(self, n) for n in names)),   # copy, pickle
                 "__qualname__": base.__qualname__, "__module__": base.__module__}
    for i, f in enumerate(fields(base)):
        namespace[f.name] = _field(offset + i, kinds[str(f.type)])
    return type(base.__name__, (base,), namespace)


def _field_equality(base):
    """__eq__ field by field, between plain instances and buffer views of `base` alike."""
    names = tuple(f.name for f in fields(base))

    def __eq__(self, other):
        if not isinstance(other, base):
            return NotImplemented
        return tuple(getattr(self, n) for n in names) == tuple(getattr(other, n) for n in names)
    return __eq__


ControllerState.__eq__ = _field_equality(ControllerState)
ControllerOutput.__eq__ = _field_equality(ControllerOutput)
_StateView = _view_class(ControllerState, 0)
_OutputView = _view_class(ControllerOutput, ck.NS)
_NEW = object.__new__
_EMPTY = np.empty
_KERNEL = ck.step_kernel
VALUE_NAMES = _VALUE_NAMES = ck.OUTPUT_FIELDS[:-1]  # ControllerOutput.values()' labels, in order


def _values(self) -> Dict[str, float]:
    return dict(zip(_VALUE_NAMES, self._buf[ck.NS:ck.O_STRATEGY].tolist()))


_OutputView.values = _values


def _pack_state(state: ControllerState) -> np.ndarray:
    """The `S_*` buffer of a plain state (the first step, or after dataclasses.replace)."""
    values = [getattr(state, name) for name in ck.STATE_FIELDS]
    values[0] = STRATEGY_IDS.get(state.strategy, -1)
    return np.array([float(v) for v in values] + [0.0] * ck.NO)


@lru_cache(maxsize=8)
def _fuzzy_tables(sigma_in: float, sigma_out: float, grid_points: int, rule_base: str):
    """FC1's and FC2's tables, from the disk cache when this code built them before (ms, not
    the 0.6-1.1 s of building them: `table_cache`); a bad rule base fails here either way."""
    rules = load_rule_base(rule_base).rules
    fc1 = table_cache.array(table_cache.key("fc1", float(sigma_in), float(sigma_out), int(grid_points)),
                            lambda: fc1_for(sigma_in, sigma_out, grid_points).table)
    fc2 = table_cache.array(table_cache.key("fc2", rules, int(grid_points)),
                            lambda: fc2_for(rule_base, grid_points).table)
    return fc1, fc2


@lru_cache(maxsize=16)
def _table(params: ControllerParams) -> np.ndarray:
    fc1, fc2 = _fuzzy_tables(params.fc1_sigma_in, params.fc1_sigma_out, params.grid_points, params.rule_base)
    codes = (STRATEGY_IDS[params.strategy], params.mode == "offset", params.beta2_source == "ec",
             GUARD_MODES.index(params.guard_mode))
    return pack([ck.param_vector(params, codes), fc1, k_sw_table(), fc2])


_params: Optional[ControllerParams] = None   # the params of the last step and their table:
_tab = np.empty(0)                           # a parameter change is a new params object


def prepare(params: ControllerParams) -> None:
    """Build the tables `params` needs (~0.6 s the first time in a process, 0.1 s for new FC1
    sigmas, ms for another rule base or any other change) and, the first time, load the compiled
    kernel (from numba's disk cache, or compile it once after install), so that the next `step`
    does not pay for either: a node answers its first sample as fast as the others."""
    global _params, _tab
    tab = _table(params)
    if _params is None:
        _KERNEL(_pack_state(initial_state(params)), _EMPTY(ck.NBUF), tab, 0.0, params.f_r, 0.0, math.nan, 1e-3)
    _tab = tab
    _params = params


def prepared_table(params: ControllerParams) -> np.ndarray:
    """The kernel's table for `params` (prepared first if they are new): what `step` passes it."""
    if params is not _params:
        prepare(params)
    return _tab


def state_buffer(state: ControllerState) -> np.ndarray:
    """The kernel's `prev` buffer of a state (read-only to the caller)."""
    try:
        return state._buf
    except AttributeError:
        return _pack_state(state)


def stepped(state: ControllerState, buf: np.ndarray, keep: bool) -> Tuple[ControllerState, ControllerOutput]:
    """(state, output) of a step the kernel made into `buf` from `state`'s buffer: `step`'s,
    and the core backend's compiled steps' (vuf_bringup.core_kernel) when they hand back."""
    out = _NEW(_OutputView)
    out._buf = buf
    if keep:
        return state, out
    new = _NEW(_StateView)
    new._buf = buf
    return new, out


def step(state: ControllerState, inputs: ControllerInputs, params: ControllerParams,
         dt: float) -> Tuple[ControllerState, ControllerOutput]:
    """One control period of the selected strategy (see module docstring)."""
    if params is not _params:
        prepare(params)
    try:
        prev = state._buf
    except AttributeError:
        prev = _pack_state(state)
    f_r = inputs.f_r
    if f_r is None:
        f_r = params.f_r
    buf = _EMPTY(ck.NBUF)
    keep = _KERNEL(prev, buf, _tab, inputs.f, f_r, inputs.f_r_dot, inputs.x_tool, dt)
    return stepped(state, buf, keep)
