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
   rank-one tangential damping, by Sherman–Morrison). The ABA (vuf_description.rbd) with
   armature dt·D solves it, so the stiff smooth-Coulomb slope (up to ~10⁴ s⁻¹ on the wrist) never limits
   the step.

`euler` (semi-implicit Euler, friction linearly implicit inside the same ABA) is the cheap
alternative, about two thirds of the cost. Measured (tests and bench/bench_physics.py): in a 5 s
passive fall its energy drifts by 16-55 % even with adaptive substeps (explicit gyroscopic
terms of the fast wrist; rk4: 1e-7), and in a PD-pressed slide on k_e = 320 N/m its force
is 0.15 N off a converged reference where rk4's is 0.006 N. It is stable in pressed contact
up to k_e = 5e4 N/m.

The step is one compiled call (plant_kernels.plant_step, numba): this module keeps the
parameters, the state and output records and the protective stop's reason texts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Tuple

import numpy as np
from vuf_description.arms import ARM_NAMES, DEFAULT_ARM, DEFAULT_ARM_NAME
from vuf_description.model import Arm
from vuf_msgs_py.params import validate_fields

from . import plant_kernels as pk
from . import sensor as ft_sensor
from .dynamics import ArmDynamics
from .environment import EnvironmentParams
from .protective_stop import StopGuard, force_reason, speed_reason
from .sensor import SensorInputs, SensorParams, SensorState

INTEGRATORS: Tuple[str, ...] = ("rk4", "rk3", "euler")
_ZERO_GRAVITY = (0.0, 0.0, 0.0)
_F64 = np.dtype(np.float64)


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

    @cached_property  # read by every step: built once (the instance is frozen)
    def array(self) -> np.ndarray:
        """The parameters as the compiled step reads them (plant_kernels.A_*)."""
        a = np.zeros(pk.A_SIZE)
        a[pk.A_INTEGRATOR] = INTEGRATORS.index(self.integrator)
        a[pk.A_SUBSTEPS], a[pk.A_MAX_JOINT_STEP] = self.substeps, self.max_joint_step
        a[pk.A_CONTACT_SUBSTEPS], a[pk.A_MAX_SUBSTEPS] = self.contact_substeps, self.max_substeps
        a[pk.A_FRICTION], a[pk.A_GRAVITY], a[pk.A_CLAMP] = self.friction, self.gravity, self.clamp_effort
        a[pk.A_ENV:pk.A_SENSOR] = self.environment.array
        a[pk.A_SENSOR:pk.A_SIZE] = self.sensor.array
        a.flags.writeable = False
        return a


