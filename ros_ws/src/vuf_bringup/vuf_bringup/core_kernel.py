"""The core backend's stretch of ordinary steps in one compiled call (issue 14).

`run_steps` runs, for each step, what run_core's loop does with the three stages' objects:
arm_sim's state → the controller's sample (the /ee_pose quaternion and back, the wrench and
rotation screens, F/T compensation, the strategy kernel, the labelled values and their check)
→ ik_pid (x_r(t) + Δx, inner_kernel.step) → the plant kernel, and writes the step's row for
`StepBatch`. It calls the kernels the objects call (plant_kernels.plant_step,
controller_kernel.step_kernel, inner_kernel.step, ft_compensation.compensate,
outer_loop.rotation_code, quaternion, reference.reference_position): no maths of its own.

It only runs what is ordinary, and stops *before* a step that is not: a sample the screens
drop, a force that would latch a fault (f_max, f_rate_max), a strategy result the stage's
check refuses, an IK that fails or clamps, any PID flag. That step then runs through the
objects (vuf_bringup.fused_steps hands the state back first), whose code says what happens
and in words. A protective stop's trip is committed (the plant kernel brakes within the
step) and ends the stretch after it, so that the objects engage the stop and report it.
Every decision the objects make beyond those comparisons (supervision, zeroing, retract,
holding, diagnostics) stays theirs: fused_steps enters a stretch only in the state where
they make none.
"""
from __future__ import annotations

import math

import numpy as np
from vuf_msgs_py.jit import kernel
from vuf_msgs_py.quaternion import from_matrix, to_matrix

from vuf_arm_sim.plant_kernels import (NO_TRIP, O_DRIFT, O_FILTERED, O_P, O_Q, O_QD, O_R, O_SENSOR_IN, O_TAU, O_TRUE,
                                       O_WRENCH, plant_step)
from vuf_controller.controller_kernel import NS, O_STRATEGY, step_kernel
from vuf_controller.ft_compensation import compensate
from vuf_controller.inner_kernel import BAD_DT, BAD_Q, BAD_QDES, BAD_TAU_G, IK_CLAMPED, IK_FIRST_FAILED, IK_OK, \
    RESTARTED
from vuf_controller.inner_kernel import step as inner_step
from vuf_controller.outer_loop import rotation_code
from vuf_controller.reference import reference_position

LIMIT, EVENT, TRIPPED = 0, 1, 2  # why a stretch ended: m steps run, the next needs the objects, a trip
# c: the controller's constants for the stretch
C_F_PLAUSIBLE, C_F_MAX, C_F_RATE_MAX, C_X_LIMIT, C_F_R, C_TOOL_POSE, C_MG, C_ZEROINGS, C_DEFAULT_SID, \
    C_DROPPED, C_SIZE = range(11)
# g: the scalars carried from step to step (in and out)
G_T, G_T_GOOD, G_HAS_T_GOOD, G_F_HELD, G_X_E, G_STATE_ROW, G_F, G_F_MEASURED, G_N, G_VALID, G_TRIP, G_TRIP_F, \
    G_BRAKED, G_F_TRUE, G_INSIDE, G_SIZE = range(16)
N_OUT = O_STRATEGY - NS  # the strategy's labelled outputs (strategies.VALUE_NAMES)
N_VALUES = N_OUT + 4 + 15  # outer_loop.STEP_VALUE_NAMES
ROW_WIDTH = 98  # core_backend._slots' columns
ROW_TAU = 85  # where /torque_cmd's efforts start in them
_IK_EVENTS = IK_FIRST_FAILED | IK_CLAMPED | BAD_Q | BAD_QDES | BAD_TAU_G | BAD_DT | RESTARTED


