"""Closed-form inverse kinematics of the spherical-wrist 6R arm (Kong & Huang's Table 2 arm).

Geometry (`WristGeometry`, read from the URDF by `robot_model.spherical_wrist`): every joint
origin is a translation along the parent's z, j1/j4/j6 turn about ±z, j2/j3/j5 about ±y. With effective angles a_i = s_i*q_i (s_i the axis sign), the
chain is Rz(a1) Tz(L1) Ry(a2) Tz(L2) Ry(a3) Tz(L3+L4) [wrist centre W] Rz(a4) Ry(a5) Tz(L5)
Rz(a6) Tz(L6), so

    W   = p - (L5 + L6) * z_tool                                  (position / orientation split)
    a1  = atan2(W_y, W_x)  or  a1 + pi                           (shoulder branches)
    cos a3 = (rho^2 - L2^2 - D^2) / (2 L2 D),  D = L3 + L4          (law of cosines, elbow +/-)
    a2  = atan2(x1, h) - atan2(D sin a3, L2 + D cos a3)
    R_36 = R_03^T R = Rz(a4) Ry(a5) Rz(a6)                          (ZYZ, wrist flip +/-)

giving up to 8 solutions; each joint angle is then mapped into its range, with every 2*pi
multiple that fits (only joint 6, +/-266 deg, can have two). The paper's selection (Section 4:
"first the unique optimal solution of theta1 is determined ...") is: keep the solutions whose
theta1 is nearest the current theta1, then take the one at the least weighted joint distance.

Singularities: at the wrist (sin theta5 ~ 0) theta4 keeps its current value and theta6 takes
the whole roll; at the shoulder (wrist centre on the base axis) theta1 keeps its current value.
Every returned solution is verified by FK (`IKResult.residual`). The hot path (`ArmIK.solve`)
runs on Python floats, no numpy temporaries (timing: bench/bench_ik.py, docs/benchmarks.md).
"""
from __future__ import annotations

import math
from math import acos as _acos, asin as _asin, atan2 as _atan2, cos as _cos
from math import hypot as _hypot, sin as _sin, sqrt as _sqrt
from dataclasses import dataclass, field, fields
from itertools import product
from typing import List, Optional, Sequence, Tuple

import numpy as np

Joints = Tuple[float, float, float, float, float, float]

_TWO_PI = 2.0 * math.pi
_TIE = 1e-9  # rad: theta1 values closer than this count as the same branch


def _meta(lo: float, hi: float, unit: str, description: str) -> dict:
    return {"range": (lo, hi), "unit": unit, "description": description}