@dataclass(frozen=True)
class PlantState:
    """Plant state at time t. The arrays belong to the state: never modify them in place."""

    t: float
    q: np.ndarray  # (6,) rad
    qd: np.ndarray  # (6,) rad/s
    sensor: Optional[SensorState] = None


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
    """Steps the arm (one compiled call per step). It keeps a workspace and the constants of
    the last params and guard it stepped with: one Plant per thread."""

    def __init__(self, arm: Arm = DEFAULT_ARM) -> None:
        self.arm = arm
        self.dynamics = ArmDynamics(arm)
        fr = arm.friction
        P = np.zeros(pk.P_SIZE)
        P[pk.P_B:pk.P_B + 6] = fr.viscous
        P[pk.P_FC:pk.P_FC + 6] = fr.coulomb
        P[pk.P_FC_VS:pk.P_FC_VS + 6] = np.asarray(fr.coulomb, dtype=float) * (1.0 / fr.v_smooth)
        P[pk.P_INV_VS] = 1.0 / fr.v_smooth
        P[pk.P_EFFORT:pk.P_EFFORT + 6] = arm.effort_limits
        P[pk.P_REACH] = arm.reach * math.sqrt(len(arm.joints))  # |ẋ| <= reach·|q̇|
        P[pk.P_GRAVITY:pk.P_GRAVITY + 3] = arm.gravity
        P[pk.P_FRAME:pk.P_SIZE] = self.dynamics.tool_frame
        P.flags.writeable = False
        self._P = P
        self._chain = self.dynamics.chain
        self._zeros = np.zeros(self.dynamics.nq)
        self._key: Optional[tuple] = None  # what self._K was built for (`_constants`)
        self._K = np.zeros(0)
        # the step's workspace; it ends holding the tool kinematics at the new q, which the next
        # step from that state reuses (the state's q is that very array, never modified)
        self._work = np.zeros(pk.WORK_SIZE)
        self._at: Optional[np.ndarray] = None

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
        out, f, x_e, inside = self._measure(state.q, state.qd, state.t, params)
        return PlantOutput(state.t, state.q, state.qd, self._zeros.copy(), ft_sensor.read(sensor),
                           out[pk.O_TRUE:pk.O_TRUE + 6], f, out[pk.O_P:pk.O_P + 3],
                           out[pk.O_R:pk.O_R + 9].reshape(3, 3), out[pk.O_V:pk.O_V + 6], x_e, inside, 0, True)

    def step(self, state: PlantState, tau: np.ndarray, params: PlantParams, dt: float,
             guard: Optional[StopGuard] = None) -> Tuple[PlantState, PlantOutput]:
        """Integrate from state.t to state.t + dt with `tau` (6,) held over the period.

        `guard` (protective_stop.py): braked, the command is ignored and the brake holds the arm;
        else the force and joint-speed reflexes are checked at the end of every substep, and a
        trip brakes the rest of the period (output.stop_reason says which tripped)."""
        if not 0.0 < dt < math.inf:
            raise ValueError(f"dt = {dt!r} must be a positive finite period (s)")
        if type(tau) is not np.ndarray or tau.dtype != _F64:
            tau = np.asarray(tau, dtype=float)
        if tau.shape != self._zeros.shape:
            raise ValueError(f"tau must have shape {self._zeros.shape}, got {tau.shape}")
        q, qd, t0 = state.q, state.qd, state.t
        if q.dtype != _F64 or qd.dtype != _F64:
            q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        sensor = state.sensor or self._rest_sensor(q, qd, t0, params)
        out = np.empty(pk.O_SIZE)
        ideal = params.sensor.ideal
        has_filtered = False
        if not ideal:
            has_filtered = sensor.filtered is not None
            if has_filtered:
                out[pk.O_SENSOR_IN:pk.O_SENSOR_IN + 6] = sensor.filtered
            out[pk.O_SENSOR_IN + 6:pk.O_SENSOR_IN + 12] = sensor.drift
            out[pk.O_SENSOR_IN + 12:pk.O_SENSOR_IN + 21] = ft_sensor.draws(sensor, params.sensor)
        known, self._at = q is self._at, None  # self._work holds the kinematics at self._at
        n, valid, trip, trip_f, braked, f, x_e, inside = pk.plant_step(
            self._constants(params, guard), self._work, q, qd, tau, float(t0), float(dt), guard is not None,
            guard is not None and guard.braked, has_filtered, known, out)
        return self.stepped(t0 + dt, sensor, ideal, out, n, valid, trip, trip_f, braked, f, x_e, inside, guard)

    def stepped(self, t: float, sensor: SensorState, ideal: bool, out: np.ndarray, n: int, valid: bool, trip: int,
                trip_f: float, braked: bool, f: float, x_e: float, inside: bool,
                guard: Optional[StopGuard]) -> Tuple[PlantState, PlantOutput]:
        """The state and output of a step that `plant_kernels.plant_step` made into `out` (its
        results after it) from a state whose sensor was `sensor`: `step`'s, and the core backend's
        compiled steps' (vuf_bringup.core_kernel) when they hand the run back."""
        q, qd, measured = out[pk.O_Q:pk.O_Q + 6], out[pk.O_QD:pk.O_QD + 6], out[pk.O_WRENCH:pk.O_WRENCH + 6]
        self._at = q
        # the state's reading is the output's wrench (one array: neither may be modified in place)
        if ideal:  # the filter forgets, the drift is untouched
            sensor = SensorState(None, sensor.drift, measured, sensor.rng, sensor.drift_rng)
        else:
            sensor = SensorState(out[pk.O_FILTERED:pk.O_FILTERED + 6], out[pk.O_DRIFT:pk.O_DRIFT + 6], measured,
                                 sensor.rng, sensor.drift_rng)
        tripped = "" if trip == pk.NO_TRIP else force_reason(trip_f, guard.force_limit) if trip == pk.FORCE_TRIP \
            else speed_reason(out[pk.O_TRIP_QD:pk.O_TRIP_QD + 6].tolist(), guard.speed_limits)
        return PlantState(t, q, qd, sensor), PlantOutput(
            t, q, qd, out[pk.O_TAU:pk.O_TAU + 6], measured, out[pk.O_TRUE:pk.O_TRUE + 6], f, out[pk.O_P:pk.O_P + 3],
            out[pk.O_R:pk.O_R + 9].reshape(3, 3), out[pk.O_V:pk.O_V + 6], x_e, inside, n, valid, tripped, braked)

    def constants(self, params: PlantParams, guard: Optional[StopGuard]) -> np.ndarray:
        """plant_step's constant array K for these params and guard (read-only to the caller)."""
        return self._constants(params, guard)

    def workspace(self, q: np.ndarray) -> Tuple[np.ndarray, bool]:
        """plant_step's workspace and whether it holds the kinematics at q (the state's q, the
        array the last step ended on). A caller that runs plant_step on it must hand the result
        to `stepped`, which records the new q."""
        return self._work, q is self._at

    # -- internals ----------------------------------------------------------------------------

    def _constants(self, params: PlantParams, guard: Optional[StopGuard]) -> np.ndarray:
        """The step's constant array K (plant_kernels): chain, arm, params, guard limits; rebuilt
        only when the params object or the guard's limits change (a run keeps them)."""
        limits = (math.inf, 1.0, None) if guard is None else \
            (guard.force_limit, guard.brake_time_constant, guard.speed_limits)
        key = self._key
        if key is not None and params is key[0] and limits[2] is key[3] and limits[:2] == key[1:3]:
            return self._K
        K = np.empty(pk.K_SIZE)
        K[:pk.K_P] = self._chain.ravel()
        K[pk.K_P:pk.K_A] = self._P
        K[pk.K_A:pk.K_GUARD] = params.array
        K[pk.K_GUARD:pk.K_GUARD + 2] = limits[:2]
        speeds = self._zeros if limits[2] is None else np.asarray(limits[2], dtype=float)
        if speeds.shape != self._zeros.shape:
            raise ValueError(f"guard.speed_limits must have {self._zeros.shape[0]} values, got {limits[2]!r}")
        K[pk.K_GUARD + 2:] = speeds
        self._K, self._key = K, (params, *limits)
        return K

    def _gravity(self, params: PlantParams) -> np.ndarray:
        """g (3,) in base axes as the sensor's tool feels it: the arm's, zero with gravity off."""
        return np.asarray(self.arm.gravity if params.gravity else _ZERO_GRAVITY, dtype=float)

    def _measure(self, q: np.ndarray, qd: np.ndarray, t: float, params: PlantParams):
        """(out with the true wrench, tool pose and twist, f, x_e, in contact) at a state."""
        out = np.zeros(pk.O_SIZE)
        f, x_e, inside = pk.measure_state(self._chain, self._P, params.array, self.dynamics._check("q", q),
                                          self.dynamics._check("qd", qd), float(t), out)
        return out, f, x_e, inside

    def _dissipate(self, q: np.ndarray, qd: np.ndarray, t: float, dt: float, params: PlantParams,
                   joint_friction: bool) -> np.ndarray:
        """q̇ after the linearly implicit Euler step of joint and tangential friction over dt."""
        qd = self.dynamics._check("qd", qd).copy()
        pk.dissipate_state(self._chain, self._P, params.array, self.dynamics._check("q", q), qd, float(t),
                           float(dt), bool(joint_friction))
        return qd

    def _rest_sensor(self, q: np.ndarray, qd: np.ndarray, t: float, params: PlantParams) -> SensorState:
        """A sensor at rest on the contact and tool pose at (q, q̇, t)."""
        out, *_ = self._measure(q, qd, t, params)
        inputs = SensorInputs(out[pk.O_TRUE:pk.O_TRUE + 6].copy(), out[pk.O_R:pk.O_R + 9].reshape(3, 3).copy(),
                              self._gravity(params))
        return ft_sensor.initial_sensor_state(params.sensor, inputs)
