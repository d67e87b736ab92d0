"""The compiled inner-loop step of `inner_loop.InnerLoop`: IK → qd_des → G(q) → joint PID in one
kernel call (numba, `vuf_msgs_py.jit`); `inner_loop` keeps the dataclasses and the words.

Arrays (float64), built once per (arm, IK params, PID params) or per step; one ``buffer``
(`pack`) holds the first three, as every array argument costs the dispatcher ~0.3 µs:

- ``loop``: [kind, IK length, PID rows (6 x 5, `pid.PIDParams.rows`), gravity (3),
  rbd chain (6 x CHAIN_COLUMNS), the IK's own packed vector]; kind 0 = closed form
  (`ik_kernel`), 1 = damped least squares (`ik_dls`).
- the commanded rotation R (9, row-major; `rotation_slot`), written when it changes;
- ``work``: the rbd world of G(q), then the IK's workspace.
- ``qq`` (2, 6): q and qd of the step.
- ``state`` (N_STATE, `STATE_*` slots): the PID state (integral, held q_des and whether there
  is one, tau_g, tau) and the inner loop's last IK target (and whether there is one, and
  whether the joints were held).

Both kernels return (flags, saturation mask, tau, [q_des,] integral, PID q_des, tau_g[, the
next state vector]); the flag bits say what happened (IK ok, first IK call failed, target
clamped, the PID's input faults as in `pid.step`, PID restarted at G(q)).
"""
from __future__ import annotations

import math

import numpy as np

from vuf_description.rbd_kernels import CHAIN_COLUMNS, WORLD_SIZE, gravity_world, world_model
from vuf_msgs_py.jit import kernel

from . import ik_dls, ik_kernel
from .pid import good6, law

CLOSED_FORM, DLS = 0.0, 1.0
KIND, N_IK, ROWS, GRAVITY, CHAIN = 0, 1, 2, 32, 35
IK = CHAIN + 6 * CHAIN_COLUMNS
# state slots
S_INTEGRAL, S_PID_QDES, S_HAS_PID_QDES, S_TAU_G, S_TAU, S_QDES, S_HAS_QDES, S_HOLDING = \
    0, 6, 12, 13, 19, 25, 31, 32
N_STATE = 33
# flag bits of the result
IK_OK, IK_FIRST_FAILED, IK_CLAMPED = 1, 2, 4
BAD_Q, BAD_QDES, BAD_TAU_G, BAD_DT, RESTARTED = 8, 16, 32, 64, 128


def pack(robot, ik, pid_params) -> np.ndarray:
    """The buffer of a RobotModel, its IK (ArmIK or DLSIK) and the PID params in force (R not
    yet written: see `rotation_slot`)."""
    own, own_work = ik.packed, (ik.work.buffer if ik.closed_form else ik.out)
    r_at = IK + own.shape[0]
    buffer = np.zeros(r_at + 9 + WORLD_SIZE * 6 + own_work.shape[0])
    buffer[KIND], buffer[N_IK] = (CLOSED_FORM if ik.closed_form else DLS), own.shape[0]
    buffer[ROWS:GRAVITY] = pid_params.rows.ravel()
    buffer[GRAVITY:CHAIN], buffer[CHAIN:IK], buffer[IK:r_at] = robot.gravity_vector, robot.chain.ravel(), own
    buffer[r_at + 9 + WORLD_SIZE * 6:] = own_work  # the closed form's workspace holds its layout
    return buffer


def rotation_slot(buffer: np.ndarray) -> slice:
    """Where R goes in the buffer."""
    r_at = IK + int(buffer[N_IK])
    return slice(r_at, r_at + 9)


@kernel
def _split(buffer):
    """(loop, R, work) views of a buffer."""
    r_at = IK + int(buffer[N_IK])
    return buffer[:r_at], buffer[r_at:r_at + 9].reshape((3, 3)), buffer[r_at + 9:]


@kernel
def _ik(loop, work, p, R, seed):
    """(ok, nearest point available) of one IK call; q and the nearest point in `_ik_results`."""
    own, buf = loop[IK:], work[WORLD_SIZE * 6:]
    if loop[KIND] == CLOSED_FORM:
        status = ik_kernel.solve(own, p, R, seed, False, buf)
        return status == ik_kernel.OK, status == ik_kernel.UNREACHABLE
    status = ik_dls.iterate(own, p, R, seed, buf)
    return status == ik_dls.OK, status == ik_dls.FAILED


@kernel
def _ik_results(loop, work):
    """(q, nearest point) views of the last `_ik` call."""
    buf = work[WORLD_SIZE * 6:]
    if loop[KIND] == CLOSED_FORM:
        q, info, _reps, _cands = ik_kernel.views(buf)
        return q, info[ik_kernel.I_NEAR:ik_kernel.I_NEAR + 3]
    return buf[ik_dls.OUT_Q:ik_dls.OUT_Q + 6], buf[ik_dls.OUT_NEAR:ik_dls.OUT_NEAR + 3]


@kernel
def hold_torque(buffer, state, q, qd, q_des, dt):
    """`joint_torque` to q_des with qd_des = 0 (the hold of `inner_loop.InnerLoop.hold`)."""
    loop, _R, work = _split(buffer)
    return joint_torque(loop, work, state, q, qd, q_des, np.zeros(6), dt)


