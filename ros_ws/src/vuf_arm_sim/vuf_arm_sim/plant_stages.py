"""The rigid-body stages of the compiled plant step and the data layout of its arrays
(plant_kernels has the step itself; plant.py documents the method, equation numbers there):
the RK4 / RK3 stage derivative with the normal contact at each stage, semi-implicit Euler, the
linearly implicit friction step, and the end-of-step measurement.

- ``chain``: the arm's `vuf_description.rbd` joint array;
- ``P`` (P_SIZE): the arm's constants (friction, effort limits, reach, gravity, tool frame);
- ``A`` (A_SIZE): one `PlantParams` (integrator, substeps, switches, environment, sensor);
- ``K`` (K_SIZE): chain, P, A and the guard's limits in one array (`plant_step` takes few
  arguments: numba's dispatch costs ~0.1 µs per array argument);
- ``out`` (O_SIZE): the new q, q̇, applied τ, measured and true wrench, tool pose and twist,
  the sensor's new filter and drift, q̇ where a speed reflex tripped; and, written by the
  caller, the sensor's previous filter and drift and the generators' draws (O_SENSOR_IN);
- ``work`` (WORK_SIZE): the step's workspace (`_workspace`).

The contact law (environment.contact_kernel) and the dynamics (rbd) are the same kernels the
Python API calls: one copy of each. The helpers are inlined into the step (``inline="always"``):
a call passing the workspace tuple costs ~0.4 µs, ~2 µs a step.
"""
from __future__ import annotations

import math

from vuf_description.rbd import CHAIN_COLUMNS, aba_world_views, frame_world_views, world_model_views
from vuf_msgs_py.jit import kernel

from .environment import ENV_C_E, ENV_MU, ENV_SIZE, ENV_V_TANGENTIAL, contact_kernel
from .sensor import SENSOR_SIZE

NJ = 6
# P: the arm's constants
P_B, P_FC, P_FC_VS, P_INV_VS, P_EFFORT, P_REACH, P_GRAVITY, P_FRAME = 0, 6, 12, 18, 19, 25, 26, 29
P_SIZE = 42
# A: one PlantParams
(A_INTEGRATOR, A_SUBSTEPS, A_MAX_JOINT_STEP, A_CONTACT_SUBSTEPS, A_MAX_SUBSTEPS, A_FRICTION, A_GRAVITY,
 A_CLAMP) = range(8)
A_ENV = 8
A_SENSOR = A_ENV + ENV_SIZE
A_SIZE = A_SENSOR + SENSOR_SIZE
RK4, RK3, EULER = 0, 1, 2
# out
O_Q, O_QD, O_TAU, O_WRENCH, O_TRUE, O_P, O_R, O_V, O_FILTERED, O_DRIFT, O_TRIP_QD, O_SENSOR_IN = \
    0, 6, 12, 18, 24, 30, 33, 42, 48, 54, 60, 66
O_SIZE = 87
# K: chain (NJ × CHAIN_COLUMNS), P, A, guard (force limit, brake time constant, NJ speed limits)
K_P = NJ * CHAIN_COLUMNS
K_A = K_P + P_SIZE
K_GUARD = K_A + A_SIZE
K_SIZE = K_GUARD + 2 + NJ
NO_TRIP, FORCE_TRIP, SPEED_TRIP = 0, 1, 2
WORK_SIZE = 3 * NJ * 9 + 4 * NJ * 3 + 14 * NJ * 6 + 9 * NJ + 6 * 12


@kernel
def _workspace(work):
    """(world, scratch, J, Rf, pf, vec, stages) carved from the flat `work` (WORK_SIZE): arrays
    of one shape are slices of one block along its first axis (few reshapes: a C call each).
    vec rows: 0 applied τ, 1 right-hand side, 2 −F(q̇), 3 armature, 4 q̈ / w, 5 u, 6 j_y,
    7 gravity (zero | the stages'), 8 zero; stages rows: 0-3 RK stages, 4 X, 5 the stage's state."""
    a, b, c, d = 3 * NJ * 9, 3 * NJ * 9 + 4 * NJ * 3, 3 * NJ * 9 + 4 * NJ * 3 + 14 * NJ * 6, WORK_SIZE - 72
    b33, b3, b6 = work[0:a].reshape((3, NJ, 3, 3)), work[a:b].reshape((4, NJ, 3)), work[b:c].reshape((14, NJ, 6))
    world = (b33[0], b3[0], b3[1], b6[6], b3[2], b33[1])  # R, p, a, S, h, Io (rbd_kernels)
    scratch = (b6[0:6], b6[8:12], b6[12, 4:6], b6[12, 0:4])  # IA, rows, Du, vecs
    return world, scratch, b6[7], b33[2, 0], b3[3, 0], work[c:d].reshape((9, NJ)), work[d:].reshape((6, 12))


