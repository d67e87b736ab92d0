"""The compiled closed-form IK of `ik.ArmIK`: the one implementation of its maths (numba kernels).

Everything the closed form needs of the arm (the wrist geometry, the `vuf_description.rbd`
chain and tool frame for the FK check) and of `ik.IKParams` is packed once per solver into one
float64 vector `g` (layout below, `pack`); candidates, joint-range representatives and the
outcome go into one preallocated vector (`Workspace`). One array each because every array
argument costs the dispatcher ~0.3 µs (a read-only one ~1 µs) on the 2-core VM. The equations
are those of the `ik` module docstring:

    W = p - (L5 + L6) z_tool,  a1 = atan2(W_y, W_x) | a1 + pi,
    cos a3 = (rho^2 - L2^2 - D^2) / (2 L2 D),  a2 = atan2(x1, h) - atan2(D sin a3, L2 + D cos a3),
    R_36 = R_03^T R = Rz(a4) Ry(a5) Rz(a6)

then each angle mapped into its joint range with every 2*pi multiple that fits, the paper's
selection (theta1 nearest first, then the least weighted joint distance) and the FK residual.
`solve` returns a status code; `ik.ArmIK` turns it into an `IKResult` (strings stay in Python).
"""
from __future__ import annotations

import math

import numpy as np

from vuf_msgs_py.jit import kernel

from vuf_description.rbd import CHAIN_COLUMNS, FRAME_COLUMNS, frame_placement

TWO_PI = 2.0 * math.pi
TIE = 1e-9  # rad: theta1 values closer than this count as the same branch

# layout of the packed vector g
S, LO, HI, WIDE = 0, 6, 12, 18  # axis signs, lower and upper limits, range >= 2*pi (1.0 / 0.0)
ZS, L2, D, D6, RMAX, RMIN = 24, 25, 26, 27, 28, 29  # shoulder height, link lengths, shell radii
WEIGHTS = 30  # 6 selection weights
WTOL, STOL, REACH, LTOL, RTOL = 36, 37, 38, 39, 40  # IKParams tolerances
CHAIN = 41  # then the rbd chain (6 x CHAIN_COLUMNS) and the tool frame (FRAME_COLUMNS)
FRAME = CHAIN + 6 * CHAIN_COLUMNS
N_G = FRAME + FRAME_COLUMNS

# status codes of `solve`
OK, UNREACHABLE, LIMITS, RESIDUAL, NON_FINITE = 0, 1, 2, 3, 4
# info slots: residual, rho, rho > r_max (1.0 / 0.0), nearest tool position (3), raw count, count
I_RES, I_RHO, I_FAR, I_NEAR, I_RAW, I_N, I_NREP = 0, 1, 2, 3, 6, 7, 8
N_INFO = 9
Q_INFO = 6  # the Workspace buffer: q (6), info (N_INFO), reps, cands


