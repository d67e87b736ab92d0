"""The rigid-body algorithms behind `vuf_description.rbd` (its docstring has the API and the
conventions) on a ``world`` given as its tuple of views: the joints' placements, axes, motion
subspaces and bodies' inertias at the current q (`world_arrays`, or `rbd_kernels.world_views`
of a flat array), with a ``scratch`` tuple (`scratch_arrays`) for the temporaries. A caller
that runs many of them per step (the plant) keeps both and never allocates or reshapes
(numba's reshape is a C call: ~100 per plant step cost µs); `rbd_kernels` has the same
kernels on flat arrays.

world = (R (n,3,3), p (n,3), a (n,3) world axes, S (n,6) motion subspaces at the base origin,
h (n,3) first moments m·c, Io (n,3,3) inertias about the origin);
scratch = (IA (n,6,6), rows (4,n,6), Du (2,n), vecs (4,6)).
"""
from __future__ import annotations

import math

import numpy as np
from vuf_msgs_py.jit import kernel

R0, P0, AXIS, MASS, COM, INERTIA = 0, 9, 12, 15, 16, 19
CHAIN_COLUMNS = 28
FRAME_COLUMNS = 13


@kernel
def world_arrays(n):
    """A new `world` tuple for n joints (filled by `world_model_views`)."""
    return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 3)),
            np.empty((n, 3, 3)))


@kernel
def scratch_arrays(n):
    """A new `scratch` tuple for n joints (the recursions' temporaries)."""
    return np.empty((n, 6, 6)), np.empty((4, n, 6)), np.empty((2, n)), np.empty((4, 6))


@kernel
def _cross(a, b, out):
    """out = a × b on 3-vectors (out may not alias a or b)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def _joint_rotation(chain, i, qi, Rl):
    """Rl = R_placement · exp(â qᵢ) (Rodrigues), the rotation of joint i in its parent's frame."""
    x, y, z = chain[i, AXIS], chain[i, AXIS + 1], chain[i, AXIS + 2]
    c, s = math.cos(qi), math.sin(qi)
    t = 1.0 - c
    e00, e01, e02 = c + t * x * x, t * x * y - s * z, t * x * z + s * y
    e10, e11, e12 = t * x * y + s * z, c + t * y * y, t * y * z - s * x
    e20, e21, e22 = t * x * z - s * y, t * y * z + s * x, c + t * z * z
    for r in range(3):
        a, b, d = chain[i, R0 + 3 * r], chain[i, R0 + 3 * r + 1], chain[i, R0 + 3 * r + 2]
        Rl[r, 0] = a * e00 + b * e10 + d * e20
        Rl[r, 1] = a * e01 + b * e11 + d * e21
        Rl[r, 2] = a * e02 + b * e12 + d * e22


@kernel
def forward_kinematics(chain, q, R, p):
    """oMi of every joint: R[i] (3, 3) joint i's axes in base axes, p[i] (3,) its origin."""
    for i in range(chain.shape[0]):
        Ri = R[i]
        _joint_rotation(chain, i, q[i], Ri)  # in the parent's frame, then chained below
        if i == 0:
            for r in range(3):
                p[0, r] = chain[0, P0 + r]
            continue
        Rp = R[i - 1]
        for r in range(3):  # p_i = p_(i-1) + R_(i-1) p_placement; R_i = R_(i-1) Rl
            p[i, r] = p[i - 1, r] + Rp[r, 0] * chain[i, P0] + Rp[r, 1] * chain[i, P0 + 1] + Rp[r, 2] * chain[i, P0 + 2]
        for k in range(3):
            l0, l1, l2 = Ri[0, k], Ri[1, k], Ri[2, k]
            for r in range(3):
                Ri[r, k] = Rp[r, 0] * l0 + Rp[r, 1] * l1 + Rp[r, 2] * l2


