"""Property: the cores the nodes and the core backend run (the impedance stage with its safety
logic, the closed-form IK, the joint PID, the inner loop, the arm simulation step) take random
states and inputs, NaN, ±Inf and 1e300 included, and return finite, bounded outputs without
raising."""
import math
from dataclasses import fields

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vuf_arm_sim.environment import EnvironmentParams
from vuf_description.arms import DEFAULT_ARM
from vuf_description.model import JOINT_NAMES
from vuf_description.urdf import urdf_text
from vuf_arm_sim.plant import PlantParams
from vuf_arm_sim.protective_stop import ProtectiveStop
from vuf_arm_sim.simulation import ArmSimulation, SimParams, check_torque
from vuf_controller import pid, strategies
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams
from vuf_controller.reference import ReferenceParams
from vuf_controller.safety import SafetyParams

SPECIAL = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, 5e-324]
WILD = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True), st.floats(-10.0, 10.0))
FINITE_WILD = st.one_of(st.sampled_from([1e300, -1e300, 0.0, 5e-324]), st.floats(-1e6, 1e6), st.floats(-10.0, 10.0))
LIMITS = [float(v) for v in DEFAULT_ARM.effort_limits]
DEFAULT_IK = make_ik(RobotModel(urdf_text("kong_huang")))
LO, HI = DEFAULT_ARM.lower, DEFAULT_ARM.upper
RUN = settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


def _vector(elements, n=6):
    return st.one_of(st.lists(elements, min_size=n, max_size=n), st.lists(elements, min_size=0, max_size=8))


def _finite(values):
    return all(math.isfinite(v) for v in values)


def _within(tau, limits=LIMITS):
    return len(tau) == 6 and _finite(tau) and all(abs(v) <= lim for v, lim in zip(tau, limits))


# -- impedance stage (strategies + safety) ----------------------------------------------------
_STATE_FIELDS = [f for f in fields(strategies.ControllerState) if f.type in ("float", float)]


@st.composite
def controller_states(draw):
    values = {f.name: draw(WILD) for f in _STATE_FIELDS}
    return strategies.ControllerState(strategy=draw(st.sampled_from(["", "constant", "vuf_mraic", "ftsmc"])),
                                      **values)


SAMPLE = st.tuples(WILD, st.lists(WILD, min_size=6, max_size=6), st.booleans(), st.floats(0.0, 0.2))


@given(strategy=st.sampled_from(["constant", "vuf_mraic", "ftsmc"]), state=st.one_of(st.none(), controller_states()),
       samples=st.lists(SAMPLE, min_size=1, max_size=40), dt=st.one_of(st.just(0.002), WILD),
       f_max=st.floats(0.5, 100.0))
@RUN
def test_impedance_stage_outputs_are_finite_and_bounded(strategy, state, samples, dt, f_max):
    params = ControllerParams(strategy=strategy, grid_points=101)
    stage = ImpedanceStage(params, SafetyParams(f_max=f_max))
    if state is not None:
        stage.state = state
    t = 0.0
    for f, wrench, tick, gap in samples:
        t += gap
        values = stage.watchdog(t) if tick else stage.step(t, f, dt, [f] + wrench[1:])
        if values is None:
            continue
        assert _finite(values.values()), values
        assert abs(values["delta_x"]) <= params.delta_x_limit
        assert values["fault"] in (0.0, 1.0) and values["stale"] in (0.0, 1.0) and values["input_ok"] in (0.0, 1.0)
        if values["fault"] == 1.0 and stage.guard.fault:
            assert values["delta_x"] <= stage.guard.retract.x0, "a latched fault never moves forward"


# -- IK --------------------------------------------------------------------------------------
@given(p=_vector(WILD, 3), R=st.one_of(_vector(WILD, 9), st.just(list(np.eye(3).ravel()))),
       q=_vector(WILD))
@RUN
def test_ik_returns_finite_joints_inside_the_ranges(p, R, q):
    rotation = np.array(R).reshape(3, 3) if len(R) == 9 else R
    result = DEFAULT_IK.solve(p, rotation, q)
    assert len(result.q) == 6 and _finite(result.q), result
    if result.ok:
        tol = DEFAULT_IK.params.limit_tol
        assert all(lo - tol <= v <= hi + tol for v, lo, hi in zip(result.q, LO, HI)), result
        assert result.residual <= DEFAULT_IK.params.residual_tol
    assert result.nearest is None or _finite(result.nearest)


# -- joint PID -------------------------------------------------------------------------------
@st.composite
def pid_states(draw):
    """Finite states, wild values included; the held torque within the limits, as every PID
    output is (the inner loop below also survives non-finite states)."""
    vec = st.lists(FINITE_WILD, min_size=6, max_size=6).map(tuple)
    tau = tuple(draw(st.floats(-lim, lim)) for lim in LIMITS)
    return pid.PIDState(draw(vec), draw(st.one_of(st.none(), vec)), draw(vec), tau)


