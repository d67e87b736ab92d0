"""The protective stop (vuf_arm_sim.protective_stop): the latch, the brake's physics and the
force bound it gives (issue 17), on the plant alone, on ArmSimulation and through the core
backend with a deliberately unstable controller on a stiff wall."""
import json

import numpy as np
import pytest

from vuf_arm_sim import protective_stop as stops
from vuf_arm_sim.environment import EnvironmentParams
from vuf_arm_sim.plant import Plant, PlantParams
from vuf_arm_sim.protective_stop import REFLEX_RATIO, ProtectiveStop, StopGuard
from vuf_arm_sim.simulation import DEFAULT_INITIAL_POSITIONS, ArmSimulation, SimParams
from vuf_controller.safety import SafetyParams

DT = 0.002
NO_SPEED_LIMIT = (1e9,) * 6


@pytest.fixture(scope="module")
def plant():
    return Plant()


def test_default_reflex_is_1_2_times_the_controllers_default_f_max():
    assert SimParams().force_reflex == pytest.approx(REFLEX_RATIO * SafetyParams().f_max)
    assert REFLEX_RATIO == 1.2


def test_latch_keeps_the_first_reason_and_counts_engagements():
    stop = stops.engage(ProtectiveStop(), "first", 1.0)
    assert stop.engaged and stop.reason == "first" and stop.t == 1.0 and stop.count == 1
    assert stops.engage(stop, "second", 2.0) is stop
    guard = StopGuard(True, 60.0, (3.0,) * 6, 1e-3)
    refused, ok, message = stops.reset(stop, 61.0, [0.0] * 6, guard)
    assert not ok and refused.engaged and "still above force_reflex" in message
    refused, ok, message = stops.reset(stop, 10.0, [0.0, 3.5, 0, 0, 0, 0], guard)
    assert not ok and refused.engaged and "joint2" in message
    cleared, ok, message = stops.reset(stop, 10.0, [0.0] * 6, guard)
    assert ok and not cleared.engaged and cleared.count == 1 and "was: first" in message
    assert stops.engage(cleared, "again", 3.0).count == 2


def _push(plant, k_e, push, guard_on, steps=1500):
    """A drive pressing the tool along +x with `push` N (gravity held) into a wall 5 mm ahead:
    (peak force, tool speed along +x at the start of the period in which the reflex tripped)."""
    params = PlantParams(environment=EnvironmentParams(k_e=k_e))
    dyn = plant.dynamics
    state = plant.initial_state(np.array(DEFAULT_INITIAL_POSITIONS), params)
    braked, peak, v_trip = False, 0.0, None
    for _ in range(steps):
        J = dyn.tool_jacobian(state.q)
        tau = dyn.gravity(state.q) + push * J[0]
        v = float(J[0] @ state.qd)
        guard = StopGuard(braked, 60.0, NO_SPEED_LIMIT, 1e-3) if guard_on else None
        state, out = plant.step(state, tau, params, DT, guard)
        peak = max(peak, out.f)
        if out.stop_reason:
            assert not braked and out.stop_reason.startswith("force reflex")
            braked, v_trip = True, v
    return peak, v_trip, state


@pytest.mark.parametrize("k_e, push", [(1e4, 80.0), (5e4, 20.0), (5e4, 300.0)])
def test_force_reflex_bounds_the_peak_to_one_periods_gain(plant, k_e, push):
    """peak <= force_reflex + k_e * v * dt, v the tool's normal speed when the reflex trips
    (the docstring's argument); without the stop the same push goes far beyond."""
    peak, v_trip, state = _push(plant, k_e, push, True)
    assert v_trip is not None and v_trip > 0.0
    assert peak <= 60.0 + k_e * v_trip * DT, (peak, v_trip)
    assert np.max(np.abs(state.qd)) < 1e-3  # braked to rest
    unguarded, _, _ = _push(plant, k_e, push, False)
    assert unguarded > 60.0 + k_e * v_trip * DT


