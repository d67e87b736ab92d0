"""Per-arm scenario defaults (vuf_bringup/arms/<arm>.yaml): the UR5e's PID gains are pid.py's
rule applied to the UR5e URDF's inertia over the task path, recomputed here with Pinocchio's
CRBA; a scenario's own values win; the Table 2 arm keeps the dataclass defaults."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from vuf_bringup import scenario as scenarios
from vuf_controller import pid
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description import arm, urdf_text
from vuf_description.model import START_Y, START_Z, TOOL_ROTATION


def nominal_inertia(name: str) -> np.ndarray:
    """sqrt(max_q M_ii * max_q 1/(M^-1)_ii) over the task path (x 0.395..0.41 m, y +-0.25 m)."""
    robot = RobotModel(urdf_text(name))
    ik = make_ik(robot)
    q = np.array(arm(name).start.seed)
    diag, eff = [], []
    for y in np.linspace(START_Y, -START_Y, 11):
        for x in (0.395, 0.41):
            res = ik.solve(np.array([x, y, START_Z]), TOOL_ROTATION, q)
            assert res.ok, res.reason
            q = np.array(res.q)
            M = pin.crba(robot.model, robot.data, q)
            M = np.triu(M) + np.triu(M, 1).T
            diag.append(np.diag(M))
            eff.append(1.0 / np.diag(np.linalg.inv(M)))
    return np.sqrt(np.max(diag, axis=0) * np.max(eff, axis=0))


def test_ur5e_gains_follow_the_rule_on_its_urdf():
    J = nominal_inertia("ur5e")[:5]
    sc = scenarios.load("plane", ["plant.arm=ur5e"])
    kp, ki, kd = (np.array(v[:5]) for v in (sc.pid.kp, sc.pid.ki, sc.pid.kd))
    # the file's J are rounded to two significant digits
    np.testing.assert_allclose(kp, J * pid.OMEGA ** 2, rtol=0.05)
    np.testing.assert_allclose(kd, 2 * pid.ZETA * J * pid.OMEGA, rtol=0.05)
    np.testing.assert_allclose(ki, kp * pid.INTEGRAL_ZERO, rtol=1e-12)
    assert (sc.pid.kp[5], sc.pid.ki[5], sc.pid.kd[5]) == pid.J6_GAINS
    assert sc.pid.effort_limit == tuple(arm("ur5e").effort_limits)
    # why the Table 2 gains are not used: their joint-5 derivative gain on the UR5e wrist is
    # past the sampled loop's stability bound kd*dt/J < 2
    assert pid.PIDParams().kd[4] * 0.002 / nominal_inertia("ur5e")[4] > 2.0


def test_table2_arm_keeps_the_dataclass_defaults():
    assert scenarios.load("plane").pid == pid.PIDParams()
    assert scenarios.arm_defaults("kong_huang") == {}


def test_a_scenario_value_wins_over_the_arm_default():
    sc = scenarios.load("plane", ["plant.arm=ur5e", "pid.kd=[1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"])
    assert sc.pid.kd == (1.0,) * 6
    assert sc.pid.kp == tuple(scenarios.arm_defaults("ur5e")["pid"]["kp"])


def test_an_unknown_arm_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match=r"plant.arm = 'ur10' is not one of \['kong_huang', 'ur5e'\]"):
        scenarios.load("plane", ["plant.arm=ur10"])


def test_the_start_pose_of_every_shipped_scenario_is_solved_on_the_ur5e():
    from vuf_bringup.orchestrator import initial_positions

    for name in scenarios.shipped():
        sc = scenarios.load(name, ["plant.arm=ur5e"])
        q = np.array(initial_positions(sc))
        p, _R = RobotModel(urdf_text("ur5e")).tool_pose(q)
        assert np.linalg.norm(p - [sc.environment.x_e - sc.task.gap, sc.task.y_start, sc.task.z_start]) < 1e-9
        assert np.abs(q - arm("ur5e").start.seed).max() < math.pi / 2  # the seed's branch
