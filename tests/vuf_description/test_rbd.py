"""The compiled rigid-body kernels (vuf_description.rbd) of both shipped arms against Pinocchio,
the oracle, on random states: placements, frame Jacobians, RNEA, G, M, ABA (with and without
armature), energies to 1e-10, and the RNEA∘ABA identity. Forward dynamics is compared in
torque units (and relative to |q̈|): the light wrist reaches |q̈| ~ 2e5 rad/s², where 1e-10
absolute is below double precision."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from vuf_description import ARM_NAMES, arm as arm_by_name, urdf_text
from vuf_description import rbd
from vuf_description.rbd_model import chain_from_model

TOL = 1e-10
N_STATES = 200


def _oracle(name):
    model = pin.buildModelFromXML(urdf_text(name))
    model.gravity.linear = np.asarray(arm_by_name(name).gravity, dtype=float)
    return model, model.createData()


@pytest.fixture(scope="module", params=ARM_NAMES)
def arm_case(request):
    model, data = _oracle(request.param)
    return arm_by_name(request.param), model, data, chain_from_model(model)


def _states(arm, n=N_STATES, seed=11):
    """Joint positions over (and a little beyond) the limits, speeds and torques of a working arm."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.lower - 0.5, arm.upper + 0.5, (n, 6))
    return q, rng.normal(0.0, 2.0, (n, 6)), rng.normal(0.0, 10.0, (n, 6)), rng.normal(0.0, 20.0, (n, 6))


def test_chain_carries_the_model_numbers(arm_case):
    arm, model, _data, chain = arm_case
    assert chain.joints.shape == (6, rbd.CHAIN_COLUMNS) and chain.nq == 6
    np.testing.assert_array_equal(chain.joints[:, rbd.MASS], arm.masses)
    np.testing.assert_array_equal(chain.gravity, arm.gravity)
    assert set(chain.frames) == {f.name for f in model.frames if f.parentJoint >= 1}
    with pytest.raises(ValueError, match="no frame 'nope'.*tool0"):
        chain.frame("nope")


def test_placements_and_jacobians_equal_pinocchio(arm_case):
    arm, model, data, chain = arm_case
    R, p, Rf, pf, J = np.empty((6, 3, 3)), np.empty((6, 3)), np.empty((3, 3)), np.empty(3), np.empty((6, 6))
    for q in _states(arm)[0]:
        rbd.forward_kinematics(chain.joints, q, R, p)
        pin.framesForwardKinematics(model, data, q)
        for i in range(6):
            np.testing.assert_allclose(R[i], data.oMi[i + 1].rotation, rtol=0, atol=TOL)
            np.testing.assert_allclose(p[i], data.oMi[i + 1].translation, rtol=0, atol=TOL)
        for name, frame in chain.frames.items():
            fid = model.getFrameId(name)
            rbd.frame_placement(chain.joints, frame, q, Rf, pf)
            np.testing.assert_allclose(Rf, data.oMf[fid].rotation, rtol=0, atol=TOL)
            np.testing.assert_allclose(pf, data.oMf[fid].translation, rtol=0, atol=TOL)
            rbd.frame_jacobian(chain.joints, frame, q, J)
            J_ref = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(J, J_ref, rtol=0, atol=TOL)


def test_inverse_dynamics_gravity_and_mass_matrix_equal_pinocchio(arm_case):
    arm, model, data, chain = arm_case
    C, g = chain.joints, chain.gravity
    tau, G, M = np.empty(6), np.empty(6), np.empty((6, 6))
    for q, qd, qdd, _ in zip(*_states(arm)):
        rbd.rnea(C, g, q, qd, qdd, tau)
        np.testing.assert_allclose(tau, pin.rnea(model, data, q, qd, qdd), rtol=0, atol=TOL)
        rbd.generalized_gravity(C, g, q, G)
        np.testing.assert_allclose(G, pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=TOL)
        rbd.crba(C, q, M)
        M_ref = pin.crba(model, data, q)
        np.testing.assert_array_equal(M, M.T)
        np.testing.assert_allclose(M, np.triu(M_ref) + np.triu(M_ref, 1).T, rtol=0, atol=TOL)
        assert rbd.kinetic_energy(C, q, qd) == pytest.approx(
            pin.computeKineticEnergy(model, data, q, qd), rel=0, abs=TOL)
        assert rbd.potential_energy(C, g, q) == pytest.approx(
            pin.computePotentialEnergy(model, data, q), rel=0, abs=TOL)


def test_forward_dynamics_equals_pinocchio_with_and_without_armature(arm_case):
    arm, model, data, chain = arm_case
    C, g = chain.joints, chain.gravity
    rng = np.random.default_rng(5)
    qdd, M = np.empty(6), np.empty((6, 6))
    try:
        for q, qd, _, tau in zip(*_states(arm)):
            for armature in (np.zeros(6), np.abs(rng.normal(0.0, 0.5, 6))):
                model.armature = armature
                rbd.aba(C, g, q, qd, tau, armature, qdd)
                ref = pin.aba(model, data, q, qd, tau)
                rbd.crba(C, q, M)
                # in torque units ((M + armature)·Δq̈) and relative to the size of q̈
                err = (M + np.diag(armature)) @ (qdd - ref)
                np.testing.assert_allclose(err, 0.0, rtol=0, atol=TOL)
                np.testing.assert_allclose(qdd, ref, rtol=0, atol=TOL * max(1.0, np.abs(ref).max()))
    finally:
        model.armature = np.zeros(6)