@kernel
def world_axes(chain, R, a):
    """a[i] = R[i] · axisᵢ: every joint axis in base axes."""
    for i in range(chain.shape[0]):
        for r in range(3):
            a[i, r] = R[i, r, 0] * chain[i, AXIS] + R[i, r, 1] * chain[i, AXIS + 1] + R[i, r, 2] * chain[i, AXIS + 2]


@kernel
def placement_of_frame(frame, R, p, Rf, pf):
    """oMf = oMi(parent) · iMf from the joint placements R, p of `forward_kinematics`."""
    j = int(frame[0])
    for r in range(3):
        pf[r] = p[j, r] + R[j, r, 0] * frame[10] + R[j, r, 1] * frame[11] + R[j, r, 2] * frame[12]
        for k in range(3):
            Rf[r, k] = R[j, r, 0] * frame[1 + k] + R[j, r, 1] * frame[4 + k] + R[j, r, 2] * frame[7 + k]


@kernel
def jacobian_at(frame, p, a, pf, J):
    """Frame Jacobian, LOCAL_WORLD_ALIGNED, from world origins p and axes a: column j of a joint
    up to the frame's parent is (aⱼ × (p_f − pⱼ), aⱼ), zero beyond."""
    j_last = int(frame[0])
    for j in range(J.shape[1]):
        if j > j_last:
            for r in range(6):
                J[r, j] = 0.0
            continue
        dx, dy, dz = pf[0] - p[j, 0], pf[1] - p[j, 1], pf[2] - p[j, 2]
        ax, ay, az = a[j, 0], a[j, 1], a[j, 2]
        J[0, j] = ay * dz - az * dy
        J[1, j] = az * dx - ax * dz
        J[2, j] = ax * dy - ay * dx
        J[3, j], J[4, j], J[5, j] = ax, ay, az


@kernel
def body_inertias(chain, R, p, h, Io):
    """Spatial inertia of every body at the base origin, base axes: first moment h[i] = m c
    (3,) and rotational inertia about the origin Io[i] = R I_c Rᵀ + m(|c|²1 − c cᵀ) (3, 3)."""
    for i in range(chain.shape[0]):
        m, Ri = chain[i, MASS], R[i]
        cx = p[i, 0] + Ri[0, 0] * chain[i, COM] + Ri[0, 1] * chain[i, COM + 1] + Ri[0, 2] * chain[i, COM + 2]
        cy = p[i, 1] + Ri[1, 0] * chain[i, COM] + Ri[1, 1] * chain[i, COM + 1] + Ri[1, 2] * chain[i, COM + 2]
        cz = p[i, 2] + Ri[2, 0] * chain[i, COM] + Ri[2, 1] * chain[i, COM + 1] + Ri[2, 2] * chain[i, COM + 2]
        h[i, 0], h[i, 1], h[i, 2] = m * cx, m * cy, m * cz
        cc = cx * cx + cy * cy + cz * cz
        Ii = Io[i]
        for r in range(3):
            # row r of R I_c, then times Rᵀ
            t0 = Ri[r, 0] * chain[i, INERTIA] + Ri[r, 1] * chain[i, INERTIA + 3] + Ri[r, 2] * chain[i, INERTIA + 6]
            t1 = Ri[r, 0] * chain[i, INERTIA + 1] + Ri[r, 1] * chain[i, INERTIA + 4] + Ri[r, 2] * chain[i, INERTIA + 7]
            t2 = Ri[r, 0] * chain[i, INERTIA + 2] + Ri[r, 1] * chain[i, INERTIA + 5] + Ri[r, 2] * chain[i, INERTIA + 8]
            for k in range(3):
                Ii[r, k] = t0 * Ri[k, 0] + t1 * Ri[k, 1] + t2 * Ri[k, 2]
        Ii[0, 0] += m * (cc - cx * cx)
        Ii[1, 1] += m * (cc - cy * cy)
        Ii[2, 2] += m * (cc - cz * cz)
        Ii[0, 1] -= m * cx * cy
        Ii[1, 0] -= m * cx * cy
        Ii[0, 2] -= m * cx * cz
        Ii[2, 0] -= m * cx * cz
        Ii[1, 2] -= m * cy * cz
        Ii[2, 1] -= m * cy * cz


