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

Items 2-4 are one compiled call (`inner_kernel.step`); this module converts the state to and
from its arrays and says in words what the kernel's flags report.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Optional, Sequence, Tuple

import numpy as np

from . import inner_kernel as K
from . import pid
from .pid import N_JOINTS, SATURATION
from .ik import IKParams
from .reference import ReferenceParams, reference_pose
from .robot_model import TOOL_FRAME, RobotModel, make_ik

_ND, _F64 = np.ndarray, np.dtype(np.float64)
_ZEROS = (0.0,) * N_JOINTS
_NONE = np.zeros(0)  # stands for a malformed vector: the kernels see a wrong length

_PID_FLAGS = K.BAD_Q | K.BAD_QDES | K.BAD_TAU_G | K.BAD_DT | K.RESTARTED
_FAULTS = ((K.BAD_QDES, "non-finite or malformed q_des/qd_des: holding the last good target"),
           (K.BAD_TAU_G, "non-finite or malformed tau_g: holding the last good gravity torque"))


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


_new = object.__new__
_STATE_FIELDS = tuple(f.name for f in fields(InnerLoopState))
_OUTPUT_FIELDS = tuple(f.name for f in fields(InnerLoopOutput))


def _frozen(cls, names, values):
    """cls(*values) for a frozen dataclass without its __init__ (one object.__setattr__ per
    field, ~2 µs for InnerLoopOutput on the 2-core VM: a large part of the compiled step)."""
    obj = _new(cls)
    obj.__dict__.update(zip(names, values))
    return obj


def _joints(x) -> np.ndarray:
    """q as a 1-D float64 array; a TypeError or ValueError when it holds no numbers."""
    if type(x) is _ND and x.dtype is _F64 and x.ndim == 1:
        return x
    v = np.array(x, dtype=float)
    return v if v.ndim == 1 else np.array([float(e) for e in x])  # the error of the bad entry


def _vector(x) -> np.ndarray:
    """x as a 1-D float64 array; an empty one when it is no vector of numbers."""
    if type(x) is _ND and x.dtype is _F64 and x.ndim == 1:
        return x
    try:
        v = np.array(x, dtype=float)
    except (TypeError, ValueError):
        return _NONE
    return v if v.ndim == 1 else _NONE


def _state_array(state: InnerLoopState, holding: bool) -> np.ndarray:
    """The kernels' `state` vector (inner_kernel.S_* slots): the one `step` left on the state it
    returned (a plain attribute, not a field: `dataclasses.replace` and == ignore it), else
    built from the fields (~3 µs on the 2-core VM)."""
    cached = state.__dict__.get("_vector")
    if cached is not None and cached[1] is state.pid:
        return cached[0]
    p = state.pid
    values = (*p.integral, *(p.q_des if p.q_des is not None else _ZEROS), p.q_des is not None,
              *p.tau_g, *p.tau, *(state.q_des if state.q_des is not None else _ZEROS),
              state.q_des is not None, holding)
    array = np.array(values, dtype=float)
    if array.shape != (K.N_STATE,):
        raise ValueError(f"malformed InnerLoopState (every vector has {N_JOINTS} values): {state!r}")
    return array


def _stepped_state(state: InnerLoopState, pid_state: pid.PIDState, q_des, ok: bool, flags: int,
                   vector: np.ndarray) -> InnerLoopState:
    new = _frozen(InnerLoopState, _STATE_FIELDS, (pid_state, q_des, state.ik_failures + (not ok),
                                                  state.ik_clamped + bool(flags & K.IK_CLAMPED), None))
    new.__dict__["_vector"] = (vector, pid_state)  # the next step's kernel state, built once
    return new


def load_kernels() -> None:
    """Load (or, on the first run after install, compile) the inner loop's kernels in this
    process, on the Table 2 arm: numba's first call costs ~1 s even from its cache, and the
    kernels' types do not depend on the arm. A node calls it before it advertises its topics,
    so that a peer in lockstep never waits on it (the URDF may come only later)."""
    from vuf_description import urdf_text
    InnerLoop.from_urdf(urdf_text("kong_huang"))