@kernel(inline="always")
def _tool(chain, P, q, world, J, Rf, pf):
    """world at q, and the tool's placement and Jacobian from it."""
    world_model_views(chain, q, world)
    frame_world_views(P[P_FRAME:P_SIZE], world, Rf, pf, J)


@kernel
def _row_dot(J, r, qd):
    s = 0.0
    for j in range(NJ):
        s += J[r, j] * qd[j]
    return s


@kernel(inline="always")
def _gravity(P, A, on, g):
    """g = the arm's gravity when `on` and gravity is switched on in A, else zero."""
    for r in range(3):
        g[r] = P[P_GRAVITY + r] if on and A[A_GRAVITY] > 0.0 else 0.0


@kernel(inline="always")
def _acceleration(chain, P, env, q, qd, t, tau, g, ws, qdd, known):
    """q̈ of the rigid-body part with τ and the normal contact force at (q, q̇, t); `known`:
    ws already holds the kinematics at q."""
    world, scratch, J, Rf, pf, vec, _stages = ws
    if not known:
        _tool(chain, P, q, world, J, Rf, pf)
    xd, yd = 0.0, 0.0
    if env[ENV_C_E] > 0.0:  # only the damper needs the tool velocity
        xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
    f = contact_kernel(env, pf[0], pf[1], xd, yd, t)[0]
    applied, zero = vec[0], vec[8]
    for j in range(NJ):
        applied[j] = tau[j] - f * J[0, j] if f > 0.0 else tau[j]
        zero[j] = 0.0
    aba_world_views(chain, world, g, qd, applied, zero, qdd, scratch)


@kernel(inline="always")
def _stage(chain, P, env, X, t, tau, g, ws, K, known):
    """K = X' = (q̇, q̈) at X = (q, q̇)."""
    for j in range(NJ):
        K[j] = X[NJ + j]
    _acceleration(chain, P, env, X[:NJ], X[NJ:], t, tau, g, ws, K[NJ:], known)


@kernel(inline="always")
def _runge_kutta(chain, P, env, method, q, qd, t, h, tau, g, ws, known):
    """One classic RK4 (or Kutta's third-order) step of (q, q̇) in place (`known`: ws holds
    the kinematics at q)."""
    stages = ws[6]
    X, Y = stages[4], stages[5]
    X[:NJ], X[NJ:] = q, qd
    hh = 0.5 * h
    _stage(chain, P, env, X, t, tau, g, ws, stages[0], known)
    for r in range(12):
        Y[r] = X[r] + hh * stages[0, r]
    _stage(chain, P, env, Y, t + hh, tau, g, ws, stages[1], False)
    if method == RK4:
        for r in range(12):
            Y[r] = X[r] + hh * stages[1, r]
        _stage(chain, P, env, Y, t + hh, tau, g, ws, stages[2], False)
        for r in range(12):
            Y[r] = X[r] + h * stages[2, r]
        _stage(chain, P, env, Y, t + h, tau, g, ws, stages[3], False)
        for r in range(12):
            X[r] = X[r] + h * (stages[0, r] * (1.0 / 6.0) + stages[1, r] * (2.0 / 6.0)
                               + stages[2, r] * (2.0 / 6.0) + stages[3, r] * (1.0 / 6.0))
    else:
        for r in range(12):
            Y[r] = X[r] + h * (2.0 * stages[1, r] - stages[0, r])
        _stage(chain, P, env, Y, t + h, tau, g, ws, stages[2], False)
        for r in range(12):
            X[r] = X[r] + h * (stages[0, r] * (1.0 / 6.0) + stages[1, r] * (4.0 / 6.0) + stages[2, r] * (1.0 / 6.0))
    q[:], qd[:] = X[:NJ], X[NJ:]


@kernel(inline="always")
def _friction_linearised(P, qd, h, neg_f, armature):
    """(−F(q̇), h·∂F/∂q̇) for F = b q̇ + f_c tanh(q̇/v_s)."""
    for j in range(NJ):
        th = math.tanh(qd[j] * P[P_INV_VS])
        neg_f[j] = -(P[P_B + j] * qd[j] + P[P_FC + j] * th)
        armature[j] = h * (P[P_B + j] + P[P_FC_VS + j] * (1.0 - th * th))


