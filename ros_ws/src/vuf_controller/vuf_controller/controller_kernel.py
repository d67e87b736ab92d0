"""The compiled controller step: every strategy of `strategies.step` as one numba kernel.

Layouts (one float64 array each, built once per params object by `strategies.prepare`):

* the step buffer: the state fields (`STATE_FIELDS`, `S_*`: 21, then surface_id's from `S_ID`), the 24 output fields
  (`OUTPUT_FIELDS`, `NS + i`), bools and ints as 0/1 and exact integers, strategies as their
  `vuf_msgs_py.state_layout.STRATEGY_IDS` (-1: none of them), then scratch (`W_STATE`): the
  kernel allocates nothing on its common path;
* the table (`packed.pack`): the parameters (`PARAM_FIELDS`, `P_*`, choices as codes), the
  FC1 table, the K_sw table and the packed FC2 table (`T_*` parts).

`step_kernel(prev, buf, tab, f, f_r, f_r_dot, x_tool, dt)` (x_tool: the measured tool position
along x, NaN when none) reads the state from `prev`, writes the new
state and the output into `buf` and returns 1 when the caller must keep the old state object
(non-finite dt, or a non-finite result without a strategy switch; see `strategies`), else 0.
"""
from __future__ import annotations

import math

import numpy as np
from vuf_msgs_py.jit import kernel

from . import surface_id
from .packed import part, part2d
from .ftsmc import ftsmc_kernel
from .guard import guard_kernel
from .impedance import derivative_update, impedance_update
from .mrac import mrac_update
from .vuf import U_INIT, adapt_impedance_kernel, fc1_alpha, fc2_evaluate, sqrt, stiffness_seen_kernel, surface_rate

STATE_FIELDS = ("strategy", "delta_x", "delta_xd", "f_last", "f_filt", "have_f", "y_m", "y_m_dot", "k_a", "d", "k",
                "guard_violations", "sigma", "k_sw", "s_prev", "s_started", "touched", "rejected", "s_ff", "s_xx",
                "v_e") + surface_id.FIELDS
(S_STRATEGY, S_X, S_XD, S_F_LAST, S_F_FILT, S_HAVE_F, S_Y_M, S_Y_M_DOT, S_K_A, S_D, S_K, S_GV, S_SIGMA, S_K_SW,
 S_S_PREV, S_S_STARTED, S_TOUCHED, S_REJECTED, S_S_FF, S_S_XX, S_V_E) = range(21)
S_ID = 21                # surface_id's sums (surface_id.NI fields)
NS = S_ID + surface_id.NI
OUTPUT_FIELDS = ("delta_x", "delta_xd", "d", "k", "delta_d", "delta_k", "alpha", "beta1", "beta2", "k_a", "y_m", "e",
                 "ec", "guard_violations", "guard_active", "f", "f_r", "f_dot", "u", "s", "k_sw", "input_ok", "fault",
                 "strategy")
NO = 24
W_STATE = NS + NO        # scratch: a copy of the state, 14 floats for FC2's cuts
NBUF = W_STATE + NS + 14
O_STRATEGY = NS + 23
PARAM_FIELDS = ("m", "d", "k", "f_r", "fdot_tau", "contact_force", "delta_x_limit", "f_ref_min", "fc1_gain_e",
                "fc1_gain_ec", "alpha_floor", "omega", "fc2_gain_ec", "fc2_scale", "g_d", "g_k", "approach_damping",
                "approach_speed", "bandwidth_tau", "surface_rate_tau", "zeta_min", "stiffness_tau", "d_min", "d_max",
                "k_max", "mrac_gamma", "mrac_epsilon", "mrac_zeta", "mrac_omega_m", "k_a_min", "k_a_max",
                "mrac_leak_tau", "guard_psi", "ftsmc_beta", "ftsmc_k1", "ftsmc_phi", "ftsmc_k_max", "ftsmc_k_rate",
                "ftsmc_s_scale", "ftsmc_sdot_scale", "ftsmc_e_eps", "ftsmc_k_e_hat", "ftsmc_xe_dot_hat",
                "ftsmc_v_max", "ftsmc_v_approach", "ftsmc_int_band", "ftsmc_sigma_max", "surface_id_rel_err",
                "surface_id_resolution")
