"""ArmDynamics of every shipped arm against independent truths: M(q) and G(q) from the
description's geometry (Lagrangian sums over the bodies), the RNEA∘ABA identity, finite
differences of the pose and of the potential energy, energy sums."""
from __future__ import annotations

import numpy as np
import pytest

from arm_sim_reference import lagrangian_terms
from vuf_arm_sim.dynamics import ArmDynamics
from vuf_description import ARM_NAMES, DEFAULT_ARM, arm as arm_by_name

RNG_SEED = 20230305
DYNAMICS = {name: ArmDynamics(arm_by_name(name)) for name in ARM_NAMES}
DYN = DYNAMICS["kong_huang"]


@pytest.fixture(params=ARM_NAMES)
def dyn(request) -> ArmDynamics:
    return DYNAMICS[request.param]


def _random_states(n: int, seed: int = RNG_SEED, arm=DEFAULT_ARM):
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.lower, arm.upper, (n, 6))
    qd = rng.normal(0.0, 2.0, (n, 6))
    tau = rng.normal(0.0, 20.0, (n, 6))
    return q, qd, tau


def test_mass_matrix_and_gravity_equal_the_lagrangian_sums(dyn):
    for q, _, _ in zip(*_random_states(200, seed=9, arm=dyn.arm)):
        M_ref, G_ref = lagrangian_terms(q, dyn.arm)
        np.testing.assert_allclose(dyn.mass_matrix(q), M_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(dyn.gravity(q), G_ref, rtol=0, atol=1e-10)
        qdd = np.random.default_rng(2).normal(size=6)
        np.testing.assert_allclose(dyn.rnea(q, np.zeros(6), qdd), M_ref @ qdd + G_ref, rtol=0, atol=1e-10)


def test_rnea_inverts_aba_on_1000_random_states(dyn):
    worst = 0.0
    for q, qd, tau in zip(*_random_states(1000, arm=dyn.arm)):
        qdd = dyn.aba(q, qd, tau)
        worst = max(worst, float(np.max(np.abs(dyn.rnea(q, qd, qdd) - tau))))
    assert worst < 1e-10


def test_mass_matrix_is_symmetric_positive_and_consistent_with_rnea(dyn):
    DYN = dyn
    for q, qd, _ in zip(*_random_states(50, seed=3, arm=dyn.arm)):
        M = DYN.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
        nle = DYN.nonlinear_effects(q, qd)
        qdd = np.random.default_rng(1).normal(size=6)
        np.testing.assert_allclose(M @ qdd + nle, DYN.rnea(q, qd, qdd), atol=1e-10)
        np.testing.assert_allclose(DYN.gravity(q), DYN.rnea(q, np.zeros(6), np.zeros(6)), atol=1e-12)


def test_kinetic_energy_is_the_mass_matrix_quadratic_form(dyn):
    DYN = dyn
    for q, qd, _ in zip(*_random_states(50, seed=4, arm=dyn.arm)):
        assert DYN.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ DYN.mass_matrix(q) @ qd, rel=1e-12)


def _com_heights(q: np.ndarray, arm) -> np.ndarray:
    """Centre-of-mass height of each body by chaining the description's origins and axes."""
    from arm_sim_reference import body_frames

    return np.array([(o + R @ np.asarray(body.com_xyz))[2]
                     for (o, _z, R), body in zip(body_frames(q, arm), arm.bodies)])


def test_potential_energy_is_sum_of_m_g_h_and_its_gradient_is_gravity(dyn):
    masses = dyn.arm.masses
    g = -dyn.arm.gravity[2]
    for q, _, _ in zip(*_random_states(30, seed=5, arm=dyn.arm)):
        assert dyn.potential_energy(q) == pytest.approx(g * masses @ _com_heights(q, dyn.arm), rel=1e-12, abs=1e-12)
        eps = 1e-6
        grad = np.array([(dyn.potential_energy(q + eps * e) - dyn.potential_energy(q - eps * e)) / (2 * eps)
                         for e in np.eye(6)])
        np.testing.assert_allclose(dyn.gravity(q), grad, atol=1e-7)


def test_tool_jacobian_matches_finite_differences_of_the_pose(dyn):
    import pinocchio as pin

    DYN = dyn
    for q, _, _ in zip(*_random_states(20, seed=6, arm=dyn.arm)):
        J = DYN.tool_jacobian(q)
        p0, R0 = DYN.tool_pose(q)
        eps = 1e-7
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            p1, R1 = DYN.tool_pose(q + dq)
            p2, R2 = DYN.tool_pose(q - dq)
            np.testing.assert_allclose(J[:3, j], (p1 - p2) / (2 * eps), atol=1e-7)
            omega = (pin.log3(R1 @ R0.T) - pin.log3(R2 @ R0.T)) / (2 * eps)  # world-aligned
            np.testing.assert_allclose(J[3:, j], omega, atol=1e-7)
        qd = np.random.default_rng(2).normal(size=6)
        np.testing.assert_allclose(DYN.tool_velocity(q, qd), J @ qd, atol=1e-14)


def test_gravity_follows_the_model():
    from dataclasses import replace

    weightless = ArmDynamics(replace(DEFAULT_ARM, gravity=(0.0, 0.0, 0.0)))
    q = np.array([0.3, -0.8, 1.9, 0.4, 1.2, -0.5])
    np.testing.assert_array_equal(weightless.gravity(q), np.zeros(6))
    assert weightless.potential_energy(q) == 0.0
    assert np.abs(DYN.gravity(q)).max() > 1.0


def test_returned_arrays_are_copies_and_shapes_are_checked():
    q = np.zeros(6)
    p, R = DYN.tool_pose(q)
    DYN.tool_pose(np.ones(6))
    assert p == pytest.approx([0.0, 0.0, 0.28 + 0.34 + 0.21 + 0.30 + 0.15 + 0.21])  # Table 2's L1..L6
    with pytest.raises(ValueError, match="shape"):
        DYN.aba(np.zeros(5), np.zeros(6), np.zeros(6))
