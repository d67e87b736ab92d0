"""Compiled rigid-body dynamics of a serial chain of revolute joints (numba, `vuf_msgs_py.jit`).

Why hand-written when Pinocchio exists: Pinocchio parses the URDF and is the oracle these
kernels are tested against (tests/vuf_description/test_rbd.py, 1e-10 on random states), but a
call from Python costs ~2-4 µs of binding overhead, and the per-step numerics (plant, inner
loop) must be compiled whole (issue 14). `rbd_model.chain_from_model` turns an already-built
Pinocchio model into the arrays below; this module imports no Pinocchio.

Arrays (float64, C-contiguous; n joints, joint i's parent is joint i − 1, the base for i = 0):

- ``chain`` (n, CHAIN_COLUMNS), one row per joint, Pinocchio's model in its own frames:
  ``[R0:R0+9]`` rotation of the joint placement in the parent joint's frame (row-major),
  ``[P0:P0+3]`` its translation, ``[AXIS:AXIS+3]`` the unit joint axis in the joint's frame,
  ``[MASS]`` body mass, ``[COM:COM+3]`` centre of mass in the joint frame, ``[INERTIA:+9]``
  rotational inertia about the centre of mass, joint axes (row-major).
- ``frame`` (FRAME_COLUMNS,): a fixed frame on the chain: ``[0]`` the index of its parent
  joint (0-based, as a float), ``[1:10]`` its rotation and ``[10:13]`` its translation in
  that joint's frame (tool0, the F/T sensor frame).
- ``gravity`` (3,) in base axes (m/s²); zero for a weightless model.

Kernels (outputs are preallocated arrays written in place; nothing is returned but scalars;
each allocates its own work arrays: a loop calling many should use the `rbd_kernels` level):

    forward_kinematics(chain, q, R, p)           R (n,3,3), p (n,3): oMi of every joint
    frame_placement(chain, frame, q, R, p)       R (3,3), p (3,): oMf of a fixed frame
    frame_jacobian(chain, frame, q, J)           J (6,n) LOCAL_WORLD_ALIGNED, rows vx vy vz wx wy wz
    rnea(chain, gravity, q, qd, qdd, tau)        τ = M q̈ + C q̇ + G                  (Featherstone 5.3)
    generalized_gravity(chain, gravity, q, G)    G(q) = ∂V/∂q
    crba(chain, q, M)                            M(q), full symmetric                (Featherstone 6.2)
    aba(chain, gravity, q, qd, tau, armature, qdd)  (M + diag(armature)) q̈ = τ − C q̇ − G  (7.3)
    kinetic_energy(chain, q, qd) -> float        ½ q̇ᵀ M q̇
    potential_energy(chain, gravity, q) -> float −Σ mᵢ gᵀ cᵢ

All recursions run in base (world) coordinates, as Pinocchio 3's ABA does: spatial vectors are
taken at the base origin, linear part first, so no frame-to-frame 6×6 transform is ever formed
and the articulated inertias of children add to their parents as they are. Spatial inertia of
body i at the base origin is (m, h = m·c, I_o = R I_c Rᵀ + m(|c|²1 − c cᵀ)), acting on a twist
(v, ω) as f = m v − h × ω, n = I_o ω + h × v; joint i's motion subspace is S = (p × a, a) with
a its world axis and p its world origin.

World level, for callers that run several per step: ``world_model(chain, q, world)`` fills a
flat ``world`` (WORLD_SIZE·n) once per q, then ``frame_world(frame, world, n, Rf, pf, J)``,
``rnea_world``, ``gravity_world``, ``crba_world``, ``aba_world``, ``kinetic_world``,
``potential_world`` read it, with a flat ``scratch`` (SCRATCH_SIZE·n + SCRATCH_EXTRA) for
their temporaries (`rbd_kernels`). The same kernels with the suffix ``_views`` take the world
and scratch as tuples of arrays (``world_arrays(n)``, ``scratch_arrays(n)``, or
``world_views``/``scratch_views`` of the flat ones) and reshape nothing (`rbd_spatial`, where
the maths is; the plant uses them).
"""
from __future__ import annotations