@dataclass(frozen=True)
class IKParams:
    """Tolerances and the selection metric of the IK."""

    weights: Tuple[float, ...] = field(
        default=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        metadata=_meta(0.0, 1e3, "1", "per-joint weights of the squared joint distance that "
                       "breaks ties between solutions with the same theta1"))
    wrist_singular_tol: float = field(
        default=1e-10, metadata=_meta(1e-14, 1e-2, "1", "|sin theta5| below which the wrist is "
                                      "singular and theta4 keeps its current value"))
    shoulder_singular_tol: float = field(
        default=1e-10, metadata=_meta(1e-14, 1e-2, "m", "wrist-centre distance from the base "
                                      "axis below which theta1 keeps its current value"))
    reach_tol: float = field(
        default=1e-9, metadata=_meta(0.0, 1e-3, "m", "distance outside the workspace shell "
                                     "still solved (as the nearest point on the shell)"))
    limit_tol: float = field(
        default=1e-10, metadata=_meta(0.0, 1e-3, "rad", "distance outside a joint range still "
                                      "accepted (the angle is clipped to the limit)"))
    residual_tol: float = field(
        default=1e-8, metadata=_meta(1e-15, 1e-2, "m or rad", "largest FK residual (position "
                                     "m, orientation rad) of a solution reported ok"))
    dls_damping: float = field(
        default=1e-3, metadata=_meta(1e-8, 1.0, "m", "damping lambda of the damped-least-squares "
                                     "IK (arms without a spherical wrist): dq = J^T (J J^T + "
                                     "lambda^2 I)^-1 e"))
    dls_max_iterations: int = field(
        default=50, metadata=_meta(1, 10000, "1", "iterations of the damped-least-squares IK per "
                                   "call before the target counts as unreachable"))

    def __post_init__(self) -> None:
        for f in fields(self):
            lo, hi = f.metadata["range"]
            values = getattr(self, f.name)
            if f.name == "dls_max_iterations":
                if isinstance(values, bool) or not isinstance(values, int):
                    raise ValueError(f"IKParams.dls_max_iterations={values!r}: expected an integer")
            if f.name == "weights":
                try:
                    values = tuple(float(v) for v in values)
                except (TypeError, ValueError):
                    raise ValueError(f"IKParams.weights={values!r}: expected 6 numbers")
                if len(values) != 6:
                    raise ValueError(f"IKParams.weights: expected 6 values, got {len(values)}")
                object.__setattr__(self, "weights", values)
            else:
                values = (values,)
            for v in values:
                if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                    raise ValueError(f"IKParams.{f.name}={getattr(self, f.name)!r}: expected "
                                     f"finite values in [{lo}, {hi}] {f.metadata['unit']}")


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK call. `q` is always finite: the current joints when `ok` is False.

    `residual` is max(|p_fk - p| in m, rotation angle of R_fk^T R in rad) of `q` (inf when no
    solution was found). `nearest` is, for an unreachable target, the nearest tool position
    whose wrist centre lies on the workspace shell (same orientation), else None.
    """

    q: Joints
    ok: bool
    residual: float
    reason: str
    nearest: Optional[Tuple[float, float, float]] = None


def _floats(x, n: int) -> Optional[List[float]]:
    """x as a list of n floats, or None when it has the wrong size."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.ndim == 1:
        v = x.tolist()
    else:
        try:
            v = [float(e) for e in x]
        except (TypeError, ValueError):
            return None
    return v if len(v) == n else None


def _rotation_rows(R) -> Optional[List[float]]:
    """R (3x3, any nesting) as 9 row-major floats, or None when it is not 3x3."""
    if isinstance(R, np.ndarray):
        if R.shape != (3, 3):
            return None
        if R.dtype == np.float64:
            return R.ravel().tolist()
    try:
        rows = [[float(e) for e in r] for r in R]
    except (TypeError, ValueError):
        return None
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        return None
    return rows[0] + rows[1] + rows[2]


def _all_finite(values: Sequence[float]) -> bool:
    try:
        return math.isfinite(sum(values)) or all(math.isfinite(v) for v in values)
    except TypeError:  # e.g. complex entries
        return False


@dataclass(frozen=True)
class WristGeometry:
    """What the closed form needs of the arm: axis signs s_i (joint i turns about s_i*z or s_i*y
    of its frame), the z offsets of joint1..joint6 and of the tool frame in their parents'
    frames (7 values), and the joint limits (rad)."""

    signs: Tuple[float, ...]
    offsets: Tuple[float, ...]
    lower: Tuple[float, ...]
    upper: Tuple[float, ...]


