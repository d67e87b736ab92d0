"""The impedance controller core: one `step(state, inputs, params, dt) -> (state, output)`.

Strategies (params.strategy, switchable between steps):

* ``constant``  : u = f_r, fixed d, k (Eq. 1).
* ``vuf_mraic`` : FC1 -> alpha, FC2 -> (delta_d, delta_k) on inputs relative to f_r, MRAC -> u = k_a f_r,
  then Eq. 30 with d, k adapted as `vuf.adapt_impedance` says (integrate: relative rates, default;
  offset: d0 (1 + fc2_scale delta_d)), floored by the stiffness the loop sees (`vuf.stiffness_seen`),
  damping the velocity relative to the surface's (`vuf.surface_rate`), bounded and passed through
  the stability guard.
* ``ftsmc``     : the terminal sliding-mode reconstruction of `ftsmc.py`.

Switching strategy is bumpless: delta_x and delta_xd carry over; MRAC restarts at k_a = 1 with
y_m = f, integrate mode at d0/k0, FTSMC with sigma = 0.  A non-finite f, f_r or f_r' is not
used: the last good f is held (f_r falls back to params.f_r, f_r' to 0), and the output says
``input_ok = False``; a non-finite or non-positive dt leaves the state unchanged.  Nothing
non-finite leaves `step`: if a result is not finite the previous state is kept (``fault``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Dict, Optional, Tuple

from .ftsmc import ftsmc_update
from .guard import guard_update
from .impedance import derivative_update, impedance_update
from .mrac import mrac_update
from .params import ControllerParams
from .vuf import U_INIT, adapt_impedance, fc1_for, fc2_for, stiffness_seen, surface_rate

_isfinite = math.isfinite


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


@dataclass(slots=True)
class ControllerInputs:
    """One period's inputs (not frozen only because a frozen init costs 1 us per step)."""

    f: float                         # measured contact force, N (>= 0 when pressing)
    f_r: Optional[float] = None      # desired force, N (None: params.f_r)
    f_r_dot: float = 0.0             # its rate, N/s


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


@lru_cache(maxsize=8)
def _fuzzy(sigma_in: float, sigma_out: float, grid_points: int, rule_base: str):
    return fc1_for(sigma_in, sigma_out, grid_points), fc2_for(rule_base, grid_points).evaluate


def prepare(params: ControllerParams) -> None:
    """Build the fuzzy tables `params` needs (~0.6 s the first time in a process, 0.1 s for new
    FC1 sigmas, ms for another rule base), so that the next `step` does not pay for it."""
    _fuzzy(params.fc1_sigma_in, params.fc1_sigma_out, params.grid_points, params.rule_base)


def _switched(state: ControllerState, params: ControllerParams) -> ControllerState:
    """Bumpless transfer: keep delta_x, delta_xd and the force filter, restart the rest."""
    return ControllerState(params.strategy, state.delta_x, state.delta_xd, state.f_last, state.f_filt,
                           state.have_f, state.f_last, 0.0, 1.0, params.d, params.k,
                           state.guard_violations, 0.0, 0.0, 0.0, False, False, state.rejected)


def step(state: ControllerState, inputs: ControllerInputs, params: ControllerParams,
         dt: float) -> Tuple[ControllerState, ControllerOutput]:
    """One control period of the selected strategy (see module docstring)."""
    f, f_r, f_r_dot = inputs.f, inputs.f_r, inputs.f_r_dot
    if f_r is None:
        f_r = params.f_r
    ok = True
    if not (_isfinite(f) and _isfinite(f_r) and _isfinite(f_r_dot)):
        ok = False
        f = f if _isfinite(f) else state.f_last
        f_r = f_r if _isfinite(f_r) else params.f_r
        f_r_dot = f_r_dot if _isfinite(f_r_dot) else 0.0
    if not (_isfinite(dt) and dt > 0.0):
        return state, _hold(state, params, f, f_r, False)
    if state.strategy != params.strategy:
        state = _switched(state, params)
    if state.have_f:
        f_filt, f_dot = derivative_update(f, state.f_filt, params.fdot_tau, dt)
    else:
        f_filt, f_dot = f, 0.0
    strategy = params.strategy
    if strategy == "vuf_mraic":
        new, out = _vuf_mraic(state, f, f_r, f_r_dot, f_dot, f_filt, ok, params, dt)
    elif strategy == "constant":
        new, out = _constant(state, f, f_r, f_dot, f_filt, ok, params, dt)
    else:
        new, out = _ftsmc(state, f, f_r, f_r_dot, f_dot, f_filt, ok, params, dt)
    if not _isfinite(new.delta_x + new.delta_xd + new.k_a + new.y_m + new.d + new.k + new.sigma + new.k_sw
                     + out.delta_d + out.delta_k + out.alpha + out.u):
        return state, _hold(state, params, f, f_r, ok, fault=True)
    return new, out


