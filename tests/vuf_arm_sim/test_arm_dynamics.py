"""ArmDynamics against independent truths: RNEA∘ABA identity, finite differences, energy sums."""
from __future__ import annotations

import numpy as np
import pytest

from vuf_arm_sim.dynamics import ArmDynamics
from vuf_arm_sim.model import DEFAULT_ARM

DYN = ArmDynamics()
RNG_SEED = 20230305


def _random_states(n: int, seed: int = RNG_SEED):
    rng = np.random.default_rng(seed)
    q = rng.uniform(DEFAULT_ARM.lower, DEFAULT_ARM.upper, (n, 6))
    qd = rng.normal(0.0, 2.0, (n, 6))
    tau = rng.normal(0.0, 20.0, (n, 6))
    return q, qd, tau


def test_rnea_inverts_aba_on_1000_random_states():
    worst = 0.0
    for q, qd, tau in zip(*_random_states(1000)):
        qdd = DYN.aba(q, qd, tau)
        worst = max(worst, float(np.max(np.abs(DYN.rnea(q, qd, qdd) - tau))))
    assert worst < 1e-9


def test_mass_matrix_is_symmetric_positive_and_consistent_with_rnea():
    for q, qd, _ in zip(*_random_states(50, seed=3)):
        M = DYN.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
        nle = DYN.nonlinear_effects(q, qd)
        qdd = np.random.default_rng(1).normal(size=6)
        np.testing.assert_allclose(M @ qdd + nle, DYN.rnea(q, qd, qdd), atol=1e-10)
        np.testing.assert_allclose(DYN.gravity(q), DYN.rnea(q, np.zeros(6), np.zeros(6)), atol=1e-12)


def test_kinetic_energy_is_the_mass_matrix_quadratic_form():
    for q, qd, _ in zip(*_random_states(50, seed=4)):
        assert DYN.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ DYN.mass_matrix(q) @ qd, rel=1e-12)


def _com_heights(q: np.ndarray) -> np.ndarray:
    """Centre-of-mass height of each link by chaining model.py's origins and axes (Rodrigues)."""
    origins = DEFAULT_ARM.joint_origins()
    R, p, heights = np.eye(3), np.zeros(3), []
    for i, link in enumerate(DEFAULT_ARM.links):
        p = p + R @ np.asarray(origins[i])
        k = np.asarray(link.axis)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = R @ (np.eye(3) + np.sin(q[i]) * K + (1 - np.cos(q[i])) * K @ K)
        heights.append((p + R @ np.array([0.0, 0.0, 0.5 * link.length]))[2])
    return np.array(heights)


def test_potential_energy_is_sum_of_m_g_h_and_its_gradient_is_gravity():
    masses = np.array([link.mass for link in DEFAULT_ARM.links])
    g = -DEFAULT_ARM.gravity[2]
    for q, _, _ in zip(*_random_states(30, seed=5)):
        assert DYN.potential_energy(q) == pytest.approx(g * masses @ _com_heights(q), rel=1e-12, abs=1e-12)
        eps = 1e-6
        grad = np.array([(DYN.potential_energy(q + eps * e) - DYN.potential_energy(q - eps * e)) / (2 * eps)
                         for e in np.eye(6)])
        np.testing.assert_allclose(DYN.gravity(q), grad, atol=1e-7)


def test_tool_jacobian_matches_finite_differences_of_the_pose():
    import pinocchio as pin

    for q, _, _ in zip(*_random_states(20, seed=6)):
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
    assert p == pytest.approx([0.0, 0.0, DEFAULT_ARM.lengths.sum()])
    with pytest.raises(ValueError, match="shape"):
        DYN.aba(np.zeros(5), np.zeros(6), np.zeros(6))