class ArmIK:
    """Closed-form IK and fast FK of one `WristGeometry` (read once, at construction)."""

    closed_form = True

    def __init__(self, geometry: WristGeometry, params: IKParams = IKParams()) -> None:
        self.geometry = geometry
        self.params = params
        self._s = tuple(geometry.signs)
        z = list(geometry.offsets)
        self._z_shoulder = z[0] + z[1]
        self._l2 = z[2]
        self._d = z[3] + z[4]  # shoulder-side length of the forearm: elbow to wrist centre
        self._d6 = z[5] + z[6]  # wrist centre to tool tip
        self._r_max = self._l2 + self._d
        self._r_min = abs(self._l2 - self._d)
        self._lo = tuple(float(v) for v in geometry.lower)
        self._hi = tuple(float(v) for v in geometry.upper)
        self._wide = tuple(h - l >= _TWO_PI for l, h in zip(self._lo, self._hi))
        self._single = not any(self._wide[:5])

    # ---------------------------------------------------------------- forward kinematics
    def _fk(self, q: Sequence[float]) -> Tuple[float, ...]:
        """(px, py, pz, r00, r01, ..., r22) of the tool for joints q (floats)."""
        s = self._s
        a1, a2, a3 = s[0] * q[0], s[1] * q[1], s[2] * q[2]
        a4, a5, a6 = s[3] * q[3], s[4] * q[4], s[5] * q[5]
        c1, s1 = _cos(a1), _sin(a1)
        phi = a2 + a3
        cp, sp = _cos(phi), _sin(phi)
        x1 = self._l2 * _sin(a2) + self._d * sp
        z1 = self._z_shoulder + self._l2 * _cos(a2) + self._d * cp
        c4, s4 = _cos(a4), _sin(a4)
        c5, s5 = _cos(a5), _sin(a5)
        c6, s6 = _cos(a6), _sin(a6)
        # R_36 = Rz(a4) Ry(a5) Rz(a6)
        m00 = c4 * c5 * c6 - s4 * s6
        m01 = -c4 * c5 * s6 - s4 * c6
        m02 = c4 * s5
        m10 = s4 * c5 * c6 + c4 * s6
        m11 = -s4 * c5 * s6 + c4 * c6
        m12 = s4 * s5
        m20, m21, m22 = -s5 * c6, s5 * s6, c5
        # R_03 = Rz(a1) Ry(phi) = [[c1 cp, -s1, c1 sp], [s1 cp, c1, s1 sp], [-sp, 0, cp]]
        u0, u1 = c1 * cp, s1 * cp  # first column's x, y
        v0, v1 = c1 * sp, s1 * sp  # third column's x, y
        r00 = u0 * m00 - s1 * m10 + v0 * m20
        r01 = u0 * m01 - s1 * m11 + v0 * m21
        r02 = u0 * m02 - s1 * m12 + v0 * m22
        r10 = u1 * m00 + c1 * m10 + v1 * m20
        r11 = u1 * m01 + c1 * m11 + v1 * m21
        r12 = u1 * m02 + c1 * m12 + v1 * m22
        r20 = -sp * m00 + cp * m20
        r21 = -sp * m01 + cp * m21
        r22 = -sp * m02 + cp * m22
        d6 = self._d6
        return (c1 * x1 + d6 * r02, s1 * x1 + d6 * r12, z1 + d6 * r22,
                r00, r01, r02, r10, r11, r12, r20, r21, r22)

    def fk(self, q: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """Tool position (3,) and rotation (3, 3) in the base frame for joints q (rad)."""
        v = self._fk(_floats(q, 6))
        return np.array(v[:3]), np.array(v[3:]).reshape(3, 3)

    def wrist_centre(self, p: Sequence[float], R) -> np.ndarray:
        """W = p - (L5 + L6) z_tool."""
        return np.asarray(p, dtype=float) - self._d6 * np.asarray(R, dtype=float)[:, 2]

    # ---------------------------------------------------------------- helpers
    def _wrap(self, i: int, a: float) -> List[float]:
        """Every angle a + 2*pi*k inside joint i's range (within limit_tol, then clipped)."""
        lo, hi, tol = self._lo[i], self._hi[i], self.params.limit_tol
        if not self._wide[i]:
            if lo <= a <= hi:
                return [a]
            x = lo + (a - lo) % _TWO_PI
            if x <= hi:
                return [x]
            if x <= hi + tol:
                return [hi]
            if x - _TWO_PI >= lo - tol:
                return [lo]
            return []
        x = lo - tol + (a - lo + tol) % _TWO_PI  # the lowest representative ...
        x = a + _TWO_PI * round((x - a) / _TWO_PI)  # ... as an exact multiple away from a
        out = []
        while x <= hi + tol:
            out.append(lo if x < lo else (hi if x > hi else x))
            x += _TWO_PI
        return out

    def _shell_point(self, w: Tuple[float, float, float], rho: float) -> Tuple[float, float, float]:
        """The point of the workspace shell nearest the wrist centre w."""
        h = w[2] - self._z_shoulder
        if rho < 1e-12:
            return (0.0, 0.0, self._z_shoulder + self._r_min)  # any shell point is nearest
        target = min(max(rho, self._r_min), self._r_max)
        k = target / rho
        return (w[0] * k, w[1] * k, self._z_shoulder + h * k)

    # ---------------------------------------------------------------- inverse kinematics
    def _arm_plane(self, p: List[float], r: List[float], q1_now: float):
        """Shoulder branches [(q1s, a1, x1, c1, s1) x 2], h, cos(a3), or a failure tuple.

        The failure tuple is (reason, nearest tool position) for an unreachable target.
        """
        par = self.params
        d6 = self._d6
        wx, wy, wz = p[0] - d6 * r[2], p[1] - d6 * r[5], p[2] - d6 * r[8]
        h = wz - self._z_shoulder
        rxy = _hypot(wx, wy)
        rho = _hypot(rxy, h)
        if rho > self._r_max + par.reach_tol or rho < self._r_min - par.reach_tol:
            w_s = self._shell_point((wx, wy, wz), rho)
            nearest = (p[0] + w_s[0] - wx, p[1] + w_s[1] - wy, p[2] + w_s[2] - wz)
            rel, bound = (">", self._r_max) if rho > self._r_max else ("<", self._r_min)
            return (f"unreachable: wrist centre {rho:.3g} m from shoulder {rel} {bound:.3g} m",
                    nearest)
        s0 = self._s[0]
        # shoulder singularity: the wrist centre on the base axis leaves theta1 free; keep it
        a1 = s0 * q1_now if rxy < par.shoulder_singular_tol else _atan2(wy, wx)
        c1, s1 = _cos(a1), _sin(a1)
        x1 = c1 * wx + s1 * wy
        l2, d = self._l2, self._d
        c3 = (x1 * x1 + h * h - l2 * l2 - d * d) / (2.0 * l2 * d)
        a1b = a1 + math.pi
        q1, lo, hi = s0 * a1, self._lo[0], self._hi[0]
        q1s = [q1] if lo <= q1 <= hi and not self._wide[0] else self._wrap(0, q1)
        return ([(q1s, a1, x1, c1, s1), (self._wrap(0, s0 * a1b), a1b, -x1, -c1, -s1)], h,
                min(1.0, max(-1.0, c3)))

    def _branch(self, branch, h: float, c3: float, r: List[float], q4_now: float,
                out: List[Joints]) -> int:
        """Append the in-range solutions of one shoulder branch; return the raw count."""
        q1s, a1, x1, c1, s1 = branch
        a3e = _acos(c3)
        n_elbows = 2 if a3e > 0.0 else 1
        if not q1s:
            return 2 * n_elbows
        s = self._s
        l2, d = self._l2, self._d
        lo, hi = self._lo, self._hi
        # A = Rz(a1)^T R: the entries the wrist needs
        a00 = c1 * r[0] + s1 * r[3]
        a01 = c1 * r[1] + s1 * r[4]
        a02 = c1 * r[2] + s1 * r[5]
        a10 = -s1 * r[0] + c1 * r[3]
        a12 = -s1 * r[2] + c1 * r[5]
        base = _atan2(x1, h)
        gamma = _atan2(d * _sqrt(1.0 - c3 * c3), l2 + d * c3)  # elbow's angle at the shoulder
        n_raw = 0
        wide = self._wide
        for sign in (1.0, -1.0)[:n_elbows]:
            a3 = sign * a3e
            a2 = base - sign * gamma
            q2, q3 = s[1] * a2, s[2] * a3
            q2s = [q2] if lo[1] <= q2 <= hi[1] and not wide[1] else self._wrap(1, q2)
            q3s = [q3] if lo[2] <= q3 <= hi[2] and not wide[2] else self._wrap(2, q3)
            if not (q2s and q3s):
                n_raw += 2
                continue
            # R_36 = Ry(phi)^T A: the ZYZ entries
            phi = a2 + a3
            cp, sp = _cos(phi), _sin(phi)
            m02 = cp * a02 - sp * r[8]
            m20 = sp * a00 + cp * r[6]
            m21 = sp * a01 + cp * r[7]
            m22 = sp * a02 + cp * r[8]
            sw = _hypot(m02, a12)
            a5 = _atan2(sw, m22)
            if sw < self.params.wrist_singular_tol:
                wrists = [self._wrist_singular(cp, sp, a00, a10, m20, r[6], a5, q4_now)]
            else:
                a4 = _atan2(a12, m02)
                a6 = _atan2(m21, -m20)
                wrists = [(a4, a5, a6), (a4 + math.pi, -a5, a6 + math.pi)]
            n_raw += len(wrists)
            for a4, a5, a6 in wrists:
                q4, q5 = s[3] * a4, s[4] * a5
                q4s = [q4] if lo[3] <= q4 <= hi[3] and not wide[3] else self._wrap(3, q4)
                q5s = [q5] if lo[4] <= q5 <= hi[4] and not wide[4] else self._wrap(4, q5)
                if not (q4s and q5s):
                    continue
                q6s = self._wrap(5, s[5] * a6)
                if self._single:  # joints 1..5 have one representative each: skip product()
                    q = (q1s[0], q2s[0], q3s[0], q4s[0], q5s[0])
                    for q6 in q6s:
                        out.append(q + (q6,))
                else:
                    out.extend(product(q1s, q2s, q3s, q4s, q5s, q6s))
        return n_raw

    def _wrist_singular(self, cp, sp, a00, a10, m20, r20, a5, q4_now):
        """(a4, a5, a6) when theta4 and theta6 turn about one axis: keep theta4, give the
        rest of the roll to theta6 (from Ry(a5)^T Rz(a4)^T R_36 = Rz(a6))."""
        a4 = self._s[3] * q4_now
        c4, s4 = _cos(a4), _sin(a4)
        m00 = cp * a00 - sp * r20
        n00 = _cos(a5) * (c4 * m00 + s4 * a10) - _sin(a5) * m20
        n10 = -s4 * m00 + c4 * a10
        return (a4, a5, _atan2(n10, n00))

    def _residual(self, q: Sequence[float], p: List[float], r: List[float]) -> float:
        """max(position error m, rotation angle rad) of FK(q) against (p, r)."""
        x, y, z, f0, f1, f2, f3, f4, f5, f6, f7, f8 = self._fk(q)
        x, y, z = x - p[0], y - p[1], z - p[2]
        f0, f1, f2, f3, f4 = f0 - r[0], f1 - r[1], f2 - r[2], f3 - r[3], f4 - r[4]
        f5, f6, f7, f8 = f5 - r[5], f6 - r[6], f7 - r[7], f8 - r[8]
        dr2 = (f0 * f0 + f1 * f1 + f2 * f2 + f3 * f3 + f4 * f4 + f5 * f5 + f6 * f6 + f7 * f7
               + f8 * f8)
        # ||R1 - R2||_F = 2 sqrt(2) sin(angle / 2)
        angle = 2.0 * _asin(min(1.0, _sqrt(dr2) * 0.3535533905932738))
        return max(_sqrt(x * x + y * y + z * z), angle)

    def solve_all(self, p: Sequence[float], R, q_current: Optional[Sequence[float]] = None
                  ) -> List[Joints]:
        """Every IK solution inside the joint ranges (empty if none or unreachable).

        q_current only matters at singularities (it supplies the kept theta1 / theta4).
        """
        pv, rv = _floats(p, 3), _rotation_rows(R)
        qc = [0.0] * 6 if q_current is None else _floats(q_current, 6)
        if pv is None or rv is None or qc is None or not _all_finite(pv + rv + qc):
            return []
        plane = self._arm_plane(pv, rv, qc[0])
        if isinstance(plane[0], str):
            return []
        branches, h, c3 = plane
        out: List[Joints] = []
        for branch in branches:
            self._branch(branch, h, c3, rv, qc[3], out)
        return out

    def _select(self, cands: List[Joints], qc: List[float], theta1_first: bool = True) -> Joints:
        """theta1 nearest the current one first, then the least weighted joint distance.

        theta1_first=False: the candidates share one theta1 (one shoulder branch).
        """
        if len(cands) == 1:
            return cands[0]
        w0, w1, w2, w3, w4, w5 = self.params.weights
        c0, c1, c2, c3, c4, c5 = qc
        d1 = math.inf
        if theta1_first:
            for c in cands:
                e = abs(c[0] - c0)
                if e < d1:
                    d1 = e
        d1 += _TIE
        best, best_d = cands[0], math.inf
        for c in cands:
            e0 = c[0] - c0
            if e0 > d1 or -e0 > d1:
                continue
            e1, e2 = c[1] - c1, c[2] - c2
            e3, e4, e5 = c[3] - c3, c[4] - c4, c[5] - c5
            dist = (w0 * e0 * e0 + w1 * e1 * e1 + w2 * e2 * e2
                    + w3 * e3 * e3 + w4 * e4 * e4 + w5 * e5 * e5)
            if dist < best_d:
                best, best_d = c, dist
        return best

    def _fail(self, qc: List[float], reason: str, nearest=None) -> IKResult:
        return IKResult(tuple(qc), False, math.inf, reason, nearest)

    def solve(self, p: Sequence[float], R, q_current: Sequence[float]) -> IKResult:
        """The solution nearest q_current (paper's rule: theta1 first), as an `IKResult`."""
        if type(p) is np.ndarray and type(R) is np.ndarray and p.shape == (3,) \
                and R.shape == (3, 3):  # the usual call: skip the generic conversion
            pv, rv = p.tolist(), R.ravel().tolist()
        else:
            pv, rv = _floats(p, 3), _rotation_rows(R)
        if type(q_current) is np.ndarray and q_current.shape == (6,):
            qc = q_current.tolist()
        else:
            qc = _floats(q_current, 6)
        if qc is not None and pv is not None and rv is not None and _all_finite(qc + pv + rv):
            return self._solve(pv, rv, qc)
        qc = _floats(q_current, 6)
        if qc is None or not _all_finite(qc):
            safe = [0.0] * 6
            if qc is not None:
                safe = [v if math.isfinite(v) else 0.0 for v in qc]
            safe = [min(max(v, lo), hi) for v, lo, hi in zip(safe, self._lo, self._hi)]
            return self._fail(safe, "non-finite or wrong-length current joints")
        if pv is None or rv is None:
            return self._fail(qc, "target must be a 3-vector and a 3x3 rotation")
        if _all_finite(pv + rv):  # the current joints needed converting (e.g. a tuple of ints)
            return self._solve(pv, rv, qc)
        return self._fail(qc, "non-finite target")

    def _solve(self, pv: List[float], rv: List[float], qc: List[float]) -> IKResult:
        plane = self._arm_plane(pv, rv, qc[0])
        if isinstance(plane[0], str):
            return self._fail(qc, plane[0], plane[1])
        branches, h, c3 = plane
        # theta1 first: the other shoulder branch is only searched when the nearer one has no
        # solution inside the ranges or both are equally near
        near, far = branches
        d_near = abs(near[0][0] - qc[0]) if near[0] else math.inf
        d_far = abs(far[0][0] - qc[0]) if far[0] else math.inf
        if d_far < d_near:
            near, far = far, near
        cands: List[Joints] = []
        n_raw = self._branch(near, h, c3, rv, qc[3], cands)
        both = not cands or abs(d_near - d_far) <= _TIE
        if both:
            n_raw += self._branch(far, h, c3, rv, qc[3], cands)
        if not cands:
            return self._fail(qc, f"all {n_raw} solutions outside joint limits")
        q = self._select(cands, qc, theta1_first=both or self._wide[0])
        res = self._residual(q, pv, rv)
        if not res <= self.params.residual_tol:
            return IKResult(tuple(qc), False, res, f"residual {res:.3g} > "
                            f"{self.params.residual_tol:.3g} (is R a rotation matrix?)")
        return IKResult(q, True, res, "")

    def nearest_reachable(self, p: Sequence[float], R) -> np.ndarray:
        """Nearest tool position (same orientation R) whose wrist centre is on or inside the
        workspace shell r_min <= |W - shoulder| <= r_max; p itself when already inside."""
        w = self.wrist_centre(p, R)
        rho = _hypot(_hypot(w[0], w[1]), w[2] - self._z_shoulder)
        if self._r_min <= rho <= self._r_max:
            return np.asarray(p, dtype=float).copy()
        return np.asarray(p, dtype=float) + (np.array(self._shell_point(tuple(w), rho)) - w)