def test_rnea_inverts_aba_on_1000_random_states(arm_case):
    arm, _model, _data, chain = arm_case
    C, g = chain.joints, chain.gravity
    qdd, tau_back = np.empty(6), np.empty(6)
    worst = 0.0
    for q, qd, _, tau in zip(*_states(arm, n=1000, seed=20230305)):
        rbd.aba(C, g, q, qd, tau, np.zeros(6), qdd)
        rbd.rnea(C, g, q, qd, qdd, tau_back)
        worst = max(worst, float(np.abs(tau_back - tau).max()))
    assert worst < TOL


def test_chain_from_model_refuses_what_it_cannot_compute():
    model = pin.buildModelFromXML(urdf_text("kong_huang"))
    reduced = pin.buildReducedModel(model, [3], np.zeros(6))  # a fixed joint: 5 revolute left, still serial
    assert chain_from_model(reduced).nq == 5
    branched = pin.Model()
    for parent in (0, 0):  # two joints on the base: not a serial chain
        branched.addJoint(parent, pin.JointModelRZ(), pin.SE3.Identity(), f"j{branched.njoints}")
    with pytest.raises(ValueError, match="not a serial chain"):
        chain_from_model(branched)
    prismatic = pin.Model()
    prismatic.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "slide")
    with pytest.raises(ValueError, match="not a revolute joint"):
        chain_from_model(prismatic)


def test_the_same_source_runs_as_python_with_numba_disabled():
    """NUMBA_DISABLE_JIT=1 runs the very source the compiled kernels are made of (debugging)."""
    script = (
        "import json, numpy as np, pinocchio as pin\n"
        "from vuf_description import rbd, urdf_text\n"
        "from vuf_description.rbd_model import chain_from_model\n"
        "assert not hasattr(rbd.aba, 'py_func'), 'still compiled'\n"
        "c = chain_from_model(pin.buildModelFromXML(urdf_text('ur5e')))\n"
        "q = np.array([0.3, -1.1, 1.4, -0.2, 0.9, 0.4]); qd = np.linspace(-1, 1, 6)\n"
        "M, J, a = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)\n"
        "rbd.crba(c.joints, q, M); rbd.frame_jacobian(c.joints, c.frame('tool0'), q, J)\n"
        "rbd.aba(c.joints, c.gravity, q, qd, np.ones(6), np.zeros(6), a)\n"
        "print(json.dumps(np.concatenate((M.ravel(), J.ravel(), a)).tolist()))\n")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    python = np.array(json.loads(out.stdout.strip().splitlines()[-1]))
    chain = chain_from_model(pin.buildModelFromXML(urdf_text("ur5e")))
    q, qd = np.array([0.3, -1.1, 1.4, -0.2, 0.9, 0.4]), np.linspace(-1, 1, 6)
    M, J, a = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    rbd.crba(chain.joints, q, M)
    rbd.frame_jacobian(chain.joints, chain.frame("tool0"), q, J)
    rbd.aba(chain.joints, chain.gravity, q, qd, np.ones(6), np.zeros(6), a)
    np.testing.assert_allclose(python, np.concatenate((M.ravel(), J.ravel(), a)), rtol=1e-12, atol=1e-12)


def test_flat_world_level_kernels_equal_the_per_call_ones(arm_case):
    """The world-level kernels on flat arrays (rbd_kernels, the inner loop's) and on views
    (rbd_spatial, the plant's) give what the per-call kernels give."""
    arm, _model, _data, chain = arm_case
    C, g, frame = chain.joints, chain.gravity, chain.frame("tool0")
    world, scratch = np.empty(rbd.WORLD_SIZE * 6), np.empty(rbd.SCRATCH_SIZE * 6 + rbd.SCRATCH_EXTRA)
    views, scratch_views = rbd.world_arrays(6), rbd.scratch_arrays(6)
    Rf, pf, J, M, out = np.empty((3, 3)), np.empty(3), np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    J_ref, M_ref, ref = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    for q, qd, qdd, tau in zip(*(x[:20] for x in _states(arm))):
        rbd.world_model(C, q, world)
        rbd.world_model_views(C, q, views)
        rbd.frame_jacobian(C, frame, q, J_ref)
        rbd.frame_world(frame, world, 6, Rf, pf, J)
        np.testing.assert_array_equal(J, J_ref)
        rbd.frame_world_views(frame, views, Rf, pf, J)
        np.testing.assert_array_equal(J, J_ref)
        rbd.crba(C, q, M_ref)
        rbd.crba_world(C, world, M, scratch)
        np.testing.assert_array_equal(M, M_ref)
        rbd.aba(C, g, q, qd, tau, np.zeros(6), ref)
        rbd.aba_world(C, world, g, qd, tau, np.zeros(6), out, scratch)
        np.testing.assert_array_equal(out, ref)
        rbd.aba_world_views(C, views, g, qd, tau, np.zeros(6), out, scratch_views)
        np.testing.assert_array_equal(out, ref)
        rbd.rnea(C, g, q, qd, qdd, ref)
        rbd.rnea_world(C, world, g, qd, qdd, out, scratch)
        np.testing.assert_array_equal(out, ref)
        rbd.generalized_gravity(C, g, q, ref)
        rbd.gravity_world(C, world, g, out)
        np.testing.assert_array_equal(out, ref)
        assert rbd.kinetic_world(C, world, qd, scratch) == rbd.kinetic_energy(C, q, qd)
        assert rbd.potential_world(C, world, g) == rbd.potential_energy(C, g, q)