def test_brake_never_adds_energy(plant):
    """Braked, kinetic + contact energy only falls (the drive does no positive work)."""
    env = EnvironmentParams(k_e=5e4, x_e=0.38)  # the tool starts 15 mm inside: 750 N stored
    params = PlantParams(environment=env, friction=False)
    rng = np.random.default_rng(3)
    state = plant.initial_state(np.array(DEFAULT_INITIAL_POSITIONS), params, qd0=rng.normal(0.0, 0.5, 6))
    guard = StopGuard(True, 60.0, NO_SPEED_LIMIT, 1e-3)
    dyn = plant.dynamics

    def energy(s):
        x = dyn.tool_pose(s.q)[0][0]
        return dyn.kinetic_energy(s.q, s.qd) + 0.5 * env.k_e * max(x - env.x_e, 0.0) ** 2

    e = [energy(state)]
    for _ in range(500):
        state, out = plant.step(state, np.zeros(6), params, DT, guard)
        assert out.braked and not out.stop_reason
        e.append(energy(state))
    assert np.all(np.diff(e) <= 1e-9 * e[0]), max(np.diff(e))
    assert e[-1] < 0.05 * e[0]  # released along the normal, not held pressed


def test_simulation_latches_and_ignores_commands_until_reset():
    sim = ArmSimulation(PlantParams(environment=EnvironmentParams(x_e=0.9)),
                        SimParams(initial_positions=DEFAULT_INITIAL_POSITIONS, force_reflex=60.0))
    g = sim.plant.dynamics.gravity
    sim.advance(g(sim.output.q))
    assert not sim.stop.engaged and not sim.output.braked
    sim.engage(stops.timeout_reason(0.02, 0.01))
    throw = np.array([150.0, 150.0, 100.0, 30.0, 30.0, 30.0])
    for _ in range(200):  # a torque that would throw the arm is ignored while stopped
        sim.advance(throw)
        assert sim.output.braked
    assert np.max(np.abs(sim.output.qd)) < 1e-3
    assert sim.stop.reason.startswith("command timeout") and sim.stop.count == 1
    ok, message = sim.reset_stop()
    assert ok, message
    sim.advance(g(sim.output.q))
    assert not sim.output.braked and not sim.stop.engaged


def test_core_run_with_an_unstable_impedance_on_a_stiff_wall_is_stopped(tmp_path):
    """An undamped impedance (d = 5 N·s/m, ζ ≈ 0.008 on k_e = 5e4 N/m) rings into the wall:
    the reflex stops it at <= 1.2 f_max + one period's gain at the tool's fastest approach, and
    the run reports the stop and fails."""
    from vuf_bringup import scenario as scenarios
    from vuf_bringup.runner import run_scenario, summary

    sc = scenarios.load("plane", ["environment.k_e=50000.0", "controller.strategy=constant", "controller.d=5.0"],
                        duration=0.5)
    outcome = run_scenario(sc, "core", tmp_path / "run", figures=False)
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["protective_stops"] == 1 and m["failed"] and m["protective_stop_reason"].startswith("force reflex")
    s = outcome.series
    x = s["ee_x"]
    v_in = np.max(np.diff(x)) / sc.run.dt  # fastest approach toward the wall in the run
    f_max = SafetyParams().f_max
    assert m["force"]["peak_force_N"] <= 1.2 * f_max + sc.environment.k_e * v_in * sc.run.dt, (m["force"]["peak_force_N"], v_in)
    assert "PROTECTIVE STOPS      1" in summary(outcome) and "RUN FAILED" in summary(outcome)


def test_brake_before_the_first_command_holds_without_a_stop():
    """Real time before the first command: held by the brake, nothing latched or counted."""
    sim = ArmSimulation(PlantParams(environment=EnvironmentParams(x_e=0.9)),
                        SimParams(initial_positions=DEFAULT_INITIAL_POSITIONS))
    q0 = sim.output.q.copy()
    for _ in range(500):  # 1 s with no command at all: an unbraked arm would fall
        sim.advance(None, brake=True)
        assert sim.output.braked
    assert not sim.stop.engaged and sim.stop.count == 0
    assert np.max(np.abs(sim.output.q - q0)) < 1e-6
