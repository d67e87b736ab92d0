"""The plant: arm + contact + F/T sensor, stepped one control period at a time.

    M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) = τ + Jᵀ(q) f_ext        (DESIGN §4)

One `Plant.step` integrates one period dt with τ held (no state outside `PlantState`):

1. the rigid-body part with τ and the normal contact force (recomputed at every stage) by
   classic RK4 (default; `rk3` = Kutta's third order) in n substeps,
   n = max(substeps, ⌈|q̇|·dt / max_joint_step⌉), and n = contact_substeps in a period where
   the tool may touch or leave the surface (the penalty force has a kink there), n <=
   max_substeps. In pressed, slow operation n = 1; in a free fall the light wrist spins at
   up to ~300 rad/s and the extra substeps keep the energy error ~1e-7;
2. the dissipative part (joint friction F(q̇), tangential contact friction) as one linearly
   implicit Euler step over dt: (M + dt·D) Δq̇ = dt·(−F(q̇) + j_y f_t), D = ∂F/∂q̇ (plus the
   rank-one tangential damping, by Sherman–Morrison). Pinocchio's ABA with armature dt·D
   solves it, so the stiff smooth-Coulomb slope (up to ~10⁴ s⁻¹ on the wrist) never limits
   the step.

`euler` (semi-implicit Euler, friction linearly implicit inside the same ABA) is the cheap
alternative, about half the cost. Measured (tests and bench/bench_physics.py): in a 5 s
passive fall its energy drifts by 16-55 % even with adaptive substeps (explicit gyroscopic
terms of the fast wrist; rk4: 1e-7), and in a PD-pressed slide on k_e = 320 N/m its force
is 0.15 N off a converged reference where rk4's is 0.006 N. It is stable in pressed contact
up to k_e = 5e4 N/m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Tuple

import numpy as np
import pinocchio as pin
from vuf_description.arms import ARM_NAMES, DEFAULT_ARM, DEFAULT_ARM_NAME
from vuf_description.model import Arm
from vuf_msgs_py.params import validate_fields

from . import sensor as ft_sensor
from .dynamics import LOCAL_WORLD_ALIGNED, ArmDynamics
from .environment import EnvironmentParams, contact_scalars, normal_force, stiffness, surface_x
from .protective_stop import StopGuard, force_reason, speed_reason
from .sensor import SensorInputs, SensorParams, SensorState

INTEGRATORS: Tuple[str, ...] = ("rk4", "rk3", "euler")
_ZERO_GRAVITY = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PlantParams:
    arm: str = field(default=DEFAULT_ARM_NAME, metadata={
        "choices": ARM_NAMES, "unit": "", "read_only": True,
        "description": "the arm (vuf_description): kong_huang = Kong & Huang's Table 2 arm, ur5e = Universal "
                       "Robots UR5e from its published DH, masses and limits"})
    integrator: str = field(default="rk4", metadata={
        "choices": INTEGRATORS, "unit": "",
        "description": "rigid-body integrator: rk4 (default), rk3, or euler (semi-implicit, half the "
                       "cost; ~0.15 N force error in transients, not energy-accurate in fast free motion)"})
    substeps: int = field(default=1, metadata={
        "range": (1, 256), "unit": "", "description": "integrator substeps per control period (minimum)"})
    max_joint_step: float = field(default=0.02, metadata={
        "range": (1e-4, 1.0), "unit": "rad",
        "description": "largest joint-space motion |qd|*h per substep before more substeps are taken"})
    contact_substeps: int = field(default=8, metadata={
        "range": (1, 256), "unit": "",
        "description": "substeps of a period in which the tool is predicted to touch or leave the surface"})
    max_substeps: int = field(default=64, metadata={
        "range": (1, 1024), "unit": "", "description": "cap on adaptive substeps per control period"})
    friction: bool = field(default=True, metadata={
        "unit": "", "description": "joint friction F(qd) (viscous + smooth Coulomb, model.py) on"})
    gravity: bool = field(default=True, metadata={"unit": "", "description": "gravity on"})
    clamp_effort: bool = field(default=True, metadata={
        "unit": "", "description": "clip commanded torques to the joints' effort limits"})
    environment: EnvironmentParams = field(default_factory=EnvironmentParams, metadata={
        "ros": False, "description": "surface and contact law"})
    sensor: SensorParams = field(default_factory=SensorParams, metadata={
        "ros": False, "description": "F/T sensor model"})

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for name in ("substeps", "contact_substeps", "max_substeps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"PlantParams: {name} = {value!r} must be an integer")
        for name in ("friction", "gravity", "clamp_effort"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"PlantParams: {name} = {getattr(self, name)!r} must be a bool")
        validate_fields(self)
        if self.max_substeps < self.substeps:
            raise ValueError(f"PlantParams: max_substeps = {self.max_substeps} must be >= "
                             f"substeps = {self.substeps}")
        for name, kind in (("environment", EnvironmentParams), ("sensor", SensorParams)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"PlantParams: {name} must be a {kind.__name__}, got "
                                 f"{type(getattr(self, name)).__name__}")


@dataclass(frozen=True)
class PlantState:
    """Plant state at time t. The arrays belong to the state: never modify them in place."""

    t: float
    q: np.ndarray  # (6,) rad
    qd: np.ndarray  # (6,) rad/s
    sensor: Optional[SensorState] = None
    # (q, J, x, y): tool kinematics at q from the step that made this state; reused by the
    # next step when `q` is still the same object.
    kinematics: Optional[tuple] = field(default=None, repr=False, compare=False)


@dataclass
class PlantOutput:
    """What the plant shows at time t. Wrenches are in base axes, force first: the true one is
    the wrench the tool applies to the surface, the measured one the sensor's reading (sensor.py:
    plus the tool's weight support, bias, drift, noise, filter)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray  # (6,) torque applied over the step that ended at t (after clamping)
    wrench: np.ndarray  # (6,) measured by the F/T sensor
    wrench_true: np.ndarray  # (6,) true contact wrench
    f: float  # true normal force the tool applies, >= 0
    tool_position: np.ndarray  # (3,) m
    tool_rotation: np.ndarray  # (3, 3)
    tool_velocity: np.ndarray  # (6,) linear then angular, base axes
    x_e: float  # m, surface x under the tool
    in_contact: bool
    substeps: int  # integrator substeps the step used (0 for `observe`)
    tau_valid: bool  # False: the command was not finite and zero torque was applied
    stop_reason: str = ""  # a reflex of the StopGuard tripped in this step (protective_stop.py)
    braked: bool = False  # the protective stop's brake acted (from the start or from stop_reason on)