class InnerLoop:
    """Holds the model-dependent solvers and their packed arrays; the state lives outside."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._ik_params: Optional[IKParams] = None
        self._ik = None
        self._pid_given: Optional[pid.PIDParams] = None
        self._pid_used: Optional[pid.PIDParams] = None
        self._packed_for = (None, None)
        self._buffer = None  # inner_kernel's, for the params in _packed_for
        self._rotation = None  # the R last written into it
        self.warm_up()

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

    def _arrays(self, params: InnerLoopParams, R: np.ndarray) -> np.ndarray:
        """inner_kernel's buffer for these IK and PID params (packed when they change) with R
        in it. R is copied when it is another array than last time or a writable one: the
        reference's constant rotation is read-only and written once."""
        if self._packed_for[0] is not params.ik or self._packed_for[1] is not params.pid:
            ik = self._solver(params.ik)
            self._buffer = K.pack(self.robot, ik, self._pid_params(params.pid))
            self._packed_for, self._rotation = (params.ik, params.pid), None
        if R is not self._rotation:
            self._buffer[K.rotation_slot(self._buffer)] = np.asarray(R, dtype=float).ravel()
            self._rotation = None if R.flags.writeable else R  # a writable R may change in place
        return self._buffer

    def warm_up(self) -> None:
        """Run `step` (IK ok, IK clamped) and `hold` once on throw-away states, so that numba
        loads their kernels from its cache now (~1.5 s on the 2-core VM in a fresh process;
        it compiles them on the first run after install) and not in the first control period
        of a node in lockstep."""
        params, zeros = InnerLoopParams(), (0.0,) * N_JOINTS
        state, _ = self.step(InnerLoopState(), InnerLoopInputs(0.0, zeros, zeros, 0.0), params, 0.002)
        state, _ = self.step(state, InnerLoopInputs(0.002, zeros, zeros, 10.0), params, 0.002)
        self.hold(state, InnerLoopInputs(0.004, zeros, zeros, 0.0), params, 0.002, "warm-up")

    def step(self, state: InnerLoopState, inputs: InnerLoopInputs, params: InnerLoopParams,
             dt: float) -> Tuple[InnerLoopState, InnerLoopOutput]:
        t = inputs.t
        try:  # the usual input: q and qd six numbers each, in one array
            qq = np.array((inputs.q, inputs.qd), dtype=float)
        except (TypeError, ValueError):
            qq = None
        if qq is None or qq.shape != (2, N_JOINTS):
            q = _joints(inputs.q)
            if len(q) != N_JOINTS:
                return self.hold(state, inputs, params, dt, f"malformed input (t = {inputs.t!r}, {len(q)} joints)")
            qd = _vector(inputs.qd)
            qq = np.array((q, qd if len(qd) == N_JOINTS else np.full(N_JOINTS, math.nan)))  # malformed: bad
        q = qq[0]
        if not math.isfinite(t):
            return self.hold(state, inputs, params, dt, f"malformed input (t = {inputs.t!r}, {len(q)} joints)")
        p_ref, R, _v = reference_pose(t, params.reference)
        delta_x = inputs.delta_x if math.isfinite(inputs.delta_x) else 0.0
        p_cmd = p_ref.copy()
        p_cmd[0] += delta_x
        flags, mask, tau, q_des, integral, pid_q_des, tau_g, vector = K.step(
            self._arrays(params, R), _state_array(state, state.q_hold is not None), qq, p_cmd, float(dt))
        reason = ""
        if flags & K.IK_FIRST_FAILED:  # the words for it: the same IK call again, on its own
            p_first = p_ref.copy()
            p_first[0] += delta_x
            reason = self._ik.solve(p_first, R, state.q_des if state.q_des is not None else q).reason
            if flags & K.IK_CLAMPED:
                reason = f"target clamped to the nearest reachable point: {reason}"
        ok = bool(flags & K.IK_OK)
        if flags & _PID_FLAGS:
            pid_state, fault = self._pid_result(state, flags, tau, integral, pid_q_des, tau_g, dt)
        else:  # the usual step
            pid_state, fault = pid.PIDState(integral, pid_q_des, tau_g, tau), ""
        new = _stepped_state(state, pid_state, q_des, ok, flags, vector)
        return new, _frozen(InnerLoopOutput, _OUTPUT_FIELDS,
                            (tau, p_ref, R, p_cmd, q_des, ok, reason, SATURATION[mask], fault, ""))

    def prepared(self, params: InnerLoopParams, R: np.ndarray) -> np.ndarray:
        """inner_kernel's buffer for these params and reference rotation (read-only to the caller)."""
        return self._arrays(params, R)

    @staticmethod
    def state_vector(state: InnerLoopState) -> np.ndarray:
        """inner_kernel's state vector of `state` (read-only to the caller)."""
        return _state_array(state, state.q_hold is not None)

    @staticmethod
    def adopt(state: InnerLoopState, vector: np.ndarray) -> InnerLoopState:
        """The state after steps made outside `step` (the core backend's compiled steps,
        vuf_bringup.core_kernel) from `state`, each with its IK solved at once and no PID flag,
        the last leaving the kernel's state `vector`: what `step` returns after them."""
        v = vector.tolist()
        pid_state = pid.PIDState(tuple(v[K.S_INTEGRAL:K.S_INTEGRAL + N_JOINTS]),
                                 tuple(v[K.S_PID_QDES:K.S_PID_QDES + N_JOINTS]),
                                 tuple(v[K.S_TAU_G:K.S_TAU_G + N_JOINTS]), tuple(v[K.S_TAU:K.S_TAU + N_JOINTS]))
        return _stepped_state(state, pid_state, tuple(v[K.S_QDES:K.S_QDES + N_JOINTS]), True, K.IK_OK, vector)

    def hold(self, state: InnerLoopState, inputs: InnerLoopInputs, params: InnerLoopParams, dt: float,
             why: str) -> Tuple[InnerLoopState, InnerLoopOutput]:
        """Hold the joints with damping: PID to the held target (the last IK target, else q) with
        qd_des = 0; inputs.delta_x is not used. `why` is reported in the output."""
        q = _joints(inputs.q)
        p_ref, R, _v = reference_pose(inputs.t, params.reference) if math.isfinite(inputs.t) else \
            reference_pose(0.0, params.reference)
        target = state.q_hold or state.q_des or (tuple(q.tolist()) if len(q) == N_JOINTS else _ZEROS)
        flags, mask, tau, integral, pid_q_des, tau_g = K.hold_torque(
            self._arrays(params, R), _state_array(state, state.q_hold is not None), q, _vector(inputs.qd),
            _vector(target), float(dt))
        pid_state, fault = self._pid_result(state, flags, tau, integral, pid_q_des, tau_g, dt)
        new = InnerLoopState(pid_state, state.q_des, state.ik_failures, state.ik_clamped, tuple(target))
        return new, InnerLoopOutput(tau, p_ref, R, p_ref.copy(), tuple(target), False, "", SATURATION[mask], fault,
                                    why or "holding")

    @staticmethod
    def _pid_result(state: InnerLoopState, flags: int, tau, integral, pid_q_des, tau_g, dt
                    ) -> Tuple[pid.PIDState, str]:
        """The new PIDState and the fault text of `inner_kernel.joint_torque`'s flags (the
        words of `pid.step`)."""
        if flags & K.RESTARTED:
            return pid.PIDState(tau=tau), "bad PID torque: PID restarted at G(q)"
        if flags & K.BAD_Q:
            return state.pid, "non-finite or malformed q/qd: holding the last torque"
        new = pid.PIDState(integral, pid_q_des, tau_g, tau)
        if not flags & (K.BAD_QDES | K.BAD_TAU_G | K.BAD_DT):
            return new, ""
        faults = [text for bit, text in _FAULTS if flags & bit]
        if flags & K.BAD_DT:
            faults.append(f"dt={dt!r} is not a positive number: integral frozen")
        return new, "; ".join(faults)
