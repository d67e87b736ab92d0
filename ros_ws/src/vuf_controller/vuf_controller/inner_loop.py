"""The inner loop of DESIGN §6: reference + impedance offset → IK → joint PID → torques.

`step(state, inputs, params, dt)` is what the ik_pid node and the core backend both run:

1. commanded tool pose = x_r(t) + Δx along +x (Eq. 1), x_r from `reference.reference_pose`;
2. IK seeded with the last target (continuity): closed form for the spherical-wrist arm,
   damped least squares otherwise (`robot_model.make_ik`); an unreachable target is replaced
   by the nearest reachable point (reported); no solution at all holds the last target;
3. qd_des = finite difference of the IK target over dt (velocity feed-forward);
4. joint PID with gravity feed-forward G(q), torques limited to min(pid.effort_limit, the
   URDF's effort limits).

The arm is a `robot_model.RobotModel` built from a URDF string (`InnerLoop.from_urdf`): the
ik_pid node and the core backend build it the same way from the same text.

`hold` is what ik_pid runs on stale input (DESIGN §9): the joints held at the last IK target
with damping (PID to that target with qd_des = 0); the next `step` after a hold starts with
qd_des = 0, so resuming does not kick. Nothing non-finite leaves either: a non-finite PID
result (a corrupted state) restarts the PID and commands the clamped gravity torque.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence, Tuple

import numpy as np

from . import pid
from .pid import N_JOINTS
from .ik import IKParams
from .reference import ReferenceParams, reference_pose
from .robot_model import TOOL_FRAME, RobotModel, make_ik


@dataclass(frozen=True)
class InnerLoopParams:
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    pid: pid.PIDParams = field(default_factory=pid.PIDParams)
    ik: IKParams = field(default_factory=IKParams)


@dataclass(frozen=True)
class InnerLoopState:
    pid: pid.PIDState = field(default_factory=pid.PIDState)
    q_des: Optional[Tuple[float, ...]] = None  # last IK target
    ik_failures: int = 0
    ik_clamped: int = 0
    q_hold: Optional[Tuple[float, ...]] = None  # target held on stale input (None: not holding)


@dataclass(frozen=True)
class InnerLoopInputs:
    t: float  # s, sim time of the joint state
    q: Sequence[float]
    qd: Sequence[float]
    delta_x: float  # m, impedance offset along +x


@dataclass(frozen=True)
class InnerLoopOutput:
    tau: Tuple[float, ...]
    p_ref: np.ndarray  # nominal reference position x_r(t)
    R_ref: np.ndarray
    p_cmd: np.ndarray  # commanded (reference + offset, possibly clamped to the workspace)
    q_des: Tuple[float, ...]
    ik_ok: bool
    ik_reason: str
    saturated: Tuple[bool, ...]
    fault: str
    hold: str = ""  # why the joints are held ("" = tracking)


class InnerLoop:
    """Holds the model-dependent solvers (IK, Pinocchio data); the state lives outside."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._ik_params: Optional[IKParams] = None
        self._ik = None
        self._pid_given: Optional[pid.PIDParams] = None
        self._pid_used: Optional[pid.PIDParams] = None

    @classmethod
    def from_urdf(cls, urdf_text: str, tool_frame: str = TOOL_FRAME) -> "InnerLoop":
        return cls(RobotModel(urdf_text, tool_frame))

    def _solver(self, params: IKParams):
        if params is not self._ik_params:
            self._ik, self._ik_params = make_ik(self.robot, params), params
        return self._ik

    def _pid_params(self, params: pid.PIDParams) -> pid.PIDParams:
        """`params` with torque and integral limits no larger than the URDF's effort limits."""
        if params is not self._pid_given:
            urdf = self.robot.effort_limits.tolist()
            effort = tuple(min(a, b) for a, b in zip(params.effort_limit, urdf))
            integral = tuple(min(a, b) for a, b in zip(params.integral_limit, effort))
            used = params if effort == tuple(params.effort_limit) and integral == tuple(params.integral_limit) \
                else replace(params, effort_limit=effort, integral_limit=integral)
            self._pid_given, self._pid_used = params, used
        return self._pid_used

    def step(self, state: InnerLoopState, inputs: InnerLoopInputs, params: InnerLoopParams,
             dt: float) -> Tuple[InnerLoopState, InnerLoopOutput]:
        q = [float(v) for v in inputs.q]
        if len(q) != N_JOINTS or not math.isfinite(inputs.t):
            return self.hold(state, inputs, params, dt, f"malformed input (t = {inputs.t!r}, {len(q)} joints)")
        p_ref, R, _v = reference_pose(inputs.t, params.reference)
        delta_x = inputs.delta_x if math.isfinite(inputs.delta_x) else 0.0
        p_cmd = p_ref.copy()
        p_cmd[0] += delta_x
        seed = state.q_des if state.q_des is not None else q
        ik = self._solver(params.ik)
        result = ik.solve(p_cmd, R, seed)
        failures, clamped, reason = state.ik_failures, state.ik_clamped, result.reason
        if not result.ok and result.nearest is not None:
            p_cmd = np.array(result.nearest, dtype=float)
            result = ik.solve(p_cmd, R, seed)
            clamped += 1
            reason = f"target clamped to the nearest reachable point: {reason}"
        if result.ok:
            q_des = tuple(result.q)
        else:
            failures += 1
            q_des = state.q_des if state.q_des is not None else tuple(q)
        if state.q_des is None or state.q_hold is not None or not math.isfinite(dt) or dt <= 0.0:
            qd_des = (0.0,) * len(q_des)
        else:
            qd_des = tuple((a - b) / dt for a, b in zip(q_des, state.q_des))
        pid_state, tau, saturated, fault = self._pid(state.pid, q, inputs.qd, q_des, qd_des, params, dt)
        new = InnerLoopState(pid_state, q_des, failures, clamped)
        return new, InnerLoopOutput(tau, p_ref, R, p_cmd, q_des, result.ok, reason, saturated, fault)

    def hold(self, state: InnerLoopState, inputs: InnerLoopInputs, params: InnerLoopParams, dt: float,
             why: str) -> Tuple[InnerLoopState, InnerLoopOutput]:
        """Hold the joints with damping: PID to the held target (the last IK target, else q) with
        qd_des = 0; inputs.delta_x is not used. `why` is reported in the output."""
        q = [float(v) for v in inputs.q]
        p_ref, R, _v = reference_pose(inputs.t, params.reference) if math.isfinite(inputs.t) else \
            reference_pose(0.0, params.reference)
        target = state.q_hold or state.q_des or (tuple(q) if len(q) == N_JOINTS else (0.0,) * N_JOINTS)
        pid_state, tau, saturated, fault = self._pid(state.pid, q, inputs.qd, target, (0.0,) * len(target),
                                                     params, dt)
        new = InnerLoopState(pid_state, state.q_des, state.ik_failures, state.ik_clamped, tuple(target))
        return new, InnerLoopOutput(tau, p_ref, R, p_ref.copy(), tuple(target), False, "", saturated, fault,
                                    why or "holding")

    def _pid(self, pid_state: pid.PIDState, q, qd, q_des, qd_des, params: InnerLoopParams, dt: float):
        """Joint PID with gravity feed-forward; a non-finite (or, held from a corrupted state,
        out-of-limit) torque restarts the PID at the clamped G(q)."""
        pid_params = self._pid_params(params.pid)
        tau_g = self.robot.gravity(np.asarray(q)) if len(q) == N_JOINTS and all(math.isfinite(v) for v in q) \
            else None
        new, out = pid.step(pid_state, pid.PIDInputs(q, qd, q_des, qd_des,
                                                     tau_g if tau_g is not None else [math.nan] * 6),
                            pid_params, dt)
        tau = tuple(out.tau)
        limits = pid_params.effort_limit
        # The PID clamps what it computes; a torque it holds (out.fault) comes from the state.
        if math.isfinite(sum(tau)) and (not out.fault or all(abs(v) <= lim for v, lim in zip(tau, limits))):
            return new, tau, tuple(out.saturated), out.fault
        g = tau_g.tolist() if tau_g is not None else [0.0] * len(limits)
        tau = tuple(min(max(v, -lim), lim) if math.isfinite(v) else 0.0 for v, lim in zip(g, limits))
        return pid.PIDState(tau=tau), tau, (False,) * N_JOINTS, "bad PID torque: PID restarted at G(q)"
