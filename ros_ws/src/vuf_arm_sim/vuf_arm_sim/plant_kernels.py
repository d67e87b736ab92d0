"""The compiled plant step (numba): what `Plant.step` does in one call (plant.py documents the
method; equation numbers there). plant_stages holds the stages and the arrays' layout; this
module chooses the substeps, runs the protective stop's reflexes and brake, and samples the
sensor (sensor.sample_kernel, the one copy of its maths).
"""
from __future__ import annotations

import math

import numpy as np
from vuf_description.rbd import CHAIN_COLUMNS, crba_world_views, gravity_world_views
from vuf_msgs_py.jit import kernel

from .environment import ENV_C_E, contact_kernel, stiffness_kernel, surface_kernel
from .plant_stages import (A_CLAMP, A_CONTACT_SUBSTEPS, A_ENV, A_FRICTION, A_GRAVITY, A_INTEGRATOR, A_MAX_JOINT_STEP,
                           A_MAX_SUBSTEPS, A_SENSOR, A_SIZE, A_SUBSTEPS, EULER, FORCE_TRIP, K_A, K_GUARD, K_P, K_SIZE,
                           NJ, NO_TRIP, O_DRIFT, O_FILTERED, O_P, O_Q, O_QD, O_R, O_SENSOR_IN, O_SIZE, O_TAU,
                           O_TRIP_QD, O_TRUE, O_V, O_WRENCH, P_B, P_EFFORT, P_FC, P_FC_VS, P_FRAME, P_GRAVITY,
                           P_INV_VS, P_REACH, P_SIZE, RK3, RK4, SPEED_TRIP, WORK_SIZE, _dissipate, _euler, _gravity,
                           _measure, _row_dot, _runge_kutta, _tool, _workspace)
from .sensor import S_IDEAL, sample_kernel

__all__ = ["A_CLAMP", "A_CONTACT_SUBSTEPS", "A_ENV", "A_FRICTION", "A_GRAVITY", "A_INTEGRATOR", "A_MAX_JOINT_STEP",
           "A_MAX_SUBSTEPS", "A_SENSOR", "A_SIZE", "A_SUBSTEPS", "EULER", "FORCE_TRIP", "K_A", "K_GUARD", "K_P",
           "K_SIZE", "NJ", "NO_TRIP", "O_DRIFT", "O_FILTERED", "O_P", "O_Q", "O_QD", "O_R", "O_SENSOR_IN", "O_SIZE",
           "O_TAU", "O_TRIP_QD", "O_TRUE", "O_V", "O_WRENCH", "P_B", "P_EFFORT", "P_FC", "P_FC_VS", "P_FRAME",
           "P_GRAVITY", "P_INV_VS", "P_REACH", "P_SIZE", "RK3", "RK4", "SPEED_TRIP", "WORK_SIZE", "dissipate_state",
           "measure_state", "plant_step"]


@kernel
def measure_state(chain, P, A, q, qd, t, out):
    """`_measure` at (q, q̇, t) (Plant.observe and the sensor's rest state)."""
    ws = _workspace(np.empty(WORK_SIZE))
    _tool(chain, P, q, ws[0], ws[2], ws[3], ws[4])
    return _measure(A[A_ENV:A_SENSOR], qd, t, ws, out)


@kernel
def dissipate_state(chain, P, A, q, qd, t, dt, joint_friction):
    """`_dissipate` alone at (q, q̇, t), q̇ updated in place (Plant._dissipate)."""
    ws = _workspace(np.empty(WORK_SIZE))
    _tool(chain, P, q, ws[0], ws[2], ws[3], ws[4])
    _dissipate(chain, P, A[A_ENV:A_SENSOR], qd, t, dt, joint_friction, ws)


@kernel
def _row_dot_vec(a, b):
    s = 0.0
    for j in range(a.shape[0]):
        s += a[j] * b[j]
    return s


