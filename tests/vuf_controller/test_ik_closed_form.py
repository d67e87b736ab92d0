"""Closed-form IK against Pinocchio's forward kinematics of the URDF (ArmDynamics.tool_pose).

Truth: the tool pose Pinocchio computes from the generated URDF, never our own fk. Poses are
made by forward kinematics of random joint vectors inside the limits, so they are reachable.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vuf_arm_sim.dynamics import ArmDynamics
from vuf_controller import ik
from vuf_controller.robot_model import RobotModel, make_ik
from vuf_description.arms import DEFAULT_ARM
from vuf_description.kong_huang import TABLE2_LINKS, table2_arm
from vuf_description.model import START_Z, TOOL_ROTATION
from vuf_description.urdf import generate_urdf, urdf_text

ARM = DEFAULT_ARM
LO, HI = ARM.lower, ARM.upper
N_POSES = 10_000
TOL = 1e-9  # m and rad


@pytest.fixture(scope="module")
def dyn() -> ArmDynamics:
    return ArmDynamics()


@pytest.fixture(scope="module")
def poses(dyn):
    """(q_true, p, R) for N_POSES seeded random joint vectors inside the limits."""
    rng = np.random.default_rng(20230305)
    q = rng.uniform(LO, HI, size=(N_POSES, 6))
    out = []
    for qi in q:
        p, R = dyn.tool_pose(qi)
        out.append((qi, p, R))
    return out


def pose_error(dyn, q, p, R):
    """(position error m, rotation angle rad) of the Pinocchio FK of q against (p, R)."""
    p2, R2 = dyn.tool_pose(np.asarray(q))
    c = (np.trace(R2.T @ R) - 1.0) / 2.0
    # acos is ill-conditioned at 1: use the skew part for small angles
    skew = R2.T @ R - R.T @ R2
    s = np.linalg.norm([skew[2, 1], skew[0, 2], skew[1, 0]]) / 2.0
    return float(np.linalg.norm(p2 - p)), float(math.atan2(s, c))


def closed_form(arm) -> ik.ArmIK:
    """The IK ik_pid builds from `arm`'s URDF; it must be the closed form."""
    solver = make_ik(RobotModel(generate_urdf(arm)))
    assert isinstance(solver, ik.ArmIK)
    return solver


SOLVER = make_ik(RobotModel(urdf_text("kong_huang")))


def wide_model(deg: float = 180.0):
    return table2_arm(tuple(dataclasses.replace(l, lower_deg=-deg, upper_deg=deg) for l in TABLE2_LINKS))


def test_the_table2_urdf_is_recognised_as_the_spherical_wrist_family():
    assert isinstance(SOLVER, ik.ArmIK)
    z = [0.0] + [l.length for l in TABLE2_LINKS]
    assert SOLVER.geometry.offsets == tuple(z)
    assert SOLVER.geometry.signs == (1.0, -1.0, 1.0, 1.0, -1.0, 1.0)


def test_fk_matches_pinocchio(dyn, poses):
    for q, p, R in poses[:2000]:
        p2, R2 = SOLVER.fk(q)
        assert np.abs(p2 - p).max() < 1e-12 and np.abs(R2 - R).max() < 1e-12


def test_round_trip_on_10000_random_poses(dyn, poses):
    rng = np.random.default_rng(7)
    worst_p = worst_r = 0.0
    for q, p, R in poses:
        q_current = rng.uniform(LO, HI)  # any current joints: selection must not matter here
        res = SOLVER.solve(p, R, q_current)
        assert res.ok, (q, res.reason)
        assert ARM.within_limits(np.array(res.q)), res.q
        e_p, e_r = pose_error(dyn, res.q, p, R)
        worst_p, worst_r = max(worst_p, e_p), max(worst_r, e_r)
        assert res.residual <= 1e-8
    assert worst_p <= TOL and worst_r <= TOL, (worst_p, worst_r)


def test_solve_all_holds_the_generating_joints_and_only_true_solutions(dyn, poses):
    for q, p, R in poses[:3000]:
        sols = SOLVER.solve_all(p, R)
        assert 1 <= len(sols) <= 16
        assert min(np.abs(np.array(s) - q).max() for s in sols) < 1e-6
        for s in sols:
            assert ARM.within_limits(np.array(s))
            e_p, e_r = pose_error(dyn, s, p, R)
            assert e_p <= TOL and e_r <= TOL


def test_eight_distinct_solutions_without_limits(dyn):
    """With every range one full turn, a generic pose has exactly 8 solutions mod 2*pi."""
    solver = closed_form(wide_model())
    rng = np.random.default_rng(3)
    for _ in range(300):
        q = rng.uniform(-math.pi, math.pi, 6)
        p, R = dyn.tool_pose(q)
        sols = solver.solve_all(p, R)
        classes = {tuple(np.round(np.mod(np.array(s) + 1e-7, 2 * math.pi), 5)) for s in sols}
        assert len(classes) == 8
        for s in sols:
            e_p, e_r = pose_error(dyn, s, p, R)
            assert e_p <= TOL and e_r <= TOL


