"""The world-level kernels of `vuf_description.rbd` on flat arrays: one ``world`` array of
WORLD_SIZE·n floats filled by `world_model` at q, read by the others, and one ``scratch``
array of SCRATCH_SIZE·n + SCRATCH_EXTRA floats for their temporaries (the API of the first
rbd commit, which the inner loop uses). Each carves its views (`world_views`,
`scratch_views`) and calls the algorithm of `rbd_spatial`, where the maths is.

world layout: R (n,3,3), p (n,3), a (n,3) world axes, S (n,6) motion subspaces at the base
origin, h (n,3) first moments m·c, Io (n,3,3) inertias about the origin.
"""
from __future__ import annotations

from vuf_msgs_py.jit import kernel

from .rbd_spatial import (AXIS, CHAIN_COLUMNS, COM, FRAME_COLUMNS, INERTIA, MASS, P0, R0, aba_world_views,
                          body_inertias, crba_world_views, forward_kinematics, frame_world_views,
                          gravity_world_views, jacobian_at, kinetic_world_views, motion_subspaces,
                          placement_of_frame, potential_world_views, rnea_world_views, scratch_arrays, world_arrays,
                          world_axes, world_model_views)

__all__ = ["AXIS", "CHAIN_COLUMNS", "COM", "FRAME_COLUMNS", "INERTIA", "MASS", "P0", "R0", "SCRATCH_EXTRA",
           "SCRATCH_SIZE", "WORLD_SIZE", "aba_world", "aba_world_views", "body_inertias", "crba_world",
           "crba_world_views", "forward_kinematics", "frame_world", "frame_world_views", "gravity_world",
           "gravity_world_views", "jacobian_at", "kinetic_world", "kinetic_world_views", "motion_subspaces",
           "placement_of_frame", "potential_world", "potential_world_views", "rnea_world", "rnea_world_views",
           "scratch_arrays", "scratch_views", "world_arrays", "world_axes", "world_model", "world_model_views",
           "world_views"]

WORLD_SIZE = 33  # floats per joint in `world`
SCRATCH_SIZE = 62  # floats per joint in `scratch` (ABA: IA 36, pA, U, c, F 6 each, D, u)
SCRATCH_EXTRA = 24  # plus four 6-vectors


@kernel
def world_views(world, n):
    """(R, p, a, S, h, Io) views into a flat `world` array of WORLD_SIZE·n floats."""
    return (world[0:9 * n].reshape((n, 3, 3)), world[9 * n:12 * n].reshape((n, 3)),
            world[12 * n:15 * n].reshape((n, 3)), world[15 * n:21 * n].reshape((n, 6)),
            world[21 * n:24 * n].reshape((n, 3)), world[24 * n:33 * n].reshape((n, 3, 3)))


@kernel
def scratch_views(scratch, n):
    """(IA (n,6,6), rows (4,n,6), Du (2,n), vecs (4,6)) views into a flat `scratch` array."""
    return (scratch[0:36 * n].reshape((n, 6, 6)), scratch[36 * n:60 * n].reshape((4, n, 6)),
            scratch[60 * n:62 * n].reshape((2, n)), scratch[62 * n:62 * n + 24].reshape((4, 6)))


@kernel
def world_model(chain, q, world):
    """Fill the flat `world` at q."""
    world_model_views(chain, q, world_views(world, chain.shape[0]))


@kernel
def frame_world(frame, world, n, Rf, pf, J):
    """oMf (Rf, pf) and the LOCAL_WORLD_ALIGNED Jacobian J (6, n) of `frame` from `world`."""
    frame_world_views(frame, world_views(world, n), Rf, pf, J)


@kernel
def rnea_world(chain, world, gravity, qd, qdd, tau, scratch):
    """τ = M q̈ + C q̇ + G on `world` (rbd_spatial.rnea_world_views)."""
    n = chain.shape[0]
    rnea_world_views(chain, world_views(world, n), gravity, qd, qdd, tau, scratch_views(scratch, n))


@kernel
def gravity_world(chain, world, gravity, G):
    """G(q) on `world`."""
    gravity_world_views(chain, world_views(world, chain.shape[0]), gravity, G)


@kernel
def crba_world(chain, world, M, scratch):
    """M(q) on `world`, both triangles."""
    n = chain.shape[0]
    crba_world_views(chain, world_views(world, n), M, scratch_views(scratch, n))


@kernel
def aba_world(chain, world, gravity, qd, tau, armature, qdd, scratch):
    """q̈ = (M + diag(armature))⁻¹(τ − C q̇ − G) on `world`."""
    n = chain.shape[0]
    aba_world_views(chain, world_views(world, n), gravity, qd, tau, armature, qdd, scratch_views(scratch, n))


@kernel
def kinetic_world(chain, world, qd, scratch):
    """½ q̇ᵀ M q̇ on `world` (J)."""
    n = chain.shape[0]
    return kinetic_world_views(chain, world_views(world, n), qd, scratch_views(scratch, n))


@kernel
def potential_world(chain, world, gravity):
    """−Σ mᵢ gᵀ cᵢ on `world` (J)."""
    return potential_world_views(chain, world_views(world, chain.shape[0]), gravity)