@kernel(inline="always")
def _substeps(P, A, env, J, x, y, qd, t, dt):
    """Substeps for this period: by joint speed, and contact_substeps when the tool may cross
    the surface within the period (the penalty force has a kink there)."""
    speed = math.sqrt(_row_dot_vec(qd, qd))
    n = int(A[A_SUBSTEPS])
    if speed * dt > n * A[A_MAX_JOINT_STEP]:
        n = int(math.ceil(speed * dt / A[A_MAX_JOINT_STEP]))
    contact_n = int(A[A_CONTACT_SUBSTEPS])
    if contact_n > n:
        x_e, dxe_dy, dxe_dt = surface_kernel(env, y, t)
        gap = x - x_e
        # cheap bound first: the gap cannot close or open by more than this in one period
        if abs(gap) <= ((1.0 + abs(dxe_dy)) * P[P_REACH] * speed + abs(dxe_dt)) * dt:
            xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
            if (gap > 0.0) != (gap + (xd - dxe_dy * yd - dxe_dt) * dt > 0.0):
                n = contact_n
    return min(n, int(A[A_MAX_SUBSTEPS]))


@kernel(inline="always")
def _may_trip(env, J, x, y, qd, t, dt, limit):
    """Whether the force could reach `limit` within this period (at twice the present
    penetration rate, a margin for acceleration within the period)."""
    xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
    x_e, dxe_dy, dxe_dt = surface_kernel(env, y, t)
    rate = max(xd - dxe_dy * yd - dxe_dt, 0.0)
    penetration = x - x_e + 2.0 * dt * rate
    return penetration > 0.0 and stiffness_kernel(env, t) * penetration + env[ENV_C_E] * rate >= limit


@kernel
def _speed_over(qd, limits):
    for j in range(NJ):
        if abs(qd[j]) > limits[j]:
            return True
    return False


@kernel(inline="always")
def _reflex(chain, P, env, q, qd, t, force_limit, speed_limits, ws):
    """(trip, f) of the protective stop's reflexes at (q, q̇, t) (protective_stop.py)."""
    world, _scratch, J, Rf, pf, _vec, _stages = ws
    _tool(chain, P, q, world, J, Rf, pf)
    xd, yd = 0.0, 0.0
    if env[ENV_C_E] > 0.0:
        xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
    f = contact_kernel(env, pf[0], pf[1], xd, yd, t)[0]
    if f > force_limit:
        return FORCE_TRIP, f
    return (SPEED_TRIP if _speed_over(qd, speed_limits) else NO_TRIP), f


@kernel(inline="always")
def _integrate(chain, P, A, q, qd, tau, t0, dt, n, guard_on, braked, force_limit, brake_tc, speed_limits,
               ws, out, known):
    """The period in n substeps from (q, q̇) (copied into out; `known`: ws holds the
    kinematics at q): (trip, f at the trip, braked, f, x_e, in contact) at the end."""
    env = A[A_ENV:A_SENSOR]
    integrator = int(A[A_INTEGRATOR])
    vec = ws[5]
    g = vec[7, 3:6]
    qn, qdn = out[O_Q:O_Q + NJ], out[O_QD:O_QD + NJ]
    qn[:], qdn[:] = q, qd
    h = dt / n
    trip, trip_f = NO_TRIP, 0.0
    zero_tau = vec[8]
    for i in range(n):
        _gravity(P, A, not braked, g)  # braked: the drive holds gravity, the command is ignored
        applied = tau
        if braked:
            zero_tau[:] = 0.0
            applied = zero_tau
        if integrator == EULER:
            _euler(chain, P, A, env, qn, qdn, t0 + i * h, h, applied, g, ws, known)
        else:
            _runge_kutta(chain, P, env, integrator, qn, qdn, t0 + i * h, h, applied, g, ws, known)
        known = False
        if braked:  # the brake's damping M/τ_b, exactly: q̇ ← q̇·exp(−h/τ_b)
            decay = math.exp(-h / brake_tc)
            for j in range(NJ):
                qdn[j] = qdn[j] * decay
        if guard_on and not braked and i < n - 1:
            trip, trip_f = _reflex(chain, P, env, qn, qdn, t0 + (i + 1) * h, force_limit, speed_limits, ws)
            known = True  # the reflex left the kinematics at the new q
            if trip != NO_TRIP:
                braked = True
                out[O_TRIP_QD:O_TRIP_QD + NJ] = qdn
    t = t0 + dt
    world, scratch, J, Rf, pf, _vec, _stages = ws
    _tool(chain, P, qn, world, J, Rf, pf)
    _dissipate(chain, P, env, qdn, t, dt, A[A_FRICTION] > 0.0 and integrator != EULER, ws)
    f, x_e, inside = _measure(env, qdn, t, ws, out)
    if guard_on and not braked:  # tripped at the period's end: braked from the next
        if f > force_limit:
            trip, trip_f = FORCE_TRIP, f
        elif _speed_over(qdn, speed_limits):
            trip = SPEED_TRIP
            out[O_TRIP_QD:O_TRIP_QD + NJ] = qdn
    if braked:  # what the drive applied at the end: gravity held, the joints damped
        M, G = vec[1:7], vec[0]
        for r in range(3):
            g[r] = P[P_GRAVITY + r]
        gravity_world_views(chain, world, g, G)
        crba_world_views(chain, world, M, scratch)
        for j in range(NJ):
            out[O_TAU + j] = G[j] - _row_dot(M, j, qdn) / brake_tc
    else:
        out[O_TAU:O_TAU + NJ] = tau
    return trip, trip_f, braked, f, x_e, inside