@kernel
def run_steps(m, k0, period_ns, dt, pK, pwork, known, cur0, sensed, filtered0, draws, outs, c, bias, com,
              known_ids, prev0, bufs, tab, perm, ref, ibuf, ivec0, ivecs, quat_ref, rows, frames, g):
    """Up to m steps from step k0 (sim time k·period_ns): (steps committed, LIMIT / EVENT /
    TRIPPED). cur0: the present plant output in plant_kernels' O_* slots (q, q̇, wrenches, pose,
    applied τ; a sensed sensor's filter and drift in O_FILTERED, O_DRIFT); sensed: not the ideal
    sensor (`filtered0`: its filter has a state; draws[i]: step i's noise and walk, plant.py's
    `ft_sensor.draws`); outs[i], bufs[i], ivecs[i], rows[i]: step i's plant output, controller
    buffer, inner-loop state vector and recorded row; frames: the last committed sample's F/T
    frames; g: the G_* scalars, updated to the last committed step."""
    Rc = np.empty((3, 3))
    fr = np.empty((5, 6))
    V = np.empty(N_VALUES)
    p_ref = np.empty(3)
    qq = np.empty((2, 6))
    tau = np.empty(6)
    for i in range(m):
        t = ((k0 + i) * period_ns) / 1e9
        cur = cur0 if i == 0 else outs[i - 1]
        w = cur[O_WRENCH:O_WRENCH + 6]
        qx, qy, qz, qw = from_matrix(cur[O_R:O_R + 9].reshape((3, 3)))
        # impedance_controller: the pose as it decodes /ee_pose, then ImpedanceStage.step's screens
        x_tool = math.nan
        if c[C_TOOL_POSE] != 0.0:
            if not to_matrix(qx, qy, qz, qw, Rc):
                return i, EVENT
            x_tool = cur[O_P]
        else:
            Rc[:, :] = 0.0
            Rc[0, 0] = Rc[1, 1] = Rc[2, 2] = 1.0
        for j in range(6):
            if not abs(w[j]) <= c[C_F_PLAUSIBLE]:  # NaN too
                return i, EVENT
        has_good = g[G_HAS_T_GOOD] != 0.0
        if has_good and not t > g[G_T_GOOD]:
            return i, EVENT
        if rotation_code(Rc) != 2:
            return i, EVENT
        compensate(Rc, w, bias, c[C_MG], com, fr)
        f = fr[2, 0]
        if f > c[C_F_MAX]:
            return i, EVENT
        if has_good and (f - g[G_F_HELD]) / (t - g[G_T_GOOD]) > c[C_F_RATE_MAX]:
            return i, EVENT
        row = int(g[G_STATE_ROW])
        prev = prev0 if row < 0 else bufs[row]
        buf = bufs[i]
        keep = step_kernel(prev, buf, tab, f, c[C_F_R], 0.0, x_tool, dt)
        if not _values(buf, t, w[0], fr, c, known_ids, V):
            return i, EVENT
        delta_x = V[0]
        # ik_pid
        reference_position(t, ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], p_ref)
        p_cmd = p_ref.copy()
        p_cmd[0] += delta_x
        qq[0, :] = cur[O_Q:O_Q + 6]
        qq[1, :] = cur[O_QD:O_QD + 6]
        flags, _mask, tau_t, _q_des, _integral, _pid_qdes, _tau_g, new = inner_step(
            ibuf, ivec0 if i == 0 else ivecs[i - 1], qq, p_cmd, dt)
        if flags & _IK_EVENTS or not flags & IK_OK:
            return i, EVENT
        # committed from here on
        ivecs[i, :] = new
        for j in range(6):
            tau[j] = tau_t[j]
        _row(rows[i], cur, g[G_X_E], qx, qy, qz, qw, delta_x, V, perm, tau, p_ref, quat_ref)
        frames[:, :] = fr
        g[G_T_GOOD], g[G_HAS_T_GOOD], g[G_F_HELD], g[G_F], g[G_F_MEASURED] = t, 1.0, f, f, w[0]
        if not keep:
            g[G_STATE_ROW] = i
        # arm_sim (Plant.step: the sensor's memory and this step's draws in)
        has_filtered = False
        if sensed:
            has_filtered = filtered0 or i > 0
            if has_filtered:
                outs[i, O_SENSOR_IN:O_SENSOR_IN + 6] = cur[O_FILTERED:O_FILTERED + 6]
            outs[i, O_SENSOR_IN + 6:O_SENSOR_IN + 12] = cur[O_DRIFT:O_DRIFT + 6]
            outs[i, O_SENSOR_IN + 12:O_SENSOR_IN + 21] = draws[i]
        n, valid, trip, trip_f, braked, f_true, x_e, inside = plant_step(
            pK, pwork, cur[O_Q:O_Q + 6], cur[O_QD:O_QD + 6], tau, g[G_T], dt, True, False, has_filtered,
            known or i > 0, outs[i])
        g[G_T] = g[G_T] + dt
        g[G_X_E], g[G_N], g[G_VALID], g[G_TRIP], g[G_TRIP_F] = x_e, n, valid, trip, trip_f
        g[G_BRAKED], g[G_F_TRUE], g[G_INSIDE] = braked, f_true, inside
        if trip != NO_TRIP:
            return i + 1, TRIPPED
    return m, LIMIT


@kernel
def _values(buf, t, f_measured, fr, c, known_ids, V):
    """The sample's labelled values in STEP_VALUE_NAMES order into V (ImpedanceStage's
    `_strategy_values` and `_ft_values`, not zeroing); False where the stage's check would
    refuse them (a non-finite sum, |Δx| over the limit) or the strategy id is no number."""
    for j in range(N_OUT):
        V[j] = buf[NS + j]
    sid = buf[O_STRATEGY]
    if not math.isfinite(sid):
        return False
    code = int(sid)
    V[N_OUT] = t
    V[N_OUT + 1] = float(code) if 0 <= code < known_ids.shape[0] and known_ids[code] else c[C_DEFAULT_SID]
    V[N_OUT + 2] = 0.0
    V[N_OUT + 3] = c[C_DROPPED]
    V[N_OUT + 4], V[N_OUT + 5], V[N_OUT + 6] = f_measured, 0.0, c[C_ZEROINGS]
    for a in range(6):
        V[N_OUT + 7 + 2 * a], V[N_OUT + 8 + 2 * a] = fr[3, a], fr[4, a]
    total = 0.0
    for j in range(N_VALUES):
        total += V[j]
    limit = c[C_X_LIMIT]
    return math.isfinite(total) and -limit <= V[0] <= limit


@kernel
def _row(r, cur, x_e, qx, qy, qz, qw, delta_x, V, perm, tau, p_ref, quat_ref):
    """The step's row in core_backend._slots' order."""
    r[0:6] = cur[O_WRENCH:O_WRENCH + 6]
    r[6:9] = cur[O_P:O_P + 3]
    r[9], r[10], r[11], r[12] = qx, qy, qz, qw
    r[13:19] = cur[O_Q:O_Q + 6]
    r[19:25] = cur[O_QD:O_QD + 6]
    r[25:31] = cur[O_TAU:O_TAU + 6]
    r[31], r[32], r[33] = x_e, cur[O_P + 1], cur[O_P + 2]
    r[34:40] = cur[O_TRUE:O_TRUE + 6]
    r[40], r[41], r[42] = delta_x, 0.0, 0.0
    for j in range(perm.shape[0]):
        r[43 + j] = V[perm[j]]
    r[ROW_TAU:ROW_TAU + 6] = tau
    r[91:94] = p_ref
    r[94:98] = quat_ref