def test_pid_torque_stays_finite_when_finite_inputs_overflow():
    """Found by the property below in CI: q = 1.8e308 against a held target of -1e300 makes e
    infinite, and e * dt with dt frozen to 0 was NaN; q and qd of 1.8e308 and opposite signs
    make kp e + kd (qd_des - qd) inf - inf. Both must still give a finite torque within limits."""
    held = pid.PIDState(integral=(1e300,) * 6, q_des=(1e300,) * 5 + (-1e300,), tau_g=(1e300,) * 6,
                        tau=(0.0,) * 6)
    q = [1e300] * 5 + [1.797693124862316e308]
    _new, out = pid.step(held, pid.PIDInputs(q, [1e300] * 6, [math.nan] * 6, [], []), pid.PIDParams(), math.nan)
    assert _within(out.tau), out
    _new, out = pid.step(pid.PIDState(), pid.PIDInputs([1.79e308] * 6, [-1.79e308] * 6, [0.0] * 6, [0.0] * 6,
                                                       [0.0] * 6), pid.PIDParams(), 0.002)
    assert _within(out.tau), out


@given(state=pid_states(), q=_vector(WILD), qd=_vector(WILD), q_des=_vector(WILD), qd_des=_vector(WILD),
       tau_g=_vector(WILD), dt=st.one_of(st.just(0.002), WILD))
@RUN
def test_pid_torque_is_finite_and_within_the_limits(state, q, qd, q_des, qd_des, tau_g, dt):
    _new, out = pid.step(state, pid.PIDInputs(q, qd, q_des, qd_des, tau_g), pid.PIDParams(), dt)
    assert _within(out.tau), out


# -- inner loop (IK + PID + hold) ------------------------------------------------------------
INNER = InnerLoop.from_urdf(urdf_text("kong_huang"))
INNER_PARAMS = InnerLoopParams(ReferenceParams.from_surface(0.4))


@st.composite
def inner_states(draw):
    vec = st.lists(WILD, min_size=6, max_size=6).map(tuple)
    pstate = pid.PIDState(draw(vec), draw(st.one_of(st.none(), vec)), draw(vec), draw(vec))
    return InnerLoopState(pstate, draw(st.one_of(st.none(), vec)), 0, 0, draw(st.one_of(st.none(), vec)))


@given(state=st.one_of(st.just(InnerLoopState()), inner_states()), t=WILD, q=_vector(WILD), qd=_vector(WILD),
       delta_x=WILD, hold=st.booleans(), dt=st.one_of(st.just(0.002), WILD))
@RUN
def test_inner_loop_torque_is_finite_and_within_the_limits(state, t, q, qd, delta_x, hold, dt):
    inputs = InnerLoopInputs(t, q, qd, delta_x)
    if hold:
        new, out = INNER.hold(state, inputs, INNER_PARAMS, dt, "test")
    else:
        new, out = INNER.step(state, inputs, INNER_PARAMS, dt)
    assert _within(out.tau), out.tau
    assert _finite(out.p_ref.tolist()) and _finite(out.R_ref.ravel().tolist())


# -- arm simulation step -----------------------------------------------------------------------
SIM = ArmSimulation(PlantParams(environment=EnvironmentParams(k_e=5e4)), SimParams())


@given(q=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), qd=st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
       names=st.one_of(st.just(list(JOINT_NAMES)), st.lists(st.sampled_from(list(JOINT_NAMES) + ["x"]), max_size=7)),
       effort=_vector(WILD))
@settings(max_examples=60, deadline=None, database=None)
def test_sim_step_applies_only_finite_torque_within_the_limits(q, qd, names, effort):
    q0 = [lo + (hi - lo) * (v + 1.0) / 2.0 for v, lo, hi in zip(q, LO, HI)]  # random pose in the ranges
    SIM.state = SIM.plant.initial_state(np.array(q0), SIM.plant_params, qd0=np.array(qd))
    SIM.stop = ProtectiveStop()  # each example starts un-stopped (a random pose may be deep in the wall)
    check = check_torque(names, effort)
    assert len(check.tau) == 6 and _finite(check.tau.tolist())
    assert check.ok == (list(names) == list(JOINT_NAMES) and len(effort) == 6 and _finite(effort))
    out = SIM.advance(check.tau if check.ok else SIM.refuse(check.reason), hold=check.ok)
    assert _finite(out.tau.tolist()), out.tau
    if out.braked:  # a reflex tripped: the brake's torque (gravity held, joints damped), not the command
        assert SIM.stop.engaged and out.stop_reason
    else:
        assert _within(out.tau.tolist()), out.tau
        if not check.ok:
            assert out.tau.tolist() == [0.0] * 6
    for array in (out.q, out.qd, out.wrench, out.tool_position):
        assert _finite(np.asarray(array).ravel().tolist())