@kernel(inline="always")
def _applied_torque(P, A, tau_cmd, tau):
    """τ to apply (clamped to the effort limits if A says so; zero if not finite): valid."""
    s = 0.0
    for j in range(NJ):
        s += tau_cmd[j]
    if not math.isfinite(s):  # NaN or ±inf anywhere (or an overflow)
        tau[:] = 0.0
        return False
    for j in range(NJ):
        v, lim = tau_cmd[j], P[P_EFFORT + j]
        tau[j] = v if A[A_CLAMP] == 0.0 or -lim <= v <= lim else (lim if v > 0.0 else -lim)
    return True


@kernel
def plant_step(K, work, q, qd, tau_cmd, t0, dt, guard_on, braked, has_filtered, known, out):
    """One control period (Plant.step): out filled; returns (substeps, τ valid, trip, f at the
    trip, braked, f, x_e, in contact). `work` (WORK_SIZE) ends holding the kinematics at the
    new q; `known`: it holds them at q already (the previous step ended there)."""
    chain = K[0:K_P].reshape((NJ, CHAIN_COLUMNS))
    P, A, G = K[K_P:K_A], K[K_A:K_GUARD], K[K_GUARD:K_SIZE]
    force_limit, brake_tc, speed_limits = G[0], G[1], G[2:]
    ws = _workspace(work)
    tau = np.empty(NJ)
    valid = _applied_torque(P, A, tau_cmd, tau)
    env = A[A_ENV:A_SENSOR]
    world, _scratch, J, Rf, pf, _vec, _stages = ws
    if not known:
        _tool(chain, P, q, world, J, Rf, pf)
    x, y = pf[0], pf[1]
    n = _substeps(P, A, env, J, x, y, qd, t0, dt)
    fine = min(int(A[A_CONTACT_SUBSTEPS]), int(A[A_MAX_SUBSTEPS]))
    if guard_on and not braked and n < fine and _may_trip(env, J, x, y, qd, t0, dt, force_limit):
        n = fine  # find the crossing within dt/n
    trip, trip_f, braked_out, f, x_e, inside = _integrate(
        chain, P, A, q, qd, tau, t0, dt, n, guard_on, braked, force_limit, brake_tc, speed_limits, ws, out, True)
    if trip != NO_TRIP and n < fine:  # tripped unforeseen (a joint spun up): find it within dt/n
        n = fine
        trip, trip_f, braked_out, f, x_e, inside = _integrate(
            chain, P, A, q, qd, tau, t0, dt, n, guard_on, braked, force_limit, brake_tc, speed_limits, ws, out, False)
    _sense(P, A, has_filtered, dt, out)
    return n, valid, trip, trip_f, braked_out, f, x_e, inside


@kernel(inline="always")
def _sense(P, A, has_filtered, dt, out):
    """The sensor's sample of the true wrench at the final pose (sensor.sample_kernel)."""
    sp = A[A_SENSOR:A_SIZE]
    wrench = out[O_TRUE:O_TRUE + 6]
    if sp[S_IDEAL] > 0.0:  # the exact contact wrench; filter and drift untouched
        out[O_WRENCH:O_WRENCH + 6] = wrench
        return
    g = np.empty(3)
    for r in range(3):
        g[r] = P[P_GRAVITY + r] if A[A_GRAVITY] > 0.0 else 0.0
    R = out[O_R:O_R + 9].reshape((3, 3))
    previous = out[O_SENSOR_IN:O_SENSOR_IN + 21]
    sample_kernel(sp, wrench, R, g, previous[0:6], has_filtered, previous[6:12], previous[12:21], dt,
                  out[O_FILTERED:O_FILTERED + 6], out[O_DRIFT:O_DRIFT + 6], out[O_WRENCH:O_WRENCH + 6])
