"""Damped-least-squares IK on the compiled tool Jacobian, for any 6-joint arm (DESIGN §6).

For an arm without the spherical wrist of `ik.ArmIK` (e.g. the UR5e: its d5, d6 offsets keep
the wrist axes from meeting) the pose is solved iteratively from the seed (the last target, so
the solution stays on the seed's branch and near the current joints):

    e_k   = [p - p(q_k);  log3(R R(q_k)^T)]                 (position m, rotation rad, base axes)
    q_k+1 = clip(q_k + J^T (J J^T + lambda^2 I)^-1 e_k)     (J: tool Jacobian, LOCAL_WORLD_ALIGNED)

(Wampler 1986; Nakamura & Hanafusa 1986; the form of Buss, "Introduction to inverse kinematics
with Jacobian transpose, pseudoinverse and damped least squares methods", 2004, Eq. 11), with
q clipped to the joint limits. Away from singularities the damping (1e-3 m) changes the
contraction per iteration by lambda^2 / sigma_min^2 ~ 1e-5, so each 2 ms target, a few µm from
the last, converges to ~1e-15 in 2-3 iterations; near a singularity the damping bounds the step.
A step that does not decrease |e| (a joint limit clipped it, or the least-squares pose of an
unreachable target) is rejected and retried with lambda^2 x 16; an accepted one relaxes lambda^2
by 4 back toward its floor (Levenberg-Marquardt's rule). The iteration stops when the residual
max(|e_p|, |e_R|) is below 1e-13, lambda^2 passes 1e4 or after `dls_max_iterations`, and
reports ok when the residual is within `IKParams.residual_tol`. A target it cannot reach ends at
the least-squares pose; `IKResult.nearest` is then that pose's position (the inner loop
re-solves there, as for the closed form's workspace shell).

Compiled whole (`iterate`, numba): FK and Jacobian from `vuf_description.rbd`'s world-level
kernels (one pass per iterate), Pinocchio's log3, a 6x6 Cholesky solve. Hand-written rather than
Pinocchio's example loop because we need the seed, the clipping and the stopping rule above,
and rather than np.linalg because numba's needs SciPy's LAPACK and a 6x6 SPD solve is 20 lines
(no kernel of ours calls BLAS or LAPACK, so no run imports scipy.linalg: vuf_msgs_py.jit).
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

from vuf_description.rbd_kernels import CHAIN_COLUMNS, FRAME_COLUMNS, WORLD_SIZE, frame_world, world_model
from vuf_msgs_py.jit import kernel

from .ik import IKParams, IKResult, plain_arrays, solved
from .ik_kernel import finite

_CONVERGED = 1e-13  # m or rad: iterating further only meets rounding
_MAX_DAMPING = 1e4  # lambda^2 (m^2) beyond which a rejected step ends the search
_EPS = np.finfo(float).eps
_PREC = _EPS ** (1.0 / 3.0)  # Pinocchio's TaylorSeriesExpansion<double>::precision<2>()

# packed vector: limits, lambda^2, residual_tol, iterations, then the rbd chain and tool frame
LO, HI, DAMP, RTOL, ITER, CHAIN = 0, 6, 12, 13, 14, 15
FRAME = CHAIN + 6 * CHAIN_COLUMNS
N_PACKED = FRAME + FRAME_COLUMNS
# out vector: q (6), nearest position (3), residual
OUT_Q, OUT_NEAR, OUT_RES = 0, 6, 9
OK, FAILED, NON_FINITE = 0, 1, 2


@kernel
def _squared(v):
    """|v|^2, summed in order: written out, because numba's `v @ v` calls SciPy's BLAS (jit.py)."""
    total = 0.0
    for x in v:
        total += x * x
    return total


@kernel
def log3(M, out):
    """Pinocchio's log3 (spatial/log.hxx): the rotation vector of M (renormalised), with its
    Taylor form near 0 and the diagonal form near pi."""
    c0, c1 = M[:, 0] / math.sqrt(M[0, 0] ** 2 + M[1, 0] ** 2 + M[2, 0] ** 2), \
        M[:, 1] / math.sqrt(M[0, 1] ** 2 + M[1, 1] ** 2 + M[2, 1] ** 2)
    c2 = np.array([c0[1] * c1[2] - c0[2] * c1[1], c0[2] * c1[0] - c0[0] * c1[2], c0[0] * c1[1] - c0[1] * c1[0]])
    c0 = np.array([c1[1] * c2[2] - c1[2] * c2[1], c1[2] * c2[0] - c1[0] * c2[2], c1[0] * c2[1] - c1[1] * c2[0]])
    R = np.empty((3, 3))
    R[:, 0], R[:, 1], R[:, 2] = c0, c1, c2
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cos_value = (tr - 1.0) / 2.0
    if cos_value < -1.0 + _PREC:  # theta ~ pi: the axis from the largest diagonal entry
        v = np.array([2.0 * R[0, 0] - tr + 1.0, 2.0 * R[1, 1] - tr + 1.0, 2.0 * R[2, 2] - tr + 1.0])
        i0 = (0 if v[0] >= v[2] else 2) if v[0] >= v[1] else (1 if v[1] >= v[2] else 2)
        i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
        s = math.sqrt(v[i0] + _EPS + _EPS * _EPS) * (1.0 if R[i2, i1] >= R[i1, i2] else -1.0)
        axis = np.empty(3)
        axis[i0] = s / 2.0
        axis[i1] = 1.0 / (2.0 * s) * (R[i1, i0] + R[i0, i1])
        axis[i2] = 1.0 / (2.0 * s) * (R[i2, i0] + R[i0, i2])
        w = 1.0 / (2.0 * s) * (R[i2, i1] - R[i1, i2])
        norm = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
        theta = 2.0 * math.atan2(norm, w)
        for k in range(3):
            out[k] = theta * axis[k] / norm
        return
    expansion = math.sqrt(2.0 * (1.0 - cos_value) + _EPS * _EPS)
    theta = math.acos(cos_value) if tr <= 3.0 - _PREC else expansion
    a0, a1, a2 = 0.5 * (R[2, 1] - R[1, 2]), 0.5 * (R[0, 2] - R[2, 0]), 0.5 * (R[1, 0] - R[0, 1])
    n2 = a0 * a0 + a1 * a1 + a2 * a2
    t = theta / math.sin(theta) if theta >= _PREC else 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0
    out[0], out[1], out[2] = t * a0, t * a1, t * a2


@kernel
def pose_error(chain, frame, q, p, R, world, J, e):
    """e = [p - p(q); log3(R R(q)^T)] and J (6, 6) at q; returns max(|e_p|, |e_R|)."""
    Rf, pf = np.empty((3, 3)), np.empty(3)
    world_model(chain, q, world)
    frame_world(frame, world, 6, Rf, pf, J)
    M = np.empty((3, 3))
    for i in range(3):
        e[i] = p[i] - pf[i]
        for k in range(3):
            M[i, k] = R[i, 0] * Rf[k, 0] + R[i, 1] * Rf[k, 1] + R[i, 2] * Rf[k, 2]
    log3(M, e[3:])
    return max(math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
               math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]))


@kernel
def damped_step(J, e, damping, dq):
    """dq = J^T (J J^T + damping I)^-1 e by Cholesky (J J^T + damping I is SPD)."""
    A = np.empty((6, 6))
    for i in range(6):
        for k in range(i + 1):
            s = 0.0
            for j in range(6):
                s += J[i, j] * J[k, j]
            A[i, k] = s + (damping if i == k else 0.0)
    for i in range(6):  # A = L L^T in the lower triangle
        for k in range(i + 1):
            s = A[i, k]
            for j in range(k):
                s -= A[i, j] * A[k, j]
            A[i, k] = math.sqrt(s) if i == k else s / A[k, k]
    x = e.copy()
    for i in range(6):
        for j in range(i):
            x[i] -= A[i, j] * x[j]
        x[i] /= A[i, i]
    for i in range(5, -1, -1):
        for j in range(i + 1, 6):
            x[i] -= A[j, i] * x[j]
        x[i] /= A[i, i]
    for j in range(6):
        s = 0.0
        for i in range(6):
            s += J[i, j] * x[i]
        dq[j] = s


@kernel
def iterate(packed, p, R, qc, out):
    """The iteration of the module docstring from the seed qc; returns OK or FAILED with q,
    the reached position and the residual in out, NON_FINITE for a non-finite input."""
    if not finite(p, R, qc):
        return NON_FINITE
    chain = packed[CHAIN:FRAME].reshape((6, CHAIN_COLUMNS))
    frame = packed[FRAME:N_PACKED]
    lo, hi, floor = packed[LO:LO + 6], packed[HI:HI + 6], packed[DAMP]
    world = np.empty(WORLD_SIZE * 6)
    q, q_new, dq = np.empty(6), np.empty(6), np.empty(6)
    J, J_new, e, e_new = np.empty((6, 6)), np.empty((6, 6)), np.empty(6), np.empty(6)
    for j in range(6):
        q[j] = min(max(qc[j], lo[j]), hi[j])
    res = pose_error(chain, frame, q, p, R, world, J, e)
    damping = floor
    for _ in range(int(packed[ITER])):
        if res <= _CONVERGED:
            break
        damped_step(J, e, damping, dq)
        for j in range(6):
            q_new[j] = min(max(q[j] + dq[j], lo[j]), hi[j])
        res_new = pose_error(chain, frame, q_new, p, R, world, J_new, e_new)
        if _squared(e_new) < _squared(e):  # accepted: relax the damping back toward lambda
            q, q_new, e, e_new, J, J_new, res = q_new, q, e_new, e, J_new, J, res_new
            damping = max(0.25 * damping, floor)
        else:  # rejected (a joint limit or the least-squares pose): damp harder
            damping *= 16.0
            if damping > _MAX_DAMPING:
                break
    for j in range(6):
        out[OUT_Q + j] = q[j]
    for i in range(3):
        out[OUT_NEAR + i] = p[i] - e[i]  # the position the least-squares pose reaches
    out[OUT_RES] = res
    return OK if res <= packed[RTOL] else FAILED


class DLSIK:
    """DLS IK and FK of the tool frame of one `robot_model.RobotModel`."""

    closed_form = False

    def __init__(self, robot, params: IKParams = IKParams()) -> None:
        self.robot = robot
        self.params = params
        self._lo, self._hi = robot.lower.copy(), robot.upper.copy()
        packed = np.zeros(N_PACKED)
        packed[LO:LO + 6], packed[HI:HI + 6] = self._lo, self._hi
        packed[DAMP], packed[RTOL], packed[ITER] = params.dls_damping ** 2, params.residual_tol, \
            params.dls_max_iterations
        packed[CHAIN:FRAME], packed[FRAME:] = robot.chain.ravel(), robot.tool_frame_array
        self.packed, self.out = packed, np.zeros(OUT_RES + 1)

    def fk(self, q: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """Tool position (3,) and rotation (3, 3) in the base frame."""
        return self.robot.tool_pose(q)

    def solve(self, p, R, q_current) -> IKResult:
        """The pose (p, R) from the seed q_current; q_current back with ok False on bad input."""
        if not plain_arrays(p, R, q_current):
            checked = self._checked(p, R, q_current)
            if isinstance(checked, IKResult):
                return checked
            p, R, q_current = checked
        out = self.out
        status = iterate(self.packed, p, R, q_current, out)
        if status == OK:
            return solved(tuple(out[:6].tolist()), out.item(OUT_RES))
        if status == NON_FINITE:
            return self._checked(p, R, q_current)
        res = out.item(OUT_RES)
        return IKResult(tuple(q_current.tolist()), False, res,
                        f"damped least squares: residual {res:.3g} > {self.params.residual_tol:.3g} "
                        f"(unreachable or singular target)", tuple(out[OUT_NEAR:OUT_NEAR + 3].tolist()))

    def _checked(self, p, R, q_current):
        """(p, R, q_current) as float64 arrays, or the IKResult saying what is wrong."""
        try:
            qc = np.array(q_current, dtype=float).reshape(6)
        except (TypeError, ValueError):
            return IKResult((0.0,) * 6, False, math.inf, "non-finite or wrong-length current joints")
        if not np.all(np.isfinite(qc)):
            safe = np.clip(np.where(np.isfinite(qc), qc, 0.0), self._lo, self._hi)
            return IKResult(tuple(safe.tolist()), False, math.inf, "non-finite or wrong-length current joints")
        try:
            p = np.array(p, dtype=float).reshape(3)
            R = np.array(R, dtype=float).reshape(3, 3)
        except (TypeError, ValueError):
            return IKResult(tuple(qc.tolist()), False, math.inf, "target must be a 3-vector and a 3x3 rotation")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
            return IKResult(tuple(qc.tolist()), False, math.inf, "non-finite target")
        return p, R, qc