def _hold(state: ControllerState, params: ControllerParams, f: float, f_r: float, ok: bool,
          fault: bool = False) -> ControllerOutput:
    d, k = (state.d, state.k) if state.strategy == "vuf_mraic" else (params.d, params.k)
    return ControllerOutput(state.delta_x, 0.0, d, k, 0.0, 0.0, 0.0, 0.0, 0.0, state.k_a, state.y_m,
                            f_r - f, 0.0, state.guard_violations, False, f, f_r, 0.0, 0.0, 0.0,
                            state.k_sw, ok, fault, state.strategy)


def _constant(state, f, f_r, f_dot, f_filt, ok, params, dt):
    d, k = params.d, params.k
    x, v = impedance_update(state.delta_x, state.delta_xd, f_r, f, params.m, d, k, dt, params.delta_x_limit)
    new = ControllerState("constant", x, v, f, f_filt, True, f_r, 0.0, 1.0, d, k,
                          state.guard_violations, 0.0, 0.0, 0.0, False, False, state.rejected + (not ok))
    out = ControllerOutput(x, v, d, k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, f_r, f_r - f, -f_dot,
                           state.guard_violations, False, f, f_r, f_dot, f_r, 0.0, 0.0, ok, False, "constant")
    return new, out


def _vuf_mraic(state, f, f_r, f_r_dot, f_dot, f_filt, ok, params, dt):
    e = f_r - f
    ec = f_r_dot - f_dot
    fc1, fc2 = _fuzzy(params.fc1_sigma_in, params.fc1_sigma_out, params.grid_points, params.rule_base)
    # relative inputs: one set of gains for any f_r (see vuf.normalised_inputs)
    f_ref = abs(f_r) if abs(f_r) > params.f_ref_min else params.f_ref_min
    e_n = e / f_ref
    ec_n = params.fc2_gain_ec * ec / f_ref
    alpha = fc1.alpha(params.fc1_gain_e * abs(e_n), params.fc1_gain_ec * abs(ec_n), params.alpha_floor)
    omega = params.omega
    beta1 = abs(e_n) + omega                                     # Eq. 24 on x_1 = U e_n
    beta2 = (abs(ec_n) if params.beta2_source == "ec" else abs(e_n)) + omega
    delta_d, delta_k = fc2(U_INIT * e_n, U_INIT * ec_n, alpha, beta1, beta2)
    contact = f > params.contact_force
    # the rate relative to the surface's (v_e): f' = k_e (x' - x_e') on a moving surface too
    s_ff, s_xx, k_seen = stiffness_seen(state.s_ff, state.s_xx, f_dot, state.delta_xd - state.v_e, contact,
                                        params, dt)
    d, k = adapt_impedance(state.d, state.k, delta_d, delta_k, contact, state.k_a * f_r, params, dt)
    d_floor = params.bandwidth_tau * k_seen
    d_crit = params.zeta_min * 2.0 * math.sqrt(params.m * k_seen)
    if d_crit > d_floor:
        d_floor = d_crit
    if d < d_floor:
        d = d_floor if d_floor < params.d_max else params.d_max
    d, k, violated, _ = guard_update(state.d, state.k, d, k, params.guard_mode, params.m, params.guard_psi,
                                     dt, params.d_min, params.d_max, params.k_max)
    violations = state.guard_violations + violated
    y_m, y_m_dot, k_a, u, _ = mrac_update(state.y_m, state.y_m_dot, state.k_a, f, f_dot, f_r, contact,
                                          params.mrac_gamma, params.mrac_epsilon, params.mrac_zeta,
                                          params.mrac_omega_m, params.k_a_min, params.k_a_max,
                                          params.mrac_leak_tau, dt)
    v_e = surface_rate(state.v_e, state.delta_xd, f_dot, k_seen, contact, params.surface_rate_tau, dt)
    # damping on the velocity relative to the surface's: d (delta_x' - v_e) (see vuf.surface_rate)
    x, v = impedance_update(state.delta_x, state.delta_xd, u + d * v_e, f, params.m, d, k, dt,
                            params.delta_x_limit)
    new = ControllerState("vuf_mraic", x, v, f, f_filt, True, y_m, y_m_dot, k_a, d, k, violations,
                          0.0, 0.0, 0.0, False, False, state.rejected + (not ok), s_ff, s_xx, v_e)
    out = ControllerOutput(x, v, d, k, delta_d, delta_k, alpha, beta1, beta2, k_a, y_m, e, ec, violations,
                           violated, f, f_r, f_dot, u, 0.0, 0.0, ok, False, "vuf_mraic")
    return new, out


def _ftsmc(state, f, f_r, f_r_dot, f_dot, f_filt, ok, params, dt):
    sigma, k_sw, s, x, v, e, _, touched = ftsmc_update(state.sigma, state.k_sw, state.s_prev, state.s_started,
                                                       state.touched, state.delta_x, f, f_r, f_r_dot, params, dt)
    new = ControllerState("ftsmc", x, v, f, f_filt, True, f_r, 0.0, 1.0, params.d, params.k,
                          state.guard_violations, sigma, k_sw, s, True, touched, state.rejected + (not ok))
    out = ControllerOutput(x, v, params.d, params.k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, f_r, e, f_r_dot - f_dot,
                           state.guard_violations, False, f, f_r, f_dot, 0.0, s, k_sw, ok, False, "ftsmc")
    return new, out