(P_M, P_D, P_K, P_F_R, P_FDOT_TAU, P_CONTACT, P_LIMIT, P_F_REF_MIN, P_FC1_GAIN_E, P_FC1_GAIN_EC, P_ALPHA_FLOOR,
 P_OMEGA, P_FC2_GAIN_EC, P_FC2_SCALE, P_G_D, P_G_K, P_APPROACH_DAMPING, P_APPROACH_SPEED, P_BANDWIDTH_TAU,
 P_SURFACE_RATE_TAU, P_ZETA_MIN, P_STIFFNESS_TAU, P_D_MIN, P_D_MAX, P_K_MAX, P_GAMMA, P_EPSILON, P_ZETA, P_OMEGA_M,
 P_K_A_MIN, P_K_A_MAX, P_LEAK_TAU, P_PSI, P_BETA_S, P_K1, P_PHI, P_KSW_MAX, P_KSW_RATE, P_S_SCALE, P_SDOT_SCALE,
 P_E_EPS, P_K_E_HAT, P_XE_DOT_HAT, P_V_MAX, P_V_APPROACH, P_INT_BAND, P_SIGMA_MAX, P_ID_REL_ERR, P_ID_RESOLUTION,
 P_STRATEGY, P_OFFSET, P_BETA2_EC, P_GUARD) = range(53)
T_PARAMS, T_FC1, T_KSW, T_FC2 = range(4)
CONSTANT, VUF_MRAIC, FTSMC = 0, 1, 2      # = vuf_msgs_py.state_layout.STRATEGY_IDS (checked in strategies)


@kernel
def _finite(x):
    return not (math.isinf(x) or math.isnan(x))


@kernel
def _state(b, strategy, x, v, f_last, f_filt, y_m, y_m_dot, k_a, d, k, gv, sigma, k_sw, s_prev, s_started,
           touched, rejected, s_ff, s_xx, v_e):
    b[S_STRATEGY], b[S_X], b[S_XD], b[S_F_LAST], b[S_F_FILT], b[S_HAVE_F] = strategy, x, v, f_last, f_filt, 1.0
    b[S_Y_M], b[S_Y_M_DOT], b[S_K_A], b[S_D], b[S_K], b[S_GV] = y_m, y_m_dot, k_a, d, k, gv
    b[S_SIGMA], b[S_K_SW], b[S_S_PREV], b[S_S_STARTED], b[S_TOUCHED] = sigma, k_sw, s_prev, s_started, touched
    b[S_REJECTED], b[S_S_FF], b[S_S_XX], b[S_V_E] = rejected, s_ff, s_xx, v_e


@kernel
def _output(b, x, v, d, k, delta_d, delta_k, alpha, beta1, beta2, k_a, y_m, e, ec, gv, active, f, f_r, f_dot, u,
            s, k_sw, ok, fault, strategy):
    o = NS
    b[o], b[o + 1], b[o + 2], b[o + 3], b[o + 4], b[o + 5] = x, v, d, k, delta_d, delta_k
    b[o + 6], b[o + 7], b[o + 8], b[o + 9], b[o + 10], b[o + 11] = alpha, beta1, beta2, k_a, y_m, e
    b[o + 12], b[o + 13], b[o + 14], b[o + 15], b[o + 16], b[o + 17] = ec, gv, active, f, f_r, f_dot
    b[o + 18], b[o + 19], b[o + 20], b[o + 21], b[o + 22], b[o + 23] = u, s, k_sw, ok, fault, strategy


@kernel
def _hold(st, b, p, f, f_r, ok, fault):
    """The output of a step that keeps the state st (its copy in b is the state returned)."""
    vuf = st[S_STRATEGY] == VUF_MRAIC
    d, k = (st[S_D], st[S_K]) if vuf else (p[P_D], p[P_K])
    _output(b, st[S_X], 0.0, d, k, 0.0, 0.0, 0.0, 0.0, 0.0, st[S_K_A], st[S_Y_M], f_r - f, 0.0, st[S_GV], 0.0, f,
            f_r, 0.0, 0.0, 0.0, st[S_K_SW], 1.0 if ok else 0.0, 1.0 if fault else 0.0, st[S_STRATEGY])


@kernel
def _switch(st, p):
    """Bumpless transfer: keep delta_x, delta_xd and the force filter, restart the rest."""
    st[S_STRATEGY] = p[P_STRATEGY]
    st[S_Y_M], st[S_Y_M_DOT], st[S_K_A], st[S_D], st[S_K] = st[S_F_LAST], 0.0, 1.0, p[P_D], p[P_K]
    st[S_SIGMA] = st[S_K_SW] = st[S_S_PREV] = st[S_S_STARTED] = st[S_TOUCHED] = 0.0
    st[S_S_FF] = st[S_S_XX] = st[S_V_E] = 0.0
    st[S_ID:NS] = 0.0