@kernel
def _inertia_times(m, h, Io, V, out):
    """out = I·V for the spatial inertia (m, h, Io) and twist V = (v, ω): (m v − h×ω, Io ω + h×v)."""
    v0, v1, v2, w0, w1, w2 = V[0], V[1], V[2], V[3], V[4], V[5]
    out[0] = m * v0 - (h[1] * w2 - h[2] * w1)
    out[1] = m * v1 - (h[2] * w0 - h[0] * w2)
    out[2] = m * v2 - (h[0] * w1 - h[1] * w0)
    for r in range(3):
        out[3 + r] = Io[r, 0] * w0 + Io[r, 1] * w1 + Io[r, 2] * w2
    out[3] += h[1] * v2 - h[2] * v1
    out[4] += h[2] * v0 - h[0] * v2
    out[5] += h[0] * v1 - h[1] * v0


@kernel
def _motion_cross(A, B, out):
    """out = A × B of twists (v, ω): (ω_A × v_B + v_A × ω_B, ω_A × ω_B)."""
    out[0] = A[4] * B[2] - A[5] * B[1] + A[1] * B[5] - A[2] * B[4]
    out[1] = A[5] * B[0] - A[3] * B[2] + A[2] * B[3] - A[0] * B[5]
    out[2] = A[3] * B[1] - A[4] * B[0] + A[0] * B[4] - A[1] * B[3]
    out[3] = A[4] * B[5] - A[5] * B[4]
    out[4] = A[5] * B[3] - A[3] * B[5]
    out[5] = A[3] * B[4] - A[4] * B[3]


@kernel
def _force_cross_add(V, F, out):
    """out += V ×* F for twist V = (v, ω), wrench F = (f, n): (ω × f, ω × n + v × f)."""
    out[0] += V[4] * F[2] - V[5] * F[1]
    out[1] += V[5] * F[0] - V[3] * F[2]
    out[2] += V[3] * F[1] - V[4] * F[0]
    out[3] += V[4] * F[5] - V[5] * F[4] + V[1] * F[2] - V[2] * F[1]
    out[4] += V[5] * F[3] - V[3] * F[5] + V[2] * F[0] - V[0] * F[2]
    out[5] += V[3] * F[4] - V[4] * F[3] + V[0] * F[1] - V[1] * F[0]


@kernel
def motion_subspaces(p, a, S):
    """S[i] = (pᵢ × aᵢ, aᵢ): joint i's unit twist at the base origin."""
    for i in range(a.shape[0]):
        _cross(p[i], a[i], S[i, :3])
        S[i, 3], S[i, 4], S[i, 5] = a[i, 0], a[i, 1], a[i, 2]


@kernel
def world_model_views(chain, q, world):
    """Fill `world` at q: joint placements, axes, subspaces and body inertias."""
    R, p, a, S, h, Io = world
    forward_kinematics(chain, q, R, p)
    world_axes(chain, R, a)
    motion_subspaces(p, a, S)
    body_inertias(chain, R, p, h, Io)


@kernel
def frame_world_views(frame, world, Rf, pf, J):
    """oMf (Rf, pf) and the LOCAL_WORLD_ALIGNED Jacobian J (6, n) of `frame` from `world`."""
    R, p, a, _S, _h, _Io = world
    placement_of_frame(frame, R, p, Rf, pf)
    jacobian_at(frame, p, a, pf, J)