def _select_oracle(sols, q_current, weights):
    """The paper's rule, written out: nearest theta1 first, then weighted joint distance."""
    d1 = min(abs(s[0] - q_current[0]) for s in sols)
    near = [s for s in sols if abs(s[0] - q_current[0]) <= d1 + 1e-9]
    return min(near, key=lambda s: float(np.sum(weights * (np.array(s) - q_current) ** 2)))


def test_selection_is_theta1_first_then_nearest(poses):
    rng = np.random.default_rng(11)
    weights = np.array(ik.IKParams().weights)
    for q, p, R in poses[:2000]:
        q_current = rng.uniform(LO, HI)
        res = SOLVER.solve(p, R, q_current)
        expected = _select_oracle(SOLVER.solve_all(p, R, q_current), q_current, weights)
        assert np.allclose(res.q, expected, atol=1e-12)


def test_near_current_joints_returns_the_same_branch(poses):
    """Starting next to the generating joints, IK returns them (away from singularities)."""
    rng = np.random.default_rng(5)
    for q, p, R in poses[:2000]:
        if abs(math.sin(q[2])) < 0.05 or abs(math.sin(q[4])) < 0.05:
            continue  # branches merge near the elbow / wrist singularity
        res = SOLVER.solve(p, R, q + rng.normal(0.0, 1e-3, 6))
        assert np.abs(np.array(res.q) - q).max() < 1e-6