@kernel
def step_kernel(prev, b, tab, f, f_r, f_r_dot, x_tool, dt):
    """One control period of the selected strategy into b (module docstring)."""
    p = part(tab, T_PARAMS)
    ok = True
    if not (_finite(f) and _finite(f_r) and _finite(f_r_dot)):
        ok = False
        f = f if _finite(f) else prev[S_F_LAST]
        f_r = f_r if _finite(f_r) else p[P_F_R]
        f_r_dot = f_r_dot if _finite(f_r_dot) else 0.0
    st = b[W_STATE:W_STATE + NS]
    st[:] = prev[:NS]
    if not (_finite(dt) and dt > 0.0):
        _hold(st, b, p, f, f_r, False, False)
        return 1
    switched = st[S_STRATEGY] != p[P_STRATEGY]
    if switched:
        _switch(st, p)
    if st[S_HAVE_F] != 0.0:
        f_filt, f_dot = derivative_update(f, st[S_F_FILT], p[P_FDOT_TAU], dt)
    else:
        f_filt, f_dot = f, 0.0
    rejected = st[S_REJECTED] + (0.0 if ok else 1.0)
    strategy = p[P_STRATEGY]
    if strategy == VUF_MRAIC:
        _vuf_mraic(st, b, p, tab, f, f_r, f_r_dot, f_dot, f_filt, ok, rejected, x_tool, dt)
    elif strategy == CONSTANT:
        x, v = impedance_update(st[S_X], st[S_XD], f_r, f, p[P_M], p[P_D], p[P_K], dt, p[P_LIMIT])
        _state(b, CONSTANT, x, v, f, f_filt, f_r, 0.0, 1.0, p[P_D], p[P_K], st[S_GV], 0.0, 0.0, 0.0, 0.0, 0.0,
               rejected, 0.0, 0.0, 0.0)
        b[S_ID:NS] = 0.0
        _output(b, x, v, p[P_D], p[P_K], 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, f_r, f_r - f, -f_dot, st[S_GV], 0.0, f, f_r,
                f_dot, f_r, 0.0, 0.0, 1.0 if ok else 0.0, 0.0, CONSTANT)
    else:
        sigma, k_sw, s, x, v, e, _, touched = ftsmc_kernel(
            st[S_SIGMA], st[S_K_SW], st[S_S_PREV], st[S_S_STARTED] != 0.0, st[S_TOUCHED] != 0.0, st[S_X], f, f_r,
            f_r_dot, dt, part2d(tab, T_KSW), p[P_BETA_S], p[P_CONTACT], p[P_INT_BAND], p[P_SIGMA_MAX], p[P_KSW_MAX],
            p[P_KSW_RATE], p[P_S_SCALE], p[P_SDOT_SCALE], p[P_E_EPS], p[P_PHI], p[P_K1], p[P_XE_DOT_HAT],
            p[P_K_E_HAT], p[P_V_MAX], p[P_V_APPROACH], p[P_LIMIT])
        _state(b, FTSMC, x, v, f, f_filt, f_r, 0.0, 1.0, p[P_D], p[P_K], st[S_GV], sigma, k_sw, s, 1.0,
               1.0 if touched else 0.0, rejected, 0.0, 0.0, 0.0)
        b[S_ID:NS] = 0.0
        _output(b, x, v, p[P_D], p[P_K], 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, f_r, e, f_r_dot - f_dot, st[S_GV], 0.0, f,
                f_r, f_dot, 0.0, s, k_sw, 1.0 if ok else 0.0, 0.0, FTSMC)
    o = NS
    if not _finite(b[S_X] + b[S_XD] + b[S_K_A] + b[S_Y_M] + b[S_D] + b[S_K] + b[S_SIGMA] + b[S_K_SW]
                   + b[o + 4] + b[o + 5] + b[o + 6] + b[o + 18]):
        b[:NS] = st
        _hold(st, b, p, f, f_r, ok, True)
        return 0 if switched else 1
    return 0


