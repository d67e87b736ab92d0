"""Damped-least-squares IK on Pinocchio's Jacobians, for any 6-joint arm (DESIGN §6).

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
re-solves there, as for the closed form's workspace shell). Hand-written rather than
Pinocchio's example loop because we need the seed, the clipping and the stopping rule above.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np
import pinocchio as pin

from .ik import IKParams, IKResult

LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_CONVERGED = 1e-13  # m or rad: iterating further only meets rounding
_MAX_DAMPING = 1e4  # lambda^2 (m^2) beyond which a rejected step ends the search


class DLSIK:
    """DLS IK and FK of the tool frame of one `robot_model.RobotModel`."""

    closed_form = False

    def __init__(self, robot, params: IKParams = IKParams()) -> None:
        self.robot = robot
        self.params = params
        self._model, self._data, self._fid = robot.model, robot.model.createData(), robot.tool_frame_id
        self._lo, self._hi = robot.lower.copy(), robot.upper.copy()
        self._eye = np.eye(6) * params.dls_damping ** 2

    def fk(self, q: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """Tool position (3,) and rotation (3, 3) in the base frame."""
        pin.framesForwardKinematics(self._model, self._data, np.asarray(q, dtype=float))
        placement = self._data.oMf[self._fid]
        return placement.translation.copy(), placement.rotation.copy()

    def _error(self, q: np.ndarray, p: np.ndarray, R: np.ndarray) -> Tuple[np.ndarray, float]:
        """e and max(|e_p|, |e_R|) at q; leaves the joint Jacobians of q in the data, so the
        next step's Jacobian costs no second forward kinematics (getFrameJacobian)."""
        pin.computeJointJacobians(self._model, self._data, q)
        placement = pin.updateFramePlacement(self._model, self._data, self._fid)
        e = np.concatenate((p - placement.translation, pin.log3(R @ placement.rotation.T)))
        return e, max(math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
                      math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]))

    def solve(self, p, R, q_current) -> IKResult:
        """The pose (p, R) from the seed q_current; q_current back with ok False on bad input."""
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
        return self._iterate(p, R, qc)

    def _iterate(self, p: np.ndarray, R: np.ndarray, qc: np.ndarray) -> IKResult:
        model, data, fid = self._model, self._data, self._fid
        q = np.clip(qc, self._lo, self._hi)
        e, res = self._error(q, p, R)
        damping = self.params.dls_damping ** 2
        eye = np.eye(6)
        J = pin.getFrameJacobian(model, data, fid, LOCAL_WORLD_ALIGNED)  # of q, from _error
        for _ in range(self.params.dls_max_iterations):
            if res <= _CONVERGED:
                break
            q_new = np.clip(q + J.T @ np.linalg.solve(J @ J.T + damping * eye, e), self._lo, self._hi)
            e_new, res_new = self._error(q_new, p, R)
            if e_new @ e_new < e @ e:  # accepted: relax the damping back toward lambda
                q, e, res = q_new, e_new, res_new
                J = pin.getFrameJacobian(model, data, fid, LOCAL_WORLD_ALIGNED)
                damping = max(0.25 * damping, self.params.dls_damping ** 2)
            else:  # rejected (a joint limit or the least-squares pose): damp harder
                damping *= 16.0
                if damping > _MAX_DAMPING:
                    break
        if res <= self.params.residual_tol:
            return IKResult(tuple(q.tolist()), True, res, "")
        nearest = tuple((p - e[:3]).tolist())  # the position the least-squares pose reaches
        return IKResult(tuple(qc.tolist()), False, res,
                        f"damped least squares: residual {res:.3g} > {self.params.residual_tol:.3g} "
                        f"(unreachable or singular target)", nearest)