def _smooth_path(rng, n: int):
    """A random smooth joint path kept away from the elbow, wrist and shoulder singularities."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    centre = np.array([0.2, -0.3, 1.7, 0.3, -0.9, 0.5])
    amp = np.array([1.0, 0.3, 0.5, 1.0, 0.5, 3.0])
    freq = rng.uniform(0.5, 1.5, 6)
    phase = rng.uniform(0.0, 2 * math.pi, 6)
    return centre + amp * np.sin(2 * math.pi * freq * t + phase)


def test_continuous_on_a_random_smooth_joint_path(dyn):
    rng = np.random.default_rng(17)
    for _ in range(3):
        path = _smooth_path(rng, 2000)
        assert all(ARM.within_limits(q) for q in path)
        step_true = np.abs(np.diff(path, axis=0)).max()
        q_prev = path[0]
        for q in path[1:]:
            p, R = dyn.tool_pose(q)
            res = SOLVER.solve(p, R, q_prev)
            assert res.ok
            assert np.abs(np.array(res.q) - q_prev).max() <= 1.5 * step_true
            assert np.abs(np.array(res.q) - q).max() < 1e-6  # it follows the path itself
            q_prev = np.array(res.q)


def _follow_line(x: float, z: float, ys: np.ndarray):
    """IK along y at fixed x, z in TOOL_ROTATION; returns the joint trajectory."""
    q_prev = np.array(SOLVER.solve([x, ys[0], z], TOOL_ROTATION, np.zeros(6)).q)
    out = []
    for y in ys:
        res = SOLVER.solve([x, y, z], TOOL_ROTATION, q_prev)
        assert res.ok, (x, y, res.reason)
        out.append(res.q)
        q_prev = np.array(res.q)
    return np.array(out)


def _surface_x(surface: str, y: float) -> float:
    """x_e(y) of the shipped scenarios (vuf_bringup/scenarios/*.yaml, DESIGN §4)."""
    from vuf_arm_sim.environment import EnvironmentParams, surface_x
    kwargs = {"plane": {}, "incline": {"slope": -0.25714},
              "sine": {"amplitude": 0.01, "wavelength": 0.2}}[surface]
    return surface_x(EnvironmentParams(surface=surface, x_e=0.4, **kwargs), y, 0.0)[0]


@pytest.mark.parametrize("surface", ["plane", "incline", "sine"])
def test_task_path_of_every_shipped_surface_is_reachable_and_continuous(dyn, surface):
    """Tool 2 cm short of to 2 cm into the surface, y from -0.25 to 0.25 m at START_Z."""
    ys = np.linspace(-0.25, 0.25, 501)  # 1 mm steps
    for dx in (-0.02, 0.0, 0.02):
        q_prev = np.array(SOLVER.solve([_surface_x(surface, ys[0]) + dx, ys[0], START_Z],
                                   TOOL_ROTATION, np.zeros(6)).q)
        for y in ys:
            p = np.array([_surface_x(surface, y) + dx, y, START_Z])
            res = SOLVER.solve(p, TOOL_ROTATION, q_prev)
            assert res.ok, (surface, p, res.reason)
            assert np.abs(np.array(res.q) - q_prev).max() < 0.02  # rad per mm of path
            e_p, e_r = pose_error(dyn, res.q, p, TOOL_ROTATION)
            assert e_p <= TOL and e_r <= TOL
            q_prev = np.array(res.q)


def test_task_rectangle_is_reachable_and_continuous():
    """x in [0.27, 0.42] m, y in [-0.25, 0.25] m at START_Z: every point, continuous along y.

    Below x = 0.266 m near y = 0 joint 2 would pass its +45 deg limit (see the next test).
    """
    ys = np.linspace(-0.25, 0.25, 251)
    for x in np.linspace(0.27, 0.42, 16):
        qs = _follow_line(x, START_Z, ys)
        assert np.abs(np.diff(qs, axis=0)).max() < 0.03
        assert all(ARM.within_limits(q) for q in qs)


def test_corner_beyond_joint2_limit_is_reported(dyn):
    """(0.25, 0, START_Z) needs theta2 = 49.5 deg > 45 deg: the IK says so and holds q."""
    p = np.array([0.25, 0.0, START_Z])
    q_now = np.array([0.0, 0.5, 2.4, 0.0, -1.4, 0.0])
    res = SOLVER.solve(p, TOOL_ROTATION, q_now)
    assert not res.ok and "outside joint limits" in res.reason
    assert np.array_equal(res.q, q_now) and res.nearest is None
    unlimited = closed_form(wide_model()).solve_all(p, TOOL_ROTATION)
    assert len(unlimited) >= 8
    failing = [[j for j in range(6) if not _in_range_mod(s[j], LO[j], HI[j])] for s in unlimited]
    assert all(f for f in failing)  # none fits the real ranges ...
    assert [1] in failing  # ... and one misses only joint 2's
    for s, f in zip(unlimited, failing):
        if f == [1]:
            assert math.degrees(s[1]) == pytest.approx(49.5, abs=0.1)
        e_p, e_r = pose_error(dyn, s, p, TOOL_ROTATION)
        assert e_p <= TOL and e_r <= TOL


def _in_range_mod(a: float, lo: float, hi: float) -> bool:
    """Some a + 2*pi*k lies in [lo, hi]."""
    return lo + (a - lo) % (2 * math.pi) <= hi


def test_wrist_singularity_keeps_theta4(dyn):
    q = np.array([0.3, -0.4, 1.8, 0.0, 0.0, 0.7])  # theta5 = 0: theta4, theta6 share an axis
    p, R = dyn.tool_pose(q)
    for q4_now in (-1.0, 0.2, 1.5):
        q_now = np.array([0.3, -0.4, 1.8, q4_now, 0.0, 0.7])
        res = SOLVER.solve(p, R, q_now)
        assert res.ok
        assert res.q[3] == pytest.approx(q4_now, abs=1e-12)
        e_p, e_r = pose_error(dyn, res.q, p, R)
        assert e_p <= TOL and e_r <= TOL


def test_shoulder_singularity_keeps_theta1(dyn):
    """Wrist centre on the base axis (elbow bent): theta1 is free and keeps its value."""
    s2, s3 = TABLE2_LINKS[1].axis[1], TABLE2_LINKS[2].axis[1]
    l2, d = TABLE2_LINKS[1].length, TABLE2_LINKS[2].length + TABLE2_LINKS[3].length
    a3 = 1.2
    a2 = -math.atan2(d * math.sin(a3), l2 + d * math.cos(a3))  # W straight above the shoulder
    q = np.array([0.0, a2 / s2, a3 / s3, 0.4, 0.8, -0.3])
    assert ARM.within_limits(q)
    p, R = dyn.tool_pose(q)
    for q1_now in (-0.9, 0.5):
        res = SOLVER.solve(p, R, np.array([q1_now, *q[1:]]))
        assert res.ok
        assert res.q[0] == pytest.approx(q1_now, abs=1e-12)
        e_p, e_r = pose_error(dyn, res.q, p, R)
        assert e_p <= TOL and e_r <= TOL


def test_unreachable_target_reports_distance_and_nearest_point(dyn):
    q_now = np.array([0.1, -0.2, 1.5, 0.0, -0.8, 0.0])
    p = np.array([0.9, 0.1, 0.5])
    res = SOLVER.solve(p, TOOL_ROTATION, q_now)
    assert not res.ok and np.array_equal(res.q, q_now) and res.residual == math.inf
    shoulder = np.array([0.0, 0.0, TABLE2_LINKS[0].length])
    w = p - (TABLE2_LINKS[4].length + TABLE2_LINKS[5].length) * TOOL_ROTATION[:, 2]
    rho = np.linalg.norm(w - shoulder)
    assert res.reason == (f"unreachable: wrist centre {rho:.3g} m from shoulder > "
                          f"{TABLE2_LINKS[1].length + TABLE2_LINKS[2].length + TABLE2_LINKS[3].length:.3g} m")
    nearest = np.array(res.nearest)
    assert np.allclose(nearest, SOLVER.nearest_reachable(p, TOOL_ROTATION), atol=1e-15)
    w_n = nearest - (TABLE2_LINKS[4].length + TABLE2_LINKS[5].length) * TOOL_ROTATION[:, 2]
    assert np.linalg.norm(w_n - shoulder) == pytest.approx(0.85, abs=1e-12)
    # on the ray from the shoulder through the unreachable wrist centre
    assert np.allclose(np.cross(w_n - shoulder, w - shoulder), 0.0, atol=1e-12)
    assert not SOLVER.solve(nearest, TOOL_ROTATION, q_now).reason.startswith("unreachable")
    inside = np.array([0.35, 0.0, 0.1])
    assert np.array_equal(SOLVER.nearest_reachable(inside, TOOL_ROTATION), inside)


def test_too_close_target_is_unreachable():
    p = np.array([0.0, 0.0, TABLE2_LINKS[0].length + 0.05 - 0.36])  # tool down: W 5 cm above shoulder
    res = SOLVER.solve(p, np.diag([1.0, -1.0, -1.0]), np.zeros(6))
    assert not res.ok and res.reason.startswith("unreachable: wrist centre 0.05 m") \
        and "< 0.17 m" in res.reason


@pytest.mark.parametrize("bad", [
    (np.array([np.nan, 0.0, 0.1]), TOOL_ROTATION, "non-finite target"),
    (np.array([0.3, np.inf, 0.1]), TOOL_ROTATION, "non-finite target"),
    (np.array([0.3, 0.0, 0.1]), np.full((3, 3), np.nan), "non-finite target"),
    (np.array([0.3, 0.0]), TOOL_ROTATION, "3-vector"),
    (np.array([0.3, 0.0, 0.1]), np.eye(4), "3x3"),
])
def test_bad_targets_return_current_joints(bad):
    p, R, reason = bad
    q_now = np.array([0.1, 0.2, 1.5, 0.0, -0.8, 0.3])
    res = SOLVER.solve(p, R, q_now)
    assert not res.ok and reason in res.reason
    assert np.array_equal(res.q, q_now) and all(math.isfinite(v) for v in res.q)


def test_non_finite_current_joints_give_finite_q():
    res = SOLVER.solve([0.35, 0.0, 0.1], TOOL_ROTATION, [np.nan, 0.0, np.inf, 0.0, 0.0, 0.0])
    assert not res.ok and "current joints" in res.reason
    assert all(math.isfinite(v) for v in res.q) and ARM.within_limits(np.array(res.q))


def test_non_rotation_matrix_fails_on_residual():
    R = TOOL_ROTATION * 1.1
    res = SOLVER.solve([0.35, 0.0, 0.1], R, np.zeros(6))
    assert not res.ok and "residual" in res.reason


def test_params_are_validated_with_names():
    with pytest.raises(ValueError, match="wrist_singular_tol"):
        ik.IKParams(wrist_singular_tol=-1.0)
    with pytest.raises(ValueError, match="weights"):
        ik.IKParams(weights=(1.0,) * 5)
    for f in dataclasses.fields(ik.IKParams):
        assert {"range", "description", "unit"} <= set(f.metadata)


def test_a_model_outside_its_family_gets_damped_least_squares():
    links = list(TABLE2_LINKS)
    links[1] = dataclasses.replace(links[1], axis=(1.0, 0.0, 0.0))
    robot = RobotModel(generate_urdf(table2_arm(tuple(links))))
    assert robot.wrist is None and "joint2 axis" in robot.wrist_reason
    assert not make_ik(robot).closed_form


def test_sign_conventions_follow_the_model(dyn):
    """An arm with every y axis flipped is solved as well (checked with its own URDF)."""
    links = [dataclasses.replace(l, axis=tuple(-a for a in l.axis)) if l.axis[1] else l
             for l in TABLE2_LINKS]
    flipped = table2_arm(tuple(links))
    solver = closed_form(flipped)
    dyn_f = ArmDynamics(flipped)
    rng = np.random.default_rng(23)
    for _ in range(300):
        q = rng.uniform(flipped.lower, flipped.upper)
        p, R = dyn_f.tool_pose(q)
        res = solver.solve(p, R, rng.uniform(flipped.lower, flipped.upper))
        assert res.ok
        e_p, e_r = pose_error(dyn_f, res.q, p, R)
        assert e_p <= TOL and e_r <= TOL
        assert min(np.abs(np.array(s) - q).max() for s in solver.solve_all(p, R)) < 1e-6