@kernel
def _vuf_mraic(st, b, p, tab, f, f_r, f_r_dot, f_dot, f_filt, ok, rejected, x_tool, dt):
    """FC1 -> alpha, FC2 -> (delta_d, delta_k), MRAC -> u, Eq. 30 (see `strategies`)."""
    e = f_r - f
    ec = f_r_dot - f_dot
    # relative inputs: one set of gains for any f_r (see vuf.normalised_inputs)
    f_ref = abs(f_r) if abs(f_r) > p[P_F_REF_MIN] else p[P_F_REF_MIN]
    e_n = e / f_ref
    ec_n = p[P_FC2_GAIN_EC] * ec / f_ref
    alpha = fc1_alpha(part(tab, T_FC1), p[P_FC1_GAIN_E] * abs(e_n), p[P_FC1_GAIN_EC] * abs(ec_n), p[P_ALPHA_FLOOR])
    omega = p[P_OMEGA]
    beta1 = abs(e_n) + omega                                     # Eq. 24 on x_1 = U e_n
    beta2 = (abs(ec_n) if p[P_BETA2_EC] != 0.0 else abs(e_n)) + omega
    delta_d, delta_k = fc2_evaluate(part(tab, T_FC2), b[W_STATE + NS:], U_INIT * e_n, U_INIT * ec_n, alpha,
                                    beta1, beta2)
    contact = f > p[P_CONTACT]
    # the rate relative to the surface's (v_e): f' = k_e (x' - x_e') on a moving surface too
    s_ff, s_xx, k_seen = stiffness_seen_kernel(st[S_S_FF], st[S_S_XX], f_dot, st[S_XD] - st[S_V_E], contact,
                                               p[P_STIFFNESS_TAU], dt)
    # with the measured tool position, k^ and v_e from the contact's own equation (surface_id)
    x_id = x_tool if p[P_ID_REL_ERR] > 0.0 else math.nan
    k_id, v_id, identified = surface_id.identify_step(st[S_ID:NS], b[S_ID:NS], f, x_id, contact, p[P_STIFFNESS_TAU],
                                                     p[P_ID_REL_ERR], p[P_ID_RESOLUTION], dt)
    if identified:
        k_seen = k_id
    d, k = adapt_impedance_kernel(st[S_D], st[S_K], delta_d, delta_k, contact, st[S_K_A] * f_r, p[P_OFFSET] != 0.0,
                                  p[P_D], p[P_K], p[P_FC2_SCALE], p[P_G_D], p[P_G_K], p[P_APPROACH_DAMPING],
                                  p[P_APPROACH_SPEED], p[P_D_MIN], p[P_D_MAX], p[P_K_MAX], dt)
    d_floor = p[P_BANDWIDTH_TAU] * k_seen
    d_crit = p[P_ZETA_MIN] * 2.0 * sqrt(p[P_M] * k_seen)
    if d_crit > d_floor:
        d_floor = d_crit
    if d < d_floor:
        d = d_floor if d_floor < p[P_D_MAX] else p[P_D_MAX]
    d, k, violated, _ = guard_kernel(st[S_D], st[S_K], d, k, int(p[P_GUARD]), p[P_M], p[P_PSI], dt, p[P_D_MIN],
                                     p[P_D_MAX], p[P_K_MAX])
    violations = st[S_GV] + (1.0 if violated else 0.0)
    y_m, y_m_dot, k_a, u, _ = mrac_update(st[S_Y_M], st[S_Y_M_DOT], st[S_K_A], f, f_dot, f_r, contact, p[P_GAMMA],
                                          p[P_EPSILON], p[P_ZETA], p[P_OMEGA_M], p[P_K_A_MIN], p[P_K_A_MAX],
                                          p[P_LEAK_TAU], dt)
    if identified and p[P_SURFACE_RATE_TAU] > 0.0:
        # the fitted rate, no faster than the force loop may be (the joint loop springs back)
        v_e = st[S_V_E] + (1.0 - math.exp(-dt / p[P_BANDWIDTH_TAU])) * (v_id - st[S_V_E]) \
            if p[P_BANDWIDTH_TAU] > 0.0 else v_id
    else:
        v_e = surface_rate(st[S_V_E], st[S_XD], f_dot, k_seen, contact, p[P_SURFACE_RATE_TAU], dt)
    # damping on the velocity relative to the surface's: d (delta_x' - v_e) (see vuf.surface_rate)
    x, v = impedance_update(st[S_X], st[S_XD], u + d * v_e, f, p[P_M], d, k, dt, p[P_LIMIT])
    _state(b, VUF_MRAIC, x, v, f, f_filt, y_m, y_m_dot, k_a, d, k, violations, 0.0, 0.0, 0.0, 0.0, 0.0, rejected,
           s_ff, s_xx, v_e)
    _output(b, x, v, d, k, delta_d, delta_k, alpha, beta1, beta2, k_a, y_m, e, ec, violations,
            1.0 if violated else 0.0, f, f_r, f_dot, u, 0.0, 0.0, 1.0 if ok else 0.0, 0.0, VUF_MRAIC)


def param_vector(params, codes) -> np.ndarray:
    """The `P_*` vector of a ControllerParams (codes: strategy, offset, beta2 from ec, guard mode)."""
    return np.array([float(getattr(params, name)) for name in PARAM_FIELDS] + [float(c) for c in codes])