import numpy as np
from vuf_msgs_py.jit import kernel

from .rbd_kernels import (AXIS, CHAIN_COLUMNS, COM, FRAME_COLUMNS, INERTIA, MASS, P0, R0, SCRATCH_EXTRA,
                          SCRATCH_SIZE, WORLD_SIZE, aba_world, aba_world_views, crba_world, crba_world_views,
                          forward_kinematics, frame_world, frame_world_views, gravity_world, gravity_world_views,
                          kinetic_world, kinetic_world_views, placement_of_frame, potential_world,
                          potential_world_views, rnea_world, rnea_world_views, scratch_arrays, scratch_views,
                          world_arrays, world_model, world_model_views, world_views)

__all__ = ["AXIS", "CHAIN_COLUMNS", "COM", "FRAME_COLUMNS", "INERTIA", "MASS", "P0", "R0", "SCRATCH_EXTRA",
           "SCRATCH_SIZE", "WORLD_SIZE", "aba", "aba_world", "aba_world_views", "crba", "crba_world",
           "crba_world_views", "forward_kinematics", "frame_jacobian", "frame_placement", "frame_world",
           "frame_world_views", "generalized_gravity", "gravity_world", "gravity_world_views", "kinetic_energy",
           "kinetic_world", "kinetic_world_views", "potential_energy", "potential_world", "potential_world_views",
           "rnea", "rnea_world", "rnea_world_views", "scratch_arrays", "scratch_views", "world_arrays",
           "world_model", "world_model_views", "world_views"]


@kernel
def _world(chain, q):
    """A new `world` filled at q."""
    world = world_arrays(chain.shape[0])
    world_model_views(chain, q, world)
    return world


@kernel
def _scratch(n):
    return scratch_arrays(n)


@kernel
def frame_placement(chain, frame, q, Rf, pf):
    """oMf of the fixed `frame` at q: Rf (3, 3), pf (3,)."""
    n = chain.shape[0]
    R, p = np.empty((n, 3, 3)), np.empty((n, 3))
    forward_kinematics(chain, q, R, p)
    placement_of_frame(frame, R, p, Rf, pf)


@kernel
def frame_jacobian(chain, frame, q, J):
    """J (6, n) of the fixed `frame` at q, LOCAL_WORLD_ALIGNED: rows vx vy vz wx wy wz in base
    axes at the frame origin (Pinocchio's convention)."""
    Rf, pf = np.empty((3, 3)), np.empty(3)
    frame_world_views(frame, _world(chain, q), Rf, pf, J)


@kernel
def rnea(chain, gravity, q, qd, qdd, tau):
    """Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + G(q), written into tau (n,)."""
    rnea_world_views(chain, _world(chain, q), gravity, qd, qdd, tau, _scratch(chain.shape[0]))


@kernel
def generalized_gravity(chain, gravity, q, G):
    """Generalised gravity G(q) (n,): the torque that holds the chain still at q."""
    gravity_world_views(chain, _world(chain, q), gravity, G)


@kernel
def crba(chain, q, M):
    """Joint-space inertia M(q) (n, n), both triangles (exactly symmetric)."""
    crba_world_views(chain, _world(chain, q), M, _scratch(chain.shape[0]))


@kernel
def aba(chain, gravity, q, qd, tau, armature, qdd):
    """Forward dynamics q̈ (n,) = (M + diag(armature))⁻¹(τ − C q̇ − G) by the articulated-body
    algorithm (armature: zeros for the plain dynamics)."""
    aba_world_views(chain, _world(chain, q), gravity, qd, tau, armature, qdd, _scratch(chain.shape[0]))


@kernel
def kinetic_energy(chain, q, qd):
    """½ q̇ᵀ M(q) q̇ (J)."""
    return kinetic_world_views(chain, _world(chain, q), qd, _scratch(chain.shape[0]))


@kernel
def potential_energy(chain, gravity, q):
    """Gravitational potential −Σ mᵢ gᵀ cᵢ (J), zero at the base origin."""
    return potential_world_views(chain, _world(chain, q), gravity)