class Plant:
    """Steps the arm. Holds Pinocchio models with one `pin.Data` each: one Plant per thread."""

    def __init__(self, arm: Arm = DEFAULT_ARM) -> None:
        self.arm = arm
        self.dynamics = ArmDynamics(arm)
        urdf = self.dynamics.urdf_text
        weightless = replace(arm, gravity=_ZERO_GRAVITY)
        self._rigid = {True: self.dynamics, False: ArmDynamics(weightless, urdf)}
        # Models whose armature is rewritten every step, so ABA solves (M + armature) q̈ = r:
        # one weightless for the dissipation step, and one per gravity setting for `euler`.
        self._implicit = ArmDynamics(weightless, urdf)
        self._euler = {True: ArmDynamics(arm, urdf), False: ArmDynamics(weightless, urdf)}
        fr = arm.friction
        self._b = np.asarray(fr.viscous, dtype=float)
        self._fc = np.asarray(fr.coulomb, dtype=float)
        self._inv_vs = 1.0 / fr.v_smooth
        self._fc_vs = self._fc * self._inv_vs
        self._b_list, self._fc_list = self._b.tolist(), self._fc.tolist()
        self._fc_vs_list = self._fc_vs.tolist()
        self._effort = arm.effort_limits
        self._effort_list = self._effort.tolist()
        self._zeros = np.zeros(self.dynamics.nq)
        self._reach = arm.reach * math.sqrt(len(arm.joints))  # |ẋ| <= reach·|q̇|

    # -- public -------------------------------------------------------------------------------

    def initial_state(self, q0: np.ndarray, params: Optional[PlantParams] = None,
                      qd0: Optional[np.ndarray] = None, t0: float = 0.0) -> PlantState:
        """State at q0 (at rest unless qd0) at time t0; the sensor starts on the contact there."""
        params = PlantParams() if params is None else params
        q = self.dynamics._check("q0", q0).copy()
        qd = self._zeros.copy() if qd0 is None else self.dynamics._check("qd0", qd0).copy()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ValueError(f"initial state must be finite, got q0={q0}, qd0={qd0}")
        return PlantState(float(t0), q, qd, self._rest_sensor(q, qd, float(t0), params))

    def observe(self, state: PlantState, params: PlantParams) -> PlantOutput:
        """The output at `state` without stepping (no new sensor sample)."""
        sensor = state.sensor or self._rest_sensor(state.q, state.qd, state.t, params)
        wrench, f, x_e, inside, _, p, R, v = self._measure(state.q, state.qd, state.t,
                                                           params.environment)
        return PlantOutput(state.t, state.q, state.qd, self._zeros.copy(),
                           ft_sensor.read(sensor), wrench, f, p, R, v, x_e, inside, 0, True)

    def step(self, state: PlantState, tau: np.ndarray, params: PlantParams, dt: float,
             guard: Optional[StopGuard] = None) -> Tuple[PlantState, PlantOutput]:
        """Integrate from state.t to state.t + dt with `tau` (6,) held over the period.

        `guard` (protective_stop.py): braked, the command is ignored and the brake holds the arm;
        else the force and joint-speed reflexes are checked at the end of every substep, and a
        trip brakes the rest of the period (output.stop_reason says which tripped)."""
        if not 0.0 < dt < math.inf:
            raise ValueError(f"dt = {dt!r} must be a positive finite period (s)")
        braked = guard is not None and guard.braked
        tau, valid = self._applied_torque(tau, params.clamp_effort)
        first = self._kinematics(state)
        n = self._substeps(first, state.qd, state.t, dt, params)
        fine = min(params.contact_substeps, params.max_substeps)
        if guard is not None and not braked and n < fine \
                and self._may_trip(first, state.qd, state.t, dt, params.environment, guard.force_limit):
            n = fine  # find the crossing within dt/n
        new, out = self._integrate(state, tau, valid, params, dt, guard, n, first)
        if out.stop_reason and n < fine:  # tripped unforeseen (a joint spun up): find it within dt/n
            new, out = self._integrate(state, tau, valid, params, dt, guard, fine, first)
        return new, out

    def _integrate(self, state: PlantState, tau: np.ndarray, valid: bool, params: PlantParams, dt: float,
                   guard: Optional[StopGuard], n: int, first) -> Tuple[PlantState, PlantOutput]:
        """`step` with n substeps."""
        braked = guard is not None and guard.braked
        q, qd, t0 = state.q, state.qd, state.t
        env = params.environment
        h = dt / n
        tripped = ""
        for i in range(n):
            q, qd = self._substep(q, qd, t0 + i * h, h, first, params, tau, guard if braked else None)
            first = None
            if guard is not None and not braked and i < n - 1:
                first, tripped = self._reflex(q, qd, t0 + (i + 1) * h, env, guard)
                braked = bool(tripped)
        t = t0 + dt
        qd = self._dissipate(q, qd, t, dt, params, params.friction and params.integrator != "euler")
        wrench, f, x_e, inside, J, p, R, v = self._measure(q, qd, t, env)
        if guard is not None and not braked:  # tripped at the period's end: braked from the next
            tripped = force_reason(f, guard.force_limit) if f > guard.force_limit else \
                speed_reason(qd.tolist(), guard.speed_limits)
        if braked:  # what the drive applied at the end: gravity held, the joints damped
            tau = self.dynamics.gravity(q) - self.dynamics.mass_matrix(q).dot(qd) / guard.brake_time_constant
        sensor_state = state.sensor or self._rest_sensor(state.q, state.qd, state.t, params)
        sensor_state, measured = ft_sensor.step(
            sensor_state, SensorInputs(wrench, R, self._gravity(params)), params.sensor, dt)
        new = PlantState(t, q, qd, sensor_state, (q, J, float(p[0]), float(p[1])))
        return new, PlantOutput(t, q, qd, tau, measured, wrench, f, p, R, v, x_e, inside, n, valid,
                                tripped, braked)

    # -- internals ----------------------------------------------------------------------------

    def _gravity(self, params: PlantParams) -> np.ndarray:
        """g (3,) in base axes as the sensor's tool feels it: the arm's, zero with gravity off."""
        return np.asarray(self.arm.gravity if params.gravity else _ZERO_GRAVITY, dtype=float)

    def _rest_sensor(self, q: np.ndarray, qd: np.ndarray, t: float, params: PlantParams) -> SensorState:
        """A sensor at rest on the contact and tool pose at (q, q̇, t)."""
        wrench, *_, R, _v = self._measure(q, qd, t, params.environment)
        return ft_sensor.initial_sensor_state(params.sensor, SensorInputs(wrench, R, self._gravity(params)))

    def _substep(self, q, qd, t, h, first, params: PlantParams, tau, brake: Optional[StopGuard]):
        """One substep of the rigid-body part. Braked: gravity is held by the drive (the
        weightless model, no command) and the brake's damping M/τ_b is applied exactly,
        q̇ ← q̇·exp(−h/τ_b), after the substep (protective_stop.py)."""
        gravity = params.gravity and brake is None
        applied = self._zeros if brake is not None else tau
        if params.integrator == "euler":
            q, qd = self._euler_stepper(params, applied, gravity)(q, qd, t, h, first)
        else:
            deriv = self._derivative(self._rigid[gravity], applied, params.environment)
            method = _rk4 if params.integrator == "rk4" else _rk3
            X = method(deriv, np.concatenate((q, qd)), t, h, first)
            q, qd = X[:6], X[6:]
        if brake is not None:
            qd = qd * math.exp(-h / brake.brake_time_constant)
        return q, qd

    def _may_trip(self, kinematics, qd: np.ndarray, t: float, dt: float, env: EnvironmentParams,
                  limit: float) -> bool:
        """Whether the force could reach `limit` within this period (at twice the present
        penetration rate, a margin for acceleration within the period)."""
        J, x, y = kinematics
        xd, yd = J[:2].dot(qd).tolist()
        x_e, dxe_dy, dxe_dt = surface_x(env, y, t)
        rate = max(xd - dxe_dy * yd - dxe_dt, 0.0)
        penetration = x - x_e + 2.0 * dt * rate
        return penetration > 0.0 and stiffness(env, t) * penetration + env.c_e * rate >= limit

    def _reflex(self, q: np.ndarray, qd: np.ndarray, t: float, env: EnvironmentParams,
                guard: StopGuard) -> Tuple[tuple, str]:
        """((J, x, y) at q for the next substep, the reflex that trips there or "")."""
        dyn = self.dynamics
        J = pin.computeFrameJacobian(dyn.model, dyn.data, q, dyn.tool_frame_id, LOCAL_WORLD_ALIGNED)
        x, y, _ = dyn._tool_placement.translation.tolist()
        xd, yd = J[:2].dot(qd).tolist() if env.c_e > 0.0 else (0.0, 0.0)
        f = normal_force(env, x, y, xd, yd, t)
        if f > guard.force_limit:
            return (J, x, y), force_reason(f, guard.force_limit)
        return (J, x, y), speed_reason(qd.tolist(), guard.speed_limits)

    def _kinematics(self, state: PlantState) -> Tuple[np.ndarray, float, float]:
        """(J, x, y) of the tool at state.q, reused from the step that produced the state."""
        kin = state.kinematics
        if kin is not None and kin[0] is state.q:
            return kin[1:]
        dyn = self.dynamics
        J = pin.computeFrameJacobian(dyn.model, dyn.data, state.q, dyn.tool_frame_id,
                                     LOCAL_WORLD_ALIGNED)
        x, y, _ = dyn._tool_placement.translation.tolist()
        return J, x, y

    def _substeps(self, kinematics, qd: np.ndarray, t: float, dt: float,
                  params: PlantParams) -> int:
        """Substeps for this period: by joint speed, and `contact_substeps` when the tool may
        cross the surface within the period (the penalty force has a kink there)."""
        speed = math.sqrt(float(qd.dot(qd)))
        n = params.substeps
        if speed * dt > n * params.max_joint_step:
            n = math.ceil(speed * dt / params.max_joint_step)
        if params.contact_substeps > n:
            J, x, y = kinematics
            x_e, dxe_dy, dxe_dt = surface_x(params.environment, y, t)
            gap = x - x_e
            # Cheap bound first: the gap cannot close or open by more than this in one period.
            if abs(gap) <= ((1.0 + abs(dxe_dy)) * self._reach * speed + abs(dxe_dt)) * dt:
                xd, yd = J[:2].dot(qd).tolist()
                if (gap > 0.0) != (gap + (xd - dxe_dy * yd - dxe_dt) * dt > 0.0):
                    n = params.contact_substeps
        return min(n, params.max_substeps)

    def _applied_torque(self, tau: np.ndarray, clamp: bool) -> Tuple[np.ndarray, bool]:
        """(τ to apply, command valid): clamped to the effort limits; zero if not finite."""
        if type(tau) is not np.ndarray or tau.dtype != np.float64:
            tau = np.asarray(tau, dtype=float)
        if tau.shape != self._zeros.shape:
            raise ValueError(f"tau must have shape {self._zeros.shape}, got {tau.shape}")
        values = tau.tolist()
        if not math.isfinite(sum(values)):  # NaN or ±inf anywhere (or an overflow)
            return self._zeros.copy(), False
        if clamp:
            values = [v if -lim <= v <= lim else (lim if v > 0.0 else -lim)
                      for v, lim in zip(values, self._effort_list)]
        return np.array(values), True

    @staticmethod
    def _derivative(dyn: ArmDynamics, tau: np.ndarray, env: EnvironmentParams):
        """X' = (q̇, q̈) of the rigid-body part, X = (q, q̇): ABA with τ − f·J_xᵀ, written into
        `out` (a row of the stage matrix)."""
        model, data, fid = dyn.model, dyn.data, dyn.tool_frame_id
        placement = dyn._tool_placement
        jacobian, aba, concat = pin.computeFrameJacobian, pin.aba, np.concatenate
        damped = env.c_e > 0.0  # only the damper needs the tool velocity

        def deriv(X: np.ndarray, t: float, out: np.ndarray, first=None) -> np.ndarray:
            q, qd = X[:6], X[6:]
            if first is None:
                J = jacobian(model, data, q, fid, LOCAL_WORLD_ALIGNED)
                x, y, _ = placement.translation.tolist()
            else:
                J, x, y = first
            xd, yd = J[:2].dot(qd).tolist() if damped else (0.0, 0.0)
            f = normal_force(env, x, y, xd, yd, t)
            return concat((qd, aba(model, data, q, qd, tau - f * J[0] if f > 0.0 else tau)),
                          out=out)

        return deriv

    def _euler_stepper(self, params: PlantParams, tau: np.ndarray, gravity: bool):
        """One semi-implicit Euler substep: q̇⁺ = q̇ + h (M + h·D)⁻¹(τ − f·J_xᵀ − F(q̇) − C q̇ − G),
        q⁺ = q + h q̇⁺ (joint friction linearly implicit, as in `_dissipate`)."""
        dyn = self._euler[gravity]
        model, data, fid = dyn.model, dyn.data, dyn.tool_frame_id
        placement = dyn._tool_placement
        jacobian, aba = pin.computeFrameJacobian, pin.aba
        env, friction = params.environment, params.friction
        damped = env.c_e > 0.0
        model.armature = self._zeros
        linearised = self._friction_linearised

        def stepper(q, qd, t, h, first=None):
            if first is None:
                J = jacobian(model, data, q, fid, LOCAL_WORLD_ALIGNED)
                x, y, _ = placement.translation.tolist()
            else:
                J, x, y = first
            xd, yd = J[:2].dot(qd).tolist() if damped else (0.0, 0.0)
            f = normal_force(env, x, y, xd, yd, t)
            rhs = tau - f * J[0] if f > 0.0 else tau
            if friction:
                neg_F, model.armature = linearised(qd, h)
                rhs = rhs + neg_F
            qd = qd + h * aba(model, data, q, qd, rhs)
            return q + h * qd, qd

        return stepper

    def _dissipate(self, q: np.ndarray, qd: np.ndarray, t: float, dt: float,
                   params: PlantParams, joint_friction: bool) -> np.ndarray:
        """Linearly implicit Euler step of joint and tangential friction over dt."""
        env = params.environment
        if not (joint_friction or env.mu > 0.0):
            return qd
        dyn = self._implicit
        model, data = dyn.model, dyn.data
        if joint_friction:
            rhs, model.armature = self._friction_linearised(qd, dt)
        else:
            rhs = self._zeros
            model.armature = self._zeros
        c_t = 0.0
        if env.mu > 0.0:
            J = dyn.tool_jacobian(q)
            x, y, _ = dyn._tool_placement.translation.tolist()
            xd, yd = J[:2].dot(qd).tolist()
            f, f_t, _, _ = contact_scalars(env, x, y, xd, yd, t)
            if f > 0.0:
                j_y = J[1]
                rhs = rhs + f_t * j_y
                sech = 1.0 / math.cosh(min(abs(yd) / env.v_tangential, 350.0))
                c_t = env.mu * f * sech * sech / env.v_tangential
        w = pin.aba(model, data, q, self._zeros, rhs)
        if c_t > 0.0:
            # Sherman–Morrison: (A + g j_y j_yᵀ)⁻¹ r = w − u·g(j_y·w)/(1 + g j_y·u), u = A⁻¹ j_y.
            u = pin.aba(model, data, q, self._zeros, j_y)
            g = dt * c_t
            w = w - u * (g * float(j_y @ w) / (1.0 + g * float(j_y @ u)))
        return qd + dt * w

    def _friction_linearised(self, qd: np.ndarray, h: float) -> Tuple[np.ndarray, np.ndarray]:
        """(−F(q̇), h·∂F/∂q̇) for F = b q̇ + f_c tanh(q̇/v_s); a scalar loop beats chained numpy
        operations on six elements."""
        neg_f, arm = [], []
        for v, b, fc, fc_vs in zip(qd.tolist(), self._b_list, self._fc_list, self._fc_vs_list):
            th = math.tanh(v * self._inv_vs)
            neg_f.append(-(b * v + fc * th))
            arm.append(h * (b + fc_vs * (1.0 - th * th)))
        return np.array(neg_f), np.array(arm)

    def _measure(self, q: np.ndarray, qd: np.ndarray, t: float, env: EnvironmentParams):
        """(true wrench (6,), f, x_e, in_contact, J, p, R, tool twist) at a state."""
        dyn = self.dynamics
        J = pin.computeFrameJacobian(dyn.model, dyn.data, q, dyn.tool_frame_id, LOCAL_WORLD_ALIGNED)
        placement = dyn._tool_placement
        p = placement.translation.copy()
        R = placement.rotation.copy()
        v = J.dot(qd)
        x, y, _ = p.tolist()
        xd, yd, *_ = v.tolist()
        f, f_t, x_e, _ = contact_scalars(env, x, y, xd, yd, t)
        wrench = np.array([f, -f_t, 0.0, 0.0, 0.0, 0.0]) if f > 0.0 else np.zeros(6)
        return wrench, f, x_e, x > x_e, J, p, R, v


_RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0
_RK3_WEIGHTS = np.array([1.0, 4.0, 1.0]) / 6.0


def _rk4(deriv, X: np.ndarray, t: float, h: float, first=None) -> np.ndarray:
    """One classic fourth-order Runge–Kutta step of X' = deriv(X, t)."""
    hh = 0.5 * h
    K = np.empty((4, X.shape[0]))
    k1 = deriv(X, t, K[0], first)
    k2 = deriv(X + hh * k1, t + hh, K[1])
    k3 = deriv(X + hh * k2, t + hh, K[2])
    deriv(X + h * k3, t + h, K[3])
    return X + h * _RK4_WEIGHTS.dot(K)


def _rk3(deriv, X: np.ndarray, t: float, h: float, first=None) -> np.ndarray:
    """One step of Kutta's third-order method of X' = deriv(X, t)."""
    K = np.empty((3, X.shape[0]))
    k1 = deriv(X, t, K[0], first)
    k2 = deriv(X + (0.5 * h) * k1, t + 0.5 * h, K[1])
    deriv(X + h * (2.0 * k2 - k1), t + h, K[2])
    return X + h * _RK3_WEIGHTS.dot(K)
