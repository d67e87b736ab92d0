"""The inner loop on every shipped arm, built from the URDF text alone: which IK it takes, the
damped-least-squares IK against Pinocchio's FK of the simulator's own model, gravity
feed-forward against the plant's, and free-space tracking on the simulated plant."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from vuf_arm_sim.dynamics import ArmDynamics
from vuf_arm_sim.environment import EnvironmentParams
from vuf_arm_sim.plant import PlantParams
from vuf_arm_sim.simulation import ArmSimulation, SimParams
from vuf_bringup import scenario as scenarios
from vuf_bringup.orchestrator import initial_positions
from vuf_controller.ik import ArmIK, IKParams
from vuf_controller.ik_dls import DLSIK
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description import ARM_NAMES, arm, urdf_text
from vuf_description.model import TOOL_ROTATION


def rotation_angle(R1, R2) -> float:
    c = (np.trace(R1.T @ R2) - 1.0) / 2.0
    skew = R1.T @ R2 - R2.T @ R1
    return math.atan2(np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]]) / 2.0, c)


def test_the_ik_follows_the_geometry_not_the_name():
    kong = RobotModel(urdf_text("kong_huang"))
    ur = RobotModel(urdf_text("ur5e"))
    assert isinstance(make_ik(kong), ArmIK) and kong.wrist_reason == ""
    assert isinstance(make_ik(ur), DLSIK) and ur.wrist is None
    assert "not a pure z offset" in ur.wrist_reason
    # the same Table 2 geometry under another robot name is still the closed form
    renamed = urdf_text("kong_huang").replace('<robot name="kong_huang">', '<robot name="my_arm">')
    assert isinstance(make_ik(RobotModel(renamed)), ArmIK)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_dls_fk_of_ik_on_random_reachable_poses(name):
    """Poses by FK of random joints away from singularities (smallest singular value of the tool
    Jacobian >= 0.01), seeds 0.1 rad away (a control step is far closer; from 0.3 rad ~0.6 % of
    them end in a local minimum, measured): the DLS solution reaches the pose to <= 1e-6 m and
    rad by the simulator's own Pinocchio model. Any URDF gets this IK, the Table 2 arm too."""
    truth = ArmDynamics(arm(name))
    solver = DLSIK(RobotModel(urdf_text(name)))
    rng = np.random.default_rng(5)
    lo, hi = arm(name).lower, arm(name).upper
    worst_p = worst_r = 0.0
    n = 0
    for _ in range(600):
        q = rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        seed = q + rng.uniform(-0.1, 0.1, 6)
        if np.linalg.svd(truth.tool_jacobian(q))[1].min() < 0.01:
            continue
        n += 1
        p, R = truth.tool_pose(q)
        res = solver.solve(p, R, seed)
        assert res.ok, res.reason
        p2, R2 = truth.tool_pose(np.array(res.q))
        worst_p, worst_r = max(worst_p, np.linalg.norm(p2 - p)), max(worst_r, rotation_angle(R2, R))
        assert arm(name).within_limits(np.array(res.q))
    assert n > 400
    assert worst_p <= 1e-6 and worst_r <= 1e-6, (worst_p, worst_r)
    assert worst_p <= IKParams().residual_tol  # what ik_pid accepts; measured ~1e-15


def test_dls_reports_an_unreachable_target_with_the_nearest_point():
    solver = DLSIK(RobotModel(urdf_text("ur5e")))
    q_now = np.array(arm("ur5e").start.seed)
    res = solver.solve(np.array([1.5, 0.0, 0.1]), TOOL_ROTATION, q_now)  # reach is ~0.9 m
    assert not res.ok and "damped least squares" in res.reason
    assert np.array_equal(res.q, q_now)
    assert res.nearest is not None and 0.5 < res.nearest[0] < 1.0
    again = solver.solve(np.array(res.nearest), TOOL_ROTATION, q_now)
    assert again.residual < res.residual  # the nearest point is closer to what the arm reaches
    for bad in ([math.nan, 0.0, 0.0], [0.1, 0.2]):
        assert not solver.solve(bad, TOOL_ROTATION, q_now).ok


@pytest.mark.parametrize("name", ARM_NAMES)
def test_gravity_feedforward_is_the_plants_gravity(name):
    robot, plant = RobotModel(urdf_text(name)), ArmDynamics(arm(name))
    for q in np.random.default_rng(1).uniform(-3.0, 3.0, (50, 6)):
        np.testing.assert_allclose(robot.gravity(q), plant.gravity(q), rtol=0, atol=1e-12)
        p, R = robot.frame_pose(q, "tool0")
        np.testing.assert_allclose(p, plant.tool_pose(q)[0], atol=1e-14)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_free_space_tracking_within_1_mm(name):
    """2 s along +y at 2 cm/s with the surface out of reach: after 0.5 s the tool (the plant's
    Pinocchio FK) stays within 1 mm of the reference of the step before."""
    sc = scenarios.load("plane", [f"plant.arm={name}", "environment.x_e=0.6"], duration=2.0)
    sc_start = scenarios.load("plane", [f"plant.arm={name}"])  # the start pose of the x_e = 0.4 task
    sim = ArmSimulation(PlantParams(arm=name, environment=EnvironmentParams(x_e=0.6)),
                        SimParams(duration=2.0, initial_positions=tuple(initial_positions(sc_start))))
    loop = InnerLoop.from_urdf(urdf_text(name))
    params = InnerLoopParams(sc_start.reference_params(), sc.pid, sc.ik)
    state, worst, prev_ref = InnerLoopState(), 0.0, None
    while not sim.finished:
        t = sim.t_ns * 1e-9
        if prev_ref is not None and t >= 0.5:
            worst = max(worst, float(np.linalg.norm(sim.output.tool_position - prev_ref)))
        state, out = loop.step(state, InnerLoopInputs(t, sim.output.q, sim.output.qd, 0.0), params, 0.002)
        assert out.ik_ok, out.ik_reason
        prev_ref = out.p_ref
        sim.advance(np.array(out.tau))
    assert sim.stop.count == 0 and worst <= 1e-3, f"{name}: {worst * 1e3:.3f} mm"


_NO_JIT = """
import json, sys
import numpy as np
from vuf_controller.inner_loop import InnerLoop, InnerLoopInputs, InnerLoopParams, InnerLoopState
from vuf_description import urdf_text
out = {}
for name in ("kong_huang", "ur5e"):
    loop, params, state = InnerLoop.from_urdf(urdf_text(name)), InnerLoopParams(), InnerLoopState()
    q, taus = np.zeros(6), []
    for k, dx in enumerate((0.0, 0.001, 10.0, 0.002)):  # 10 m: the clamped target
        state, o = loop.step(state, InnerLoopInputs(0.002 * k, q, np.full(6, 0.01), dx), params, 0.002)
        taus.append(list(o.tau) + list(o.q_des))
        q = np.array(o.q_des) + 1e-4
    out[name] = taus
print(json.dumps(out))
"""


def _inner_steps(jit: bool):
    env = dict(os.environ, NUMBA_DISABLE_JIT="0" if jit else "1")
    run = subprocess.run([sys.executable, "-c", _NO_JIT], env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_the_kernels_run_as_python_with_numba_disabled():
    """NUMBA_DISABLE_JIT=1 runs the same source as plain Python (DESIGN §10): the inner loop
    (closed form, DLS, clamp, G(q), PID) gives the compiled torques and targets."""
    compiled, python = _inner_steps(True), _inner_steps(False)
    for name in compiled:
        np.testing.assert_allclose(python[name], compiled[name], rtol=0, atol=1e-12)  # measured: identical