@kernel
def rnea_world_views(chain, world, gravity, qd, qdd, tau, scratch):
    """RNEA on `world` (Featherstone 5.3 in base coordinates): V_i = V_(i−1) + Sᵢ q̇ᵢ,
    A_i = A_(i−1) + Sᵢ q̈ᵢ + V_i × Sᵢ q̇ᵢ (A_(−1) = (−g, 0)), F_i = I_i A_i + V_i ×* I_i V_i,
    τᵢ = Sᵢ · Σ_(k≥i) F_k."""
    n = chain.shape[0]
    _R, _p, _a, S, h, Io = world
    F, vecs = scratch[1][0], scratch[3]
    V, A, Sqd, IV = vecs[0], vecs[1], vecs[2], vecs[3]
    for r in range(6):
        V[r] = 0.0
        A[r] = -gravity[r] if r < 3 else 0.0
    for i in range(n):
        for r in range(6):
            Sqd[r] = S[i, r] * qd[i]
            V[r] += Sqd[r]
        _motion_cross(V, Sqd, IV)
        for r in range(6):
            A[r] += S[i, r] * qdd[i] + IV[r]
        _inertia_times(chain[i, MASS], h[i], Io[i], A, F[i])
        _inertia_times(chain[i, MASS], h[i], Io[i], V, IV)
        _force_cross_add(V, IV, F[i])
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            for r in range(6):
                F[i, r] += F[i + 1, r]
        s = 0.0
        for r in range(6):
            s += S[i, r] * F[i, r]
        tau[i] = s


@kernel
def gravity_world_views(chain, world, gravity, G):
    """G(q) on `world`: Gᵢ = −aᵢ · ((h̄ᵢ − m̄ᵢ pᵢ) × g), m̄, h̄ the mass and first moment of
    bodies i..n (the torque that holds them still, ∂V/∂qᵢ)."""
    _R, p, a, _S, h, _Io = world
    m, hx, hy, hz = 0.0, 0.0, 0.0, 0.0
    for i in range(chain.shape[0] - 1, -1, -1):
        m += chain[i, MASS]
        hx, hy, hz = hx + h[i, 0], hy + h[i, 1], hz + h[i, 2]
        rx, ry, rz = hx - m * p[i, 0], hy - m * p[i, 1], hz - m * p[i, 2]
        tx = ry * gravity[2] - rz * gravity[1]
        ty = rz * gravity[0] - rx * gravity[2]
        tz = rx * gravity[1] - ry * gravity[0]
        G[i] = -(a[i, 0] * tx + a[i, 1] * ty + a[i, 2] * tz)


@kernel
def crba_world_views(chain, world, M, scratch):
    """M(q) on `world` (CRBA, Featherstone 6.2): composite inertias I^c_j of bodies j..n add
    up in base coordinates; M[i, j] = M[j, i] = Sᵢ · I^c_j Sⱼ for i ≤ j."""
    n = chain.shape[0]
    _R, _p, _a, S, h, Io = world
    hc, Ic, F = scratch[3][0, :3], scratch[0][0, :3, :3], scratch[3][1]
    m = 0.0
    for r in range(3):
        hc[r] = 0.0
        for k in range(3):
            Ic[r, k] = 0.0
    for j in range(n - 1, -1, -1):
        m += chain[j, MASS]
        for r in range(3):
            hc[r] += h[j, r]
            for k in range(3):
                Ic[r, k] += Io[j, r, k]
        _inertia_times(m, hc, Ic, S[j], F)
        for i in range(j + 1):
            s = 0.0
            for r in range(6):
                s += S[i, r] * F[r]
            M[i, j] = s
            M[j, i] = s


