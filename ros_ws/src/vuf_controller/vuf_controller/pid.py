"""Joint PID with gravity feed-forward: the inner loop of DESIGN §6 (paper Section 4, Fig. 12).

    tau = G(q) + kp*e + ki*integral(e) + kd*(qd_des - qd),   e = q_des - q,
    |tau_i| <= effort_limit_i

G(q) is an input (the caller computes it, e.g. with `robot_model.RobotModel.gravity`).
The derivative acts on the measured joint velocity (no differentiation of a noisy or stepping
q_des: pass qd_des = 0 for pure derivative-on-measurement). Anti-windup: the integral stops
growing while the output is saturated in the direction of the error (conditional integration)
and ki*integral is clamped to ±integral_limit.

Default gains (decentralised), joints 1-5: kp = J*OMEGA², kd = 2*ZETA*J*OMEGA, ki =
kp*INTEGRAL_ZERO (OMEGA/16, below), with J a nominal joint inertia: the geometric mean of
the largest diagonal M_ii(q) and the largest effective inertia 1/(M(q)^-1)_ii over the task path
(ArmDynamics.mass_matrix; the two differ by up to 3x because of the j1-j4 and j2-j3-j5
coupling, and diagonal-only inertias with OMEGA = 80 make the sampled loop unstable). Joint 6
is friction-dominated: its smooth Coulomb friction acts at rest as a damper of fc/v_s =
2 N*m*s/rad on 0.0011 kg*m^2, so the inertia rule (kp = 4) would leave a slow, poorly damped
friction-integral mode (1.7 s period); J6_GAINS are placed on the loop (kd + b) s^2 + kp s +
ki instead (zeta ~ 0.9 at rest). Linearised MIMO plant, zero-order hold at dt = 2 ms: gain
margin 2.2 (all gains scaled together; measured with ki = kp*OMEGA/8, a slower integral lags
less) at every task-path pose. On the simulated plant the static tool compliance of the
proportional action along x is <= 0.33 mm/N over the task path (`static_compliance`); the
integral takes it to 10 % in 0.65 s (0.33 s at OMEGA/8).

Why the integral's zero sits at OMEGA/16 = 3.75 rad/s: in contact the integral unwinds the
arm's deflection under the contact force and pushes the tool into the surface (a spring-back
worth up to k_e * 0.33 mm/N * f, 3.2 f at 9,587 N/m) that the force loop must take back. A stiff
surface that comes toward the tool (sine, 9,587 N/m, f_r = 1 N) peaks after the touch at
1.24 N with ki = kp*OMEGA/8, 1.10 N at kp*OMEGA/13, 1.05 N at kp*OMEGA/16 and the same at
OMEGA/32, OMEGA/80 and with no integral: the knee is here. The price: the deflection goes more
slowly, so on stiff surfaces at high force the command lags a little longer (robustness map,
docs/robustness.md: rms at 9,587 N/m and 20 N +9 %).

Non-finite inputs never reach the torque: a bad q or qd holds the last torque, a bad q_des or
qd_des holds the last good target with qd_des = 0 (hold with damping), a bad G holds the last
good G; `PIDOutput.fault` says which.

The law is the compiled kernel `law` (numba, `vuf_msgs_py.jit`); `step` only checks the input
types and builds the state and output (the inner loop calls `law` from its own kernel).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Optional, Sequence, Tuple

import numpy as np

from vuf_msgs_py.jit import kernel

N_JOINTS = 6
OMEGA = 60.0  # rad/s, nominal closed-loop bandwidth of every joint
ZETA = 0.7  # nominal damping ratio
NOMINAL_INERTIA = (0.56, 0.85, 1.0, 0.12, 0.16, 0.0011)  # kg*m^2, see the module docstring
INTEGRAL_ZERO = OMEGA / 16.0  # rad/s, ki = kp * INTEGRAL_ZERO (joints 1-5, see the module docstring)
J6_GAINS = (40.0, 200.0, 0.2)  # kp, ki, kd of joint 6 (friction-dominated, see above)
# Default torque limits: the Table 2 arm's URDF effort limits (vuf_description.kong_huang); the
# inner loop never exceeds the limits of the URDF it runs (InnerLoop._pid_params), any arm.
EFFORT_LIMITS = (150.0, 150.0, 100.0, 30.0, 30.0, 30.0)  # N*m

Vector = Tuple[float, ...]


def _meta(lo: float, hi: float, unit: str, description: str) -> dict:
    return {"range": (lo, hi), "unit": unit, "description": description}


def _gains() -> Tuple[Vector, Vector, Vector]:
    kp = tuple(round(j * OMEGA * OMEGA, 6) for j in NOMINAL_INERTIA)
    kd = tuple(round(2.0 * ZETA * j * OMEGA, 6) for j in NOMINAL_INERTIA)
    ki = tuple(round(p * INTEGRAL_ZERO, 6) for p in kp)
    kp6, ki6, kd6 = J6_GAINS
    return kp[:5] + (kp6,), ki[:5] + (ki6,), kd[:5] + (kd6,)


_KP, _KI, _KD = _gains()


@dataclass(frozen=True)
class PIDParams:
    """Per-joint gains and limits (6 values each)."""

    kp: Vector = field(default=_KP, metadata=_meta(
        0.0, 1e6, "N*m/rad", "proportional gain per joint"))
    ki: Vector = field(default=_KI, metadata=_meta(
        0.0, 1e7, "N*m/(rad*s)", "integral gain per joint"))
    kd: Vector = field(default=_KD, metadata=_meta(
        0.0, 1e4, "N*m*s/rad", "derivative gain per joint (on qd_des - qd)"))
    integral_limit: Vector = field(
        default=tuple(0.2 * e for e in EFFORT_LIMITS),
        metadata=_meta(0.0, 1e4, "N*m", "bound on |ki*integral| per joint (anti-windup)"))
    effort_limit: Vector = field(
        default=EFFORT_LIMITS,
        metadata=_meta(0.0, 1e4, "N*m", "torque limit per joint (|tau| <= limit)"))

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = f.metadata["range"]
            values = getattr(self, f.name)
            try:
                values = tuple(float(v) for v in values)
            except (TypeError, ValueError):
                raise ValueError(f"PIDParams.{f.name}={values!r}: expected {N_JOINTS} numbers")
            if len(values) != N_JOINTS or not all(math.isfinite(v) and lo <= v <= hi
                                                  for v in values):
                raise ValueError(f"PIDParams.{f.name}={getattr(self, f.name)!r}: expected "
                                 f"{N_JOINTS} finite values in [{lo}, {hi}] {f.metadata['unit']}")
            object.__setattr__(self, f.name, values)
        # per joint (kp, ki, kd, integral bound in rad*s, effort limit): the kernel's array
        rows = [(p, i, d, (lim / i if i > 0.0 else 0.0), e) for p, i, d, lim, e in zip(
            self.kp, self.ki, self.kd, self.integral_limit, self.effort_limit)]
        object.__setattr__(self, "rows", np.array(rows))


@dataclass(slots=True)
class PIDState:
    """Integral of the joint error and the last good values held on bad input.

    `step` returns a new state and never changes the one it was given (not frozen only
    because frozen dataclasses cost ~1 us more to build, a fifth of the step budget).
    """

    integral: Vector = (0.0,) * N_JOINTS  # rad*s
    q_des: Optional[Vector] = None  # last good target (None before the first)
    tau_g: Vector = (0.0,) * N_JOINTS  # N*m, last good gravity torque
    tau: Vector = (0.0,) * N_JOINTS  # N*m, last output


@dataclass(frozen=True)
class PIDInputs:
    """One sample: measured q (rad), qd (rad/s); target q_des, qd_des; gravity tau_g (N*m)."""

    q: Sequence[float]
    qd: Sequence[float]
    q_des: Sequence[float]
    qd_des: Sequence[float]
    tau_g: Sequence[float]


@dataclass(slots=True)
class PIDOutput:
    """Joint torques (N*m, within the limits), which joints saturated, and why inputs were
    replaced ("" when all were good)."""

    tau: Vector
    saturated: Tuple[bool, ...]
    fault: str = ""


_NOT_SAT = (False,) * N_JOINTS


_ND, _F64 = np.ndarray, np.dtype(np.float64)
SATURATION = tuple(  # SATURATION[mask]: which joints a saturation bit mask names
    tuple(bool(mask >> j & 1) for j in range(N_JOINTS)) for mask in range(1 << N_JOINTS))


def _vec(x) -> Optional[np.ndarray]:
    """x as N_JOINTS finite float64 values, or None."""
    try:
        v = np.array(x, dtype=float)
    except (TypeError, ValueError):
        return None
    return v if v.shape == (N_JOINTS,) and np.all(np.isfinite(v)) else None


def _integral(state: PIDState) -> np.ndarray:
    integral = np.array(state.integral, dtype=float)
    if integral.shape != (N_JOINTS,):
        raise ValueError(f"PIDState.integral={state.integral!r}: expected {N_JOINTS} values")
    return integral


def step(state: PIDState, inputs: PIDInputs, params: PIDParams, dt: float
         ) -> Tuple[PIDState, PIDOutput]:
    """One control period: torques for `inputs`, integral advanced by dt (s)."""
    q, qd, q_des, qd_des, tau_g = inputs.q, inputs.qd, inputs.q_des, inputs.qd_des, inputs.tau_g
    # the usual case: float64 vectors and dt > 0; the kernel checks lengths and finiteness
    if type(q) is _ND and type(qd) is _ND and type(q_des) is _ND and type(qd_des) is _ND \
            and type(tau_g) is _ND and q.dtype is _F64 and qd.dtype is _F64 \
            and q_des.dtype is _F64 and qd_des.dtype is _F64 and tau_g.dtype is _F64 \
            and q.ndim == 1 and qd.ndim == 1 and q_des.ndim == 1 and qd_des.ndim == 1 \
            and tau_g.ndim == 1 and type(dt) is float and dt > 0.0:
        mask, tau, integral, q_des, tau_g = law(q, qd, q_des, qd_des, tau_g, _integral(state),
                                                params.rows, dt)
        if mask >= 0:
            return PIDState(integral, q_des, tau_g, tau), PIDOutput(tau, SATURATION[mask], "")
    return _step_checked(state, inputs, params, dt)


def _step_checked(state: PIDState, inputs: PIDInputs, params: PIDParams, dt
                  ) -> Tuple[PIDState, PIDOutput]:
    """`step` for inputs that failed the fast test: replace what is bad and say so."""
    q, qd = _vec(inputs.q), _vec(inputs.qd)
    if q is None or qd is None:
        return state, PIDOutput(state.tau, _NOT_SAT, "non-finite or malformed q/qd: "
                                "holding the last torque")
    faults = []
    q_des, qd_des = _vec(inputs.q_des), _vec(inputs.qd_des)
    if q_des is None or qd_des is None:
        q_des = np.array(state.q_des, dtype=float) if state.q_des is not None else q
        qd_des = np.zeros(N_JOINTS)
        faults.append("non-finite or malformed q_des/qd_des: holding the last good target")
    tau_g = _vec(inputs.tau_g)
    if tau_g is None:
        tau_g = np.array(state.tau_g, dtype=float)
        faults.append("non-finite or malformed tau_g: holding the last good gravity torque")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
        faults.append(f"dt={dt!r} is not a positive number: integral frozen")
        dt = 0.0
    mask, tau, integral, q_des, tau_g = law(q, qd, q_des, qd_des, tau_g, _integral(state),
                                            params.rows, float(dt), False)
    if mask < 0:  # held values of the wrong length
        raise ValueError(f"PIDState holds malformed values: {state!r}")
    return PIDState(integral, q_des, tau_g, tau), PIDOutput(tau, SATURATION[mask], "; ".join(faults))


@kernel
def good6(x, check):
    """x has N_JOINTS entries, all finite (when `check`)."""
    if x.shape[0] != 6:
        return False
    if check:
        for v in x:
            if not math.isfinite(v):
                return False
    return True


@kernel
def law(q, qd, q_des, qd_des, tau_g, integral, rows, dt, check=True):
    """The law of the module docstring per joint, with conditional integration and the output
    clamped (rows: PIDParams.rows). Returns (saturation bit mask, tau, new integral, q_des,
    tau_g) as tuples; mask -1 when a vector is not 6 long or, with `check`, an input is not
    finite (values held from the state are not checked: a corrupted state shows as a
    non-finite torque, which the inner loop handles)."""
    nan = (math.nan, math.nan, math.nan, math.nan, math.nan, math.nan)
    if not (good6(q, check) and good6(qd, check) and good6(q_des, check)
            and good6(qd_des, check) and good6(tau_g, check) and good6(integral, False)
            and (not check or math.isfinite(dt) and dt >= 0.0)):
        return -1, nan, nan, nan, nan
    tau, acc_out = np.empty(6), np.empty(6)
    mask = 0
    for j in range(6):
        kp, ki, kd, bound, lim = rows[j, 0], rows[j, 1], rows[j, 2], rows[j, 3], rows[j, 4]
        e = q_des[j] - q[j]
        acc0 = integral[j]
        acc = acc0 + e * dt if dt > 0.0 else acc0  # dt = 0 freezes it (and an infinite e * 0 is NaN)
        acc = bound if acc > bound else (-bound if acc < -bound else acc)
        u = tau_g[j] + kp * e + ki * acc + kd * (qd_des[j] - qd[j])
        if u != u:  # finite inputs so large that the terms overflow to inf - inf: gravity alone
            g = tau_g[j]
            u, acc = (g if g == g else 0.0), acc0
        if u > lim or u < -lim:
            if (u > 0.0) == (e > 0.0):  # integrating would push further into the limit
                acc = acc0
            u = lim if u > 0.0 else -lim
            mask |= 1 << j
        tau[j], acc_out[j] = u, acc
    return (mask, _tuple6(tau), _tuple6(acc_out), _tuple6(q_des), _tuple6(tau_g))


@kernel
def _tuple6(x):
    return (x[0], x[1], x[2], x[3], x[4], x[5])


def static_compliance(jacobian: np.ndarray, params: PIDParams = PIDParams()) -> np.ndarray:
    """Tool compliance C = J_v Kp^-1 J_v^T (m/N) of the proportional action alone: the tool
    deflection per newton before the integral acts (J_v: the 3x6 linear rows of the tool
    Jacobian, e.g. ArmDynamics.tool_jacobian(q)[:3])."""
    jv = np.asarray(jacobian, dtype=float)[:3]
    return jv @ np.diag(1.0 / np.asarray(params.kp)) @ jv.T