def pack(geometry, params, chain: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """g for a `ik.WristGeometry`, an `ik.IKParams` and the arm's rbd chain and tool frame."""
    z = [float(v) for v in geometry.offsets]
    lo = [float(v) for v in geometry.lower]
    hi = [float(v) for v in geometry.upper]
    l2, d = z[2], z[3] + z[4]  # upper arm; forearm from the elbow to the wrist centre
    g = np.zeros(N_G)
    g[S:S + 6] = geometry.signs
    g[LO:LO + 6], g[HI:HI + 6] = lo, hi
    g[WIDE:WIDE + 6] = [1.0 if h - l >= TWO_PI else 0.0 for l, h in zip(lo, hi)]
    g[ZS], g[L2], g[D], g[D6] = z[0] + z[1], l2, d, z[5] + z[6]
    g[RMAX], g[RMIN] = l2 + d, abs(l2 - d)
    g[WEIGHTS:WEIGHTS + 6] = params.weights
    g[WTOL], g[STOL], g[REACH] = params.wrist_singular_tol, params.shoulder_singular_tol, params.reach_tol
    g[LTOL], g[RTOL] = params.limit_tol, params.residual_tol
    g[CHAIN:FRAME], g[FRAME:] = np.asarray(chain).ravel(), frame
    return g


@kernel
def chain_of(g):
    """The rbd chain and tool frame inside g (views)."""
    return g[CHAIN:FRAME].reshape((6, CHAIN_COLUMNS)), g[FRAME:N_G]


class Workspace:
    """One preallocated vector `buffer` for the outputs of `solve` on one arm, and views of it:
    the selected q (6,), `info` (N_INFO,), the range representatives `reps` (rows 0, 1: theta1
    of both shoulders; 2..6: joints 2..6) and the candidates `cands`, enough for every 2*pi
    multiple the ranges allow (2 shoulders x 2 elbows x 2 wrists x the multiples)."""

    def __init__(self, g: np.ndarray) -> None:
        width = g[HI:HI + 6] - g[LO:LO + 6] + 2.0 * g[LTOL]
        n_rep = int(np.floor(width / TWO_PI).max()) + 2
        n_cands = 8 * int(np.prod(np.floor(width / TWO_PI) + 1.0))
        self.buffer = np.zeros(Q_INFO + N_INFO + 7 * n_rep + 6 * n_cands)
        self.buffer[Q_INFO + I_NREP] = n_rep  # the kernel finds its views from the buffer alone
        self.q, self.info, self.reps, self.cands = views(self.buffer)


@kernel
def views(buffer):
    """(q, info, reps, cands) inside a Workspace buffer."""
    n_rep = int(buffer[Q_INFO + I_NREP])
    reps_end = Q_INFO + N_INFO + 7 * n_rep
    return (buffer[:Q_INFO], buffer[Q_INFO:Q_INFO + N_INFO],
            buffer[Q_INFO + N_INFO:reps_end].reshape((7, n_rep)),
            buffer[reps_end:].reshape(((buffer.shape[0] - reps_end) // 6, 6)))


@kernel
def wrap(g, i, a, out):
    """Write every a + 2*pi*k inside joint i's range (within limit_tol, then clipped) to out;
    return how many."""
    lo, hi, tol = g[LO + i], g[HI + i], g[LTOL]
    if g[WIDE + i] == 0.0:
        if lo <= a <= hi:
            out[0] = a
            return 1
        x = lo + (a - lo) % TWO_PI
        if x <= hi:
            out[0] = x
        elif x <= hi + tol:
            out[0] = hi
        elif x - TWO_PI >= lo - tol:
            out[0] = lo
        else:
            return 0
        return 1
    x = lo - tol + (a - lo + tol) % TWO_PI  # the lowest representative ...
    x = a + TWO_PI * np.round((x - a) / TWO_PI)  # ... as an exact multiple away from a
    n = 0
    while x <= hi + tol and n < out.shape[0]:
        out[n] = lo if x < lo else (hi if x > hi else x)
        n += 1
        x += TWO_PI
    return n


@kernel
def wrist_and_reach(g, p, R, nearest):
    """(rho, W): the wrist centre W = p - (L5 + L6) z_tool and its distance rho from the
    shoulder; writes the nearest tool position whose W lies on the workspace shell, in the same
    orientation, to nearest (3,)."""
    d6 = g[D6]
    wx, wy, wz = p[0] - d6 * R[0, 2], p[1] - d6 * R[1, 2], p[2] - d6 * R[2, 2]
    h = wz - g[ZS]
    rho = math.hypot(math.hypot(wx, wy), h)
    if rho < 1e-12:  # any shell point is nearest
        sx, sy, sz = 0.0, 0.0, g[ZS] + g[RMIN]
    else:
        k = min(max(rho, g[RMIN]), g[RMAX]) / rho
        sx, sy, sz = wx * k, wy * k, g[ZS] + h * k
    nearest[0], nearest[1], nearest[2] = p[0] + sx - wx, p[1] + sy - wy, p[2] + sz - wz
    return rho, wx, wy, wz


@kernel
def _emit(reps, n1, r1, n2, n3, n4, n5, n6, cands, n):
    """Append the product of the representatives (joint 1 outermost, as itertools.product)."""
    for i1 in range(n1):
        for i2 in range(n2):
            for i3 in range(n3):
                for i4 in range(n4):
                    for i5 in range(n5):
                        for i6 in range(n6):
                            if n < cands.shape[0]:
                                c = cands[n]
                                c[0], c[1], c[2] = reps[r1, i1], reps[2, i2], reps[3, i3]
                                c[3], c[4], c[5] = reps[4, i4], reps[5, i5], reps[6, i6]
                                n += 1
    return n


@kernel
def _branch(g, r1, n1, a1, x1, c1, s1, h, c3, R, q4_now, reps, cands, n):
    """Append the in-range solutions of one shoulder branch (theta1 representatives in
    reps[r1]); return (count so far, raw solutions of the branch)."""
    a3e = math.acos(c3)
    n_elbows = 2 if a3e > 0.0 else 1
    if n1 == 0:
        return n, 2 * n_elbows
    l2, d = g[L2], g[D]
    # A = Rz(a1)^T R: the entries the wrist needs
    a00 = c1 * R[0, 0] + s1 * R[1, 0]
    a01 = c1 * R[0, 1] + s1 * R[1, 1]
    a02 = c1 * R[0, 2] + s1 * R[1, 2]
    a10 = -s1 * R[0, 0] + c1 * R[1, 0]
    a12 = -s1 * R[0, 2] + c1 * R[1, 2]
    base = math.atan2(x1, h)
    gamma = math.atan2(d * math.sqrt(1.0 - c3 * c3), l2 + d * c3)  # elbow's angle at the shoulder
    n_raw = 0
    for elbow in range(n_elbows):
        sign = 1.0 if elbow == 0 else -1.0
        a3 = sign * a3e
        a2 = base - sign * gamma
        n2 = wrap(g, 1, g[S + 1] * a2, reps[2])
        n3 = wrap(g, 2, g[S + 2] * a3, reps[3])
        if n2 == 0 or n3 == 0:
            n_raw += 2
            continue
        # R_36 = Ry(phi)^T A: the ZYZ entries
        phi = a2 + a3
        cp, sp = math.cos(phi), math.sin(phi)
        m02 = cp * a02 - sp * R[2, 2]
        m20 = sp * a00 + cp * R[2, 0]
        m21 = sp * a01 + cp * R[2, 1]
        m22 = sp * a02 + cp * R[2, 2]
        sw = math.hypot(m02, a12)
        a5 = math.atan2(sw, m22)
        if sw < g[WTOL]:
            # theta4 and theta6 turn about one axis: keep theta4, give the rest of the roll to
            # theta6 (from Ry(a5)^T Rz(a4)^T R_36 = Rz(a6))
            n_wrists = 1
            a4 = g[S + 3] * q4_now
            c4, s4 = math.cos(a4), math.sin(a4)
            m00 = cp * a00 - sp * R[2, 0]
            n00 = math.cos(a5) * (c4 * m00 + s4 * a10) - math.sin(a5) * m20
            n10 = -s4 * m00 + c4 * a10
            a6 = math.atan2(n10, n00)
        else:
            n_wrists = 2
            a4 = math.atan2(a12, m02)
            a6 = math.atan2(m21, -m20)
        n_raw += n_wrists
        for flip in range(n_wrists):
            if flip == 1:  # the other wrist: (a4 + pi, -a5, a6 + pi)
                a4, a5, a6 = a4 + math.pi, -a5, a6 + math.pi
            n4 = wrap(g, 3, g[S + 3] * a4, reps[4])
            n5 = wrap(g, 4, g[S + 4] * a5, reps[5])
            if n4 == 0 or n5 == 0:
                continue
            n6 = wrap(g, 5, g[S + 5] * a6, reps[6])
            n = _emit(reps, n1, r1, n2, n3, n4, n5, n6, cands, n)
    return n, n_raw


@kernel
def select(g, cands, n, qc, theta1_first, out):
    """The paper's rule: theta1 nearest qc's first, then the least weighted joint distance
    (theta1_first False: the candidates share one theta1). Writes the choice to out."""
    best = 0
    if n > 1:
        d1 = math.inf
        if theta1_first:
            for k in range(n):
                e = abs(cands[k, 0] - qc[0])
                if e < d1:
                    d1 = e
        d1 += TIE
        w = g[WEIGHTS:WEIGHTS + 6]
        best_d = math.inf
        for k in range(n):
            c = cands[k]
            e0 = c[0] - qc[0]
            if e0 > d1 or -e0 > d1:
                continue
            e1, e2, e3, e4, e5 = c[1] - qc[1], c[2] - qc[2], c[3] - qc[3], c[4] - qc[4], c[5] - qc[5]
            dist = (w[0] * e0 * e0 + w[1] * e1 * e1 + w[2] * e2 * e2
                    + w[3] * e3 * e3 + w[4] * e4 * e4 + w[5] * e5 * e5)
            if dist < best_d:
                best, best_d = k, dist
    for j in range(6):
        out[j] = cands[best, j]


@kernel
def residual(g, q, p, R):
    """max(position error m, rotation angle rad) of the tool's FK at q (`rbd.frame_placement`)
    against (p, R)."""
    Rf, pf = np.empty((3, 3)), np.empty(3)
    chain, frame = chain_of(g)
    frame_placement(chain, frame, q, Rf, pf)
    x, y, z = pf[0] - p[0], pf[1] - p[1], pf[2] - p[2]
    dr2 = 0.0
    for i in range(3):
        for j in range(3):
            e = Rf[i, j] - R[i, j]
            dr2 += e * e
    # ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2)
    angle = 2.0 * math.asin(min(1.0, math.sqrt(dr2) * 0.3535533905932738))
    return max(math.sqrt(x * x + y * y + z * z), angle)


@kernel
def finite(p, R, qc):
    """Every entry of the target and of the current joints finite."""
    for i in range(3):
        if not math.isfinite(p[i]):
            return False
        for j in range(3):
            if not math.isfinite(R[i, j]):
                return False
    for i in range(6):
        if not math.isfinite(qc[i]):
            return False
    return True


@kernel
def solve(g, p, R, qc, every, buffer):
    """Closed-form IK of (p, R) near qc into a Workspace buffer. every=False: the selected
    solution in its q (status OK), the FK residual in info[I_RES]; every=True: all in-range
    solutions in cands[:info[I_N]]."""
    out, info, reps, cands = views(buffer)
    if not finite(p, R, qc):
        return NON_FINITE
    rho, wx, wy, wz = wrist_and_reach(g, p, R, info[I_NEAR:I_NEAR + 3])
    info[I_RES], info[I_RHO], info[I_FAR] = math.inf, rho, 1.0 if rho > g[RMAX] else 0.0
    info[I_RAW], info[I_N] = 0.0, 0.0
    if rho > g[RMAX] + g[REACH] or rho < g[RMIN] - g[REACH]:
        return UNREACHABLE
    h = wz - g[ZS]
    s0 = g[S]
    # shoulder singularity: the wrist centre on the base axis leaves theta1 free; keep it
    a1 = s0 * qc[0] if math.hypot(wx, wy) < g[STOL] else math.atan2(wy, wx)
    c1, s1 = math.cos(a1), math.sin(a1)
    x1 = c1 * wx + s1 * wy
    l2, d = g[L2], g[D]
    c3 = min(1.0, max(-1.0, (x1 * x1 + h * h - l2 * l2 - d * d) / (2.0 * l2 * d)))
    a1b = a1 + math.pi
    n_a = wrap(g, 0, s0 * a1, reps[0])
    n_b = wrap(g, 0, s0 * a1b, reps[1])
    if every:
        n, _ = _branch(g, 0, n_a, a1, x1, c1, s1, h, c3, R, qc[3], reps, cands, 0)
        n, _ = _branch(g, 1, n_b, a1b, -x1, -c1, -s1, h, c3, R, qc[3], reps, cands, n)
        info[I_N] = n
        return OK
    # theta1 first: the other shoulder branch is only searched when the nearer one has no
    # solution inside the ranges or both are equally near
    d_a = abs(reps[0, 0] - qc[0]) if n_a > 0 else math.inf
    d_b = abs(reps[1, 0] - qc[0]) if n_b > 0 else math.inf
    if d_b < d_a:
        n, n_raw = _branch(g, 1, n_b, a1b, -x1, -c1, -s1, h, c3, R, qc[3], reps, cands, 0)
    else:
        n, n_raw = _branch(g, 0, n_a, a1, x1, c1, s1, h, c3, R, qc[3], reps, cands, 0)
    both = n == 0 or abs(d_a - d_b) <= TIE
    if both:
        if d_b < d_a:
            n, more = _branch(g, 0, n_a, a1, x1, c1, s1, h, c3, R, qc[3], reps, cands, n)
        else:
            n, more = _branch(g, 1, n_b, a1b, -x1, -c1, -s1, h, c3, R, qc[3], reps, cands, n)
        n_raw += more
    info[I_RAW], info[I_N] = n_raw, n
    if n == 0:
        return LIMITS
    select(g, cands, n, qc, both or g[WIDE] != 0.0, out)
    res = residual(g, out, p, R)
    info[I_RES] = res
    if not res <= g[RTOL]:
        return RESIDUAL
    return OK