@kernel
def joint_torque(loop, work, state, q, qd, q_des, qd_des, dt):
    """Joint PID with gravity feed-forward G(q) (`pid.law`), with `pid.step`'s replacement of
    bad inputs (bad q/qd: the last torque; bad q_des/qd_des: the last good target, qd_des = 0;
    bad G: the last good G; bad dt: integral frozen) and a PID restart at the clamped G(q) when
    its torque is non-finite (or, held from a corrupted state, beyond the limits).
    Returns (flags, mask, tau, integral, PID q_des, tau_g)."""
    rows = loop[ROWS:GRAVITY].reshape((6, 5))
    zeros = np.zeros(6)
    q_good = good6(q, True)
    G = np.zeros(6)
    if q_good:
        chain, world = loop[CHAIN:IK].reshape((6, CHAIN_COLUMNS)), work[:WORLD_SIZE * 6]
        world_model(chain, q, world)
        gravity_world(chain, world, loop[GRAVITY:CHAIN], G)
    integral, tau_g = state[S_INTEGRAL:S_INTEGRAL + 6], state[S_TAU_G:S_TAU_G + 6]
    held_qdes = state[S_PID_QDES:S_PID_QDES + 6] if state[S_HAS_PID_QDES] != 0.0 else q
    flags, mask = 0, 0
    if not (q_good and good6(qd, True)):  # hold the last torque, the state unchanged
        flags = BAD_Q
        tau = state[S_TAU:S_TAU + 6].copy()
        new_int, new_qdes, new_tau_g = integral.copy(), state[S_PID_QDES:S_PID_QDES + 6].copy(), tau_g.copy()
    else:
        if not (good6(q_des, True) and good6(qd_des, True)):
            flags |= BAD_QDES
            q_des, qd_des = held_qdes, zeros
        if good6(G, True):
            tau_g = G
        else:
            flags |= BAD_TAU_G
        if not (math.isfinite(dt) and dt > 0.0):
            flags |= BAD_DT
            dt = 0.0
        mask, t, i, qs, tg = law(q, qd, q_des, qd_des, tau_g, integral, rows, dt, False)
        tau, new_int, new_qdes, new_tau_g = np.array(t), np.array(i), np.array(qs), np.array(tg)
    fine = True
    for j in range(6):
        fine = fine and math.isfinite(tau[j]) and (flags == 0 or abs(tau[j]) <= rows[j, 4])
    if not fine:
        flags |= RESTARTED
        mask = 0
        for j in range(6):
            lim = rows[j, 4]
            tau[j] = min(max(G[j], -lim), lim) if math.isfinite(G[j]) else 0.0
        new_int, new_qdes, new_tau_g = zeros.copy(), np.full(6, math.nan), zeros.copy()
    return flags, mask, _t6(tau), _t6(new_int), _t6(new_qdes), _t6(new_tau_g)


@kernel
def _t6(x):
    return (x[0], x[1], x[2], x[3], x[4], x[5])


@kernel
def step(buffer, state, qq, p_cmd, dt):
    """One inner-loop step (the `inner_loop` module docstring, items 2-4) for the commanded
    position p_cmd (replaced in place by the nearest reachable point when the IK clamps it)
    in the buffer's R. Returns (flags, mask, tau, q_des, integral, PID q_des, tau_g, the next
    state vector)."""
    loop, R, work = _split(buffer)
    q, qd = qq[0], qq[1]
    has_prev = state[S_HAS_QDES] != 0.0
    prev = state[S_QDES:S_QDES + 6]
    seed = prev if has_prev else q
    flags = 0
    ok, has_nearest = _ik(loop, work, p_cmd, R, seed)
    if not ok:
        flags |= IK_FIRST_FAILED
        if has_nearest:
            _q, nearest = _ik_results(loop, work)
            p_cmd[0], p_cmd[1], p_cmd[2] = nearest[0], nearest[1], nearest[2]
            ok, _ = _ik(loop, work, p_cmd, R, seed)
            flags |= IK_CLAMPED
    if ok:
        flags |= IK_OK
        q_des = _ik_results(loop, work)[0].copy()
    else:
        q_des = prev.copy() if has_prev else q.copy()
    qd_des = np.zeros(6)
    if has_prev and state[S_HOLDING] == 0.0 and math.isfinite(dt) and dt > 0.0:
        for j in range(6):
            qd_des[j] = (q_des[j] - prev[j]) / dt
    pid_flags, mask, tau, integral, pid_qdes, tau_g = joint_torque(loop, work, state, q, qd, q_des, qd_des, dt)
    flags |= pid_flags
    new = state.copy()  # the next step's state vector (the PID's unchanged on BAD_Q)
    if flags & RESTARTED or not flags & BAD_Q:
        for j in range(6):
            new[S_INTEGRAL + j], new[S_PID_QDES + j] = integral[j], pid_qdes[j]
            new[S_TAU_G + j], new[S_TAU + j] = tau_g[j], tau[j]
        new[S_HAS_PID_QDES] = 0.0 if flags & RESTARTED else 1.0
    for j in range(6):
        new[S_QDES + j] = q_des[j]
    new[S_HAS_QDES], new[S_HOLDING] = 1.0, 0.0
    return flags, mask, tau, _t6(q_des), integral, pid_qdes, tau_g, new
