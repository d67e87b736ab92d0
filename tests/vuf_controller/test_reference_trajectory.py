"""Nominal reference x_r(t) and the commanded pose x_r + Δx."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vuf_description.model import PRECONTACT_GAP, START_Y, START_Z, TOOL_ROTATION, start_tool_position
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description import ARM_NAMES, arm, urdf_text
from vuf_controller.reference import ReferenceParams, commanded_pose, reference_pose


def test_starts_at_the_model_start_pose():
    for x_e in (0.3, 0.4, 0.45):
        p, R, v = reference_pose(0.0, ReferenceParams.from_surface(x_e))
        assert np.array_equal(p, start_tool_position(x_e))
        assert p[0] == pytest.approx(x_e - PRECONTACT_GAP, abs=1e-15)
        assert np.array_equal(R, TOOL_ROTATION) and np.array_equal(v, np.zeros(3))
    assert ReferenceParams() == ReferenceParams.from_surface(0.4)


def test_moves_along_plus_y_at_the_speed():
    params = ReferenceParams.from_surface(0.4, speed=0.02)
    p0 = reference_pose(0.0, params)[0]
    for t in (0.002, 1.0, 12.5, 24.9):  # the path ends at 25 s (test below)
        p, R, v = reference_pose(t, params)
        assert np.allclose(p - p0, [0.0, 0.02 * t, 0.0], atol=1e-15, rtol=0)
        assert np.array_equal(v, [0.0, 0.02, 0.0]) and np.array_equal(R, TOOL_ROTATION)
        # v is the time derivative of p (central difference)
        h = 1e-4
        fd = (reference_pose(t + h, params)[0] - reference_pose(t - h, params)[0]) / (2 * h)
        assert np.allclose(fd, v, atol=1e-9)
    assert reference_pose(25.0, params)[0][1] == pytest.approx(START_Y + 0.5)


def test_rests_before_time_zero():
    params = ReferenceParams()
    p, _, v = reference_pose(-1.0, params)
    assert np.array_equal(p, [params.x_start, START_Y, START_Z]) and not v.any()


def test_commanded_pose_shifts_only_x():
    params = ReferenceParams()
    for t, dx in ((0.0, 0.0), (3.0, 0.004), (10.0, -0.01)):
        p_r, R_r, _ = reference_pose(t, params)
        p_c, R_c = commanded_pose(t, dx, params)
        assert np.array_equal(p_c - p_r, [p_c[0] - p_r[0], 0.0, 0.0])
        assert p_c[0] - p_r[0] == pytest.approx(dx, abs=1e-16)
        assert np.array_equal(R_c, R_r)


def test_returned_rotation_cannot_be_modified():
    _, R, _ = reference_pose(1.0, ReferenceParams())
    with pytest.raises(ValueError):
        R[0, 0] = 2.0
    assert TOOL_ROTATION[0, 0] == 1.0


@pytest.mark.parametrize("arm_name", ARM_NAMES)
def test_whole_run_is_reachable_with_continuous_joints(arm_name):
    """25 s at 2 cm/s with the tool pressed 0..2 cm into the default plane, on every arm from
    its start seed (closed form on the Table 2 arm, damped least squares on the UR5e)."""
    params = ReferenceParams()
    ik = make_ik(RobotModel(urdf_text(arm_name)))
    q_prev = None
    for k in range(0, 12501, 25):  # every 50 ms
        t = k * 0.002
        p, R = commanded_pose(t, 0.01 * (1.0 - math.cos(t)), params)  # smooth 0..2 cm
        res = ik.solve(p, R, np.array(arm(arm_name).start.seed) if q_prev is None else q_prev)
        assert res.ok, (t, res.reason)
        if q_prev is not None:
            assert np.abs(np.array(res.q) - q_prev).max() < 0.01  # rad per 50 ms
        q_prev = np.array(res.q)


@pytest.mark.parametrize("field_name, value", [("speed", -0.1), ("x_start", math.nan),
                                               ("z_start", 5.0), ("speed", math.inf)])
def test_params_are_validated_with_names(field_name, value):
    with pytest.raises(ValueError, match=field_name):
        ReferenceParams(**{field_name: value})


def test_params_carry_metadata():
    for f in dataclasses.fields(ReferenceParams):
        assert {"range", "description", "unit"} <= set(f.metadata)


def test_non_finite_time_or_offset_is_refused():
    with pytest.raises(ValueError, match="t="):
        reference_pose(math.nan, ReferenceParams())
    with pytest.raises(ValueError, match="delta_x"):
        commanded_pose(1.0, math.inf, ReferenceParams())


def test_reference_stops_at_the_end_of_its_path_and_holds():
    """Default: 0.5 m at 0.02 m/s, the shipped 25 s runs unchanged; after it, at rest at the end."""
    params = ReferenceParams()
    assert params.t_end == pytest.approx(25.0)
    p, _, v = reference_pose(24.9, params)
    assert p[1] == pytest.approx(params.y_start + 0.02 * 24.9) and v[1] == 0.02
    for t in (25.0, 90.0, 3600.0):
        p, _, v = reference_pose(t, params)
        assert p[1] == pytest.approx(params.y_start + 0.5) and np.all(v == 0.0)
    short = ReferenceParams(length=0.1)
    assert reference_pose(10.0, short)[0][1] == pytest.approx(short.y_start + 0.1)
    assert ReferenceParams(speed=0.0).t_end == math.inf


def test_a_graph_left_running_stays_in_the_workspace():
    """An hour of the default reference is reachable by the IK at every point (the issue's
    'wrist centre 2.6 m from shoulder' after a hand-started graph ran on)."""
    from vuf_arm_sim.simulation import DEFAULT_INITIAL_POSITIONS
    from vuf_controller.robot_model import RobotModel, make_ik
    from vuf_description.urdf import urdf_text

    solve = make_ik(RobotModel(urdf_text("kong_huang"))).solve
    q = DEFAULT_INITIAL_POSITIONS
    for t in np.linspace(0.0, 3600.0, 400):
        p, R, _ = reference_pose(float(t), ReferenceParams())
        result = solve(p + np.array([0.01, 0.0, 0.0]), R, q)
        assert result.ok, (t, result.reason)
        q = result.q