@kernel
def aba_world_views(chain, world, gravity, qd, tau, armature, qdd, scratch):
    """ABA on `world` (Featherstone 7.3 in base coordinates), solving
    (M + diag(armature)) q̈ = τ − C q̇ − G. Articulated inertias IA (6×6) and bias forces pA of
    the children add to their parents untransformed (one frame for all)."""
    n = chain.shape[0]
    _R, _p, _a, S, h, Io = world
    IA, rows, Du, vecs = scratch
    pA, U, c, D, u = rows[0], rows[1], rows[2], Du[0], Du[1]
    V, Sqd, IV, A = vecs[0], vecs[1], vecs[2], vecs[3]
    for r in range(6):
        V[r] = 0.0
    for i in range(n):  # velocities, bias accelerations c = V × S q̇, each body's IA and pA
        for r in range(6):
            Sqd[r] = S[i, r] * qd[i]
            V[r] += Sqd[r]
        _motion_cross(V, Sqd, c[i])
        m, hi, I, Ii = chain[i, MASS], h[i], Io[i], IA[i]
        for r in range(3):  # [[m1, −ĥ], [ĥ, Io]]: f = m v − h × ω, n = h × v + Io ω
            for k in range(3):
                Ii[r, k] = 0.0
                Ii[3 + r, 3 + k] = I[r, k]
            Ii[r, r] = m
            Ii[r, 3 + r] = 0.0
            Ii[3 + r, r] = 0.0
        Ii[0, 4], Ii[0, 5], Ii[1, 5] = hi[2], -hi[1], hi[0]
        Ii[1, 3], Ii[2, 3], Ii[2, 4] = -hi[2], hi[1], -hi[0]
        Ii[4, 0], Ii[5, 0], Ii[5, 1] = hi[2], -hi[1], hi[0]
        Ii[3, 1], Ii[3, 2], Ii[4, 2] = -hi[2], hi[1], -hi[0]
        _inertia_times(m, hi, I, V, IV)
        for r in range(6):
            pA[i, r] = 0.0
        _force_cross_add(V, IV, pA[i])
    for i in range(n - 1, -1, -1):
        s_pa, d = 0.0, armature[i]
        for r in range(6):
            x = 0.0
            for k in range(6):
                x += IA[i, r, k] * S[i, k]
            U[i, r] = x
            d += S[i, r] * x
            s_pa += S[i, r] * pA[i, r]
        D[i], u[i] = d, tau[i] - s_pa
        if i == 0:
            continue
        inv_d = 1.0 / d  # once: a division per entry would cost more than the update
        ud = u[i] * inv_d
        for r in range(6):  # parent += IA − U Uᵀ/D and pA + Ia c + U u/D
            x = pA[i, r] + U[i, r] * ud
            Ur = U[i, r] * inv_d
            for k in range(6):
                Ia = IA[i, r, k] - Ur * U[i, k]
                IA[i - 1, r, k] += Ia
                x += Ia * c[i, k]
            pA[i - 1, r] += x
    for r in range(6):
        A[r] = -gravity[r] if r < 3 else 0.0
    for i in range(n):
        ua = 0.0
        for r in range(6):
            A[r] += c[i, r]
            ua += U[i, r] * A[r]
        qdd[i] = (u[i] - ua) / D[i]
        for r in range(6):
            A[r] += S[i, r] * qdd[i]


@kernel
def kinetic_world_views(chain, world, qd, scratch):
    """½ Σ Vᵢ · Iᵢ Vᵢ = ½ q̇ᵀ M q̇ on `world` (J)."""
    n = chain.shape[0]
    _R, _p, _a, S, h, Io = world
    V, IV = scratch[3][0], scratch[3][1]
    T = 0.0
    for r in range(6):
        V[r] = 0.0
    for i in range(n):
        for r in range(6):
            V[r] += S[i, r] * qd[i]
        _inertia_times(chain[i, MASS], h[i], Io[i], V, IV)
        for r in range(6):
            T += V[r] * IV[r]
    return 0.5 * T


@kernel
def potential_world_views(chain, world, gravity):
    """−Σ mᵢ gᵀ cᵢ = −gᵀ Σ hᵢ on `world` (J), zero at the base origin."""
    _R, _p, _a, _S, h, _Io = world
    U = 0.0
    for i in range(chain.shape[0]):
        U -= gravity[0] * h[i, 0] + gravity[1] * h[i, 1] + gravity[2] * h[i, 2]
    return U
