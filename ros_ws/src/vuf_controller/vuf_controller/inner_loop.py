"""The inner loop of DESIGN §6: reference + impedance offset → IK → joint PID → torques.

`step(state, inputs, params, dt)` is what the ik_pid node and the core backend both run:

1. commanded tool pose = x_r(t) + Δx along +x (Eq. 1), x_r from `reference.reference_pose`;
2. closed-form IK, seeded with the last target (continuity), nearest solution;
   an unreachable target is replaced by the nearest reachable point (reported);
   no solution at all holds the last target;
3. qd_des = finite difference of the IK target over dt (velocity feed-forward);
4. joint PID with gravity feed-forward G(q) from the model (Pinocchio).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple

import numpy as np

from vuf_arm_sim.dynamics import ArmDynamics
from vuf_arm_sim.model import DEFAULT_ARM

from . import pid
from .ik import ArmIK, IKParams
from .reference import ReferenceParams, reference_pose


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


class InnerLoop:
    """Holds the model-dependent solvers (IK, Pinocchio data); the state lives outside."""

    def __init__(self, dynamics: Optional[ArmDynamics] = None) -> None:
        self.dynamics = dynamics or ArmDynamics(DEFAULT_ARM)
        self._ik_params: Optional[IKParams] = None
        self._ik: Optional[ArmIK] = None

    def _solver(self, params: IKParams) -> ArmIK:
        if params is not self._ik_params:
            self._ik, self._ik_params = ArmIK(self.dynamics.arm, params), params
        return self._ik

    def step(self, state: InnerLoopState, inputs: InnerLoopInputs, params: InnerLoopParams,
             dt: float) -> Tuple[InnerLoopState, InnerLoopOutput]:
        q = [float(v) for v in inputs.q]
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
        if state.q_des is None or not math.isfinite(dt) or dt <= 0.0:
            qd_des = (0.0,) * len(q_des)
        else:
            qd_des = tuple((a - b) / dt for a, b in zip(q_des, state.q_des))
        tau_g = self.dynamics.gravity(np.asarray(q)) if all(math.isfinite(v) for v in q) else None
        pid_state, out = pid.step(state.pid, pid.PIDInputs(q, inputs.qd, q_des, qd_des,
                                                           tau_g if tau_g is not None else [math.nan] * 6),
                                  params.pid, dt)
        new = InnerLoopState(pid_state, q_des, failures, clamped)
        return new, InnerLoopOutput(tuple(out.tau), p_ref, R, p_cmd, q_des, result.ok, reason,
                                    tuple(out.saturated), out.fault)