@kernel(inline="always")
def _euler(chain, P, A, env, q, qd, t, h, tau, g, ws, known):
    """Semi-implicit Euler substep in place: q̇⁺ = q̇ + h (M + h·D)⁻¹(τ − f·J_xᵀ − F(q̇) − C q̇ − G),
    q⁺ = q + h q̇⁺ (joint friction linearly implicit, as in `_dissipate`)."""
    world, scratch, J, Rf, pf, vec, _stages = ws
    rhs, neg_f, armature, qdd = vec[1], vec[2], vec[3], vec[4]
    if not known:
        _tool(chain, P, q, world, J, Rf, pf)
    xd, yd = 0.0, 0.0
    if env[ENV_C_E] > 0.0:
        xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
    f = contact_kernel(env, pf[0], pf[1], xd, yd, t)[0]
    friction = A[A_FRICTION] > 0.0
    if friction:
        _friction_linearised(P, qd, h, neg_f, armature)
    for j in range(NJ):
        rhs[j] = tau[j] - f * J[0, j] if f > 0.0 else tau[j]
        if friction:
            rhs[j] = rhs[j] + neg_f[j]
        else:
            armature[j] = 0.0
    aba_world_views(chain, world, g, qd, rhs, armature, qdd, scratch)
    for j in range(NJ):
        qd[j] = qd[j] + h * qdd[j]
        q[j] = q[j] + h * qd[j]


@kernel(inline="always")
def _dissipate(chain, P, env, qd, t, dt, joint_friction, ws):
    """Linearly implicit Euler step of joint and tangential friction over dt, in place:
    (M + dt·D) Δq̇ = dt·(−F(q̇) + j_y f_t), the rank-one tangential damping by Sherman–Morrison.
    `ws` holds world and J at the step's final q."""
    mu = env[ENV_MU]
    if not (joint_friction or mu > 0.0):
        return
    world, scratch, J, _Rf, pf, vec, _stages = ws
    rhs, armature, w, u, zero, j_y = vec[1], vec[3], vec[4], vec[5], vec[8], vec[6]
    if joint_friction:
        _friction_linearised(P, qd, dt, rhs, armature)
    for j in range(NJ):
        zero[j] = 0.0
        j_y[j] = J[1, j]
        if not joint_friction:
            rhs[j], armature[j] = 0.0, 0.0
    c_t = 0.0
    if mu > 0.0:
        xd, yd = _row_dot(J, 0, qd), _row_dot(J, 1, qd)
        f, f_t, _x_e, _xe_dot = contact_kernel(env, pf[0], pf[1], xd, yd, t)
        if f > 0.0:
            for j in range(NJ):
                rhs[j] = rhs[j] + f_t * j_y[j]
            v_t = env[ENV_V_TANGENTIAL]
            sech = 1.0 / math.cosh(min(abs(yd) / v_t, 350.0))
            c_t = mu * f * sech * sech / v_t
    g = vec[7, :3]
    g[:] = 0.0
    aba_world_views(chain, world, g, zero, rhs, armature, w, scratch)
    if c_t > 0.0:
        # (A + g j_y j_yᵀ)⁻¹ r = w − u·g(j_y·w)/(1 + g j_y·u), u = A⁻¹ j_y
        aba_world_views(chain, world, g, zero, j_y, armature, u, scratch)
        gain = dt * c_t
        jw, ju = 0.0, 0.0
        for j in range(NJ):
            jw += j_y[j] * w[j]
            ju += j_y[j] * u[j]
        s = gain * jw / (1.0 + gain * ju)
        for j in range(NJ):
            w[j] = w[j] - u[j] * s
    for j in range(NJ):
        qd[j] = qd[j] + dt * w[j]


@kernel(inline="always")
def _measure(env, qd, t, ws, out):
    """True wrench (6,), tool position, rotation, twist into out from `ws` at the final q:
    (f, x_e, in contact)."""
    _world, _scratch, J, Rf, pf, _vec, _stages = ws
    for r in range(6):
        out[O_V + r] = _row_dot(J, r, qd)
    for r in range(3):
        out[O_P + r] = pf[r]
        for k in range(3):
            out[O_R + 3 * r + k] = Rf[r, k]
    f, f_t, x_e, _xe_dot = contact_kernel(env, pf[0], pf[1], out[O_V], out[O_V + 1], t)
    for r in range(6):
        out[O_TRUE + r] = 0.0
    if f > 0.0:
        out[O_TRUE], out[O_TRUE + 1] = f, -f_t
    return f, x_e, pf[0] > x_e


