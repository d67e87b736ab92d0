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
Every returned solution is verified by the tool's forward kinematics (`vuf_description.rbd`,
`IKResult.residual`). The maths is compiled (`ik_kernel`, numba): `ArmIK` checks and converts
the inputs and turns the kernel's status into an `IKResult` (timing: bench/bench_ik.py,
docs/benchmarks.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import List, Optional, Sequence, Tuple

import numpy as np

from . import ik_kernel as K

Joints = Tuple[float, float, float, float, float, float]
_ND, _F64 = np.ndarray, np.dtype(np.float64)


def plain_arrays(p, R, q_current) -> bool:
    """True when (p, R, q_current) are float64 ndarrays of shapes (3,), (3, 3), (6,): what the
    kernels take as they are (both solvers' fast path); anything else goes through checking."""
    return (type(p) is _ND and type(R) is _ND and type(q_current) is _ND and p.dtype is _F64
            and R.dtype is _F64 and q_current.dtype is _F64 and p.shape == (3,)
            and R.shape == (3, 3) and q_current.shape == (6,))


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
    """Closed-form IK of a `robot_model.RobotModel` whose `wrist` geometry is the spherical-wrist
    family (packed once, at construction); FK and the residual check on its compiled chain.
    One preallocated workspace per solver: not thread-safe (one per node, as the RobotModel)."""

    closed_form = True

    def __init__(self, robot, params: IKParams = IKParams()) -> None:
        if robot.wrist is None:
            raise ValueError(f"ArmIK: not the spherical-wrist family ({robot.wrist_reason})")
        self.robot, self.geometry, self.params = robot, robot.wrist, params
        self.packed = K.pack(self.geometry, params, robot.chain, robot.tool_frame_array)
        self.work = K.Workspace(self.packed)
        self._lo, self._hi = tuple(self.geometry.lower), tuple(self.geometry.upper)

    def fk(self, q: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """Tool position (3,) and rotation (3, 3) in the base frame for joints q (rad)."""
        return self.robot.tool_pose(q)

    def wrist_centre(self, p: Sequence[float], R) -> np.ndarray:
        """W = p - (L5 + L6) z_tool."""
        return np.asarray(p, dtype=float) - self.packed[K.D6] * np.asarray(R, dtype=float)[:, 2]

    def nearest_reachable(self, p: Sequence[float], R) -> np.ndarray:
        """Nearest tool position (same orientation R) whose wrist centre is on or inside the
        workspace shell r_min <= |W - shoulder| <= r_max; p itself when already inside."""
        p, nearest = np.array(p, dtype=float), np.empty(3)
        rho = K.wrist_and_reach(self.packed, p, np.asarray(R, dtype=float), nearest)[0]
        return p if self.packed[K.RMIN] <= rho <= self.packed[K.RMAX] else nearest

    def _arrays(self, p, R, q_current):
        """(p, R, q) as float64 arrays, or an IKResult saying what is wrong with them."""
        pv, rv, qc = _floats(p, 3), _rotation_rows(R), _floats(q_current, 6)
        if qc is None or not _all_finite(qc):
            safe = [0.0] * 6
            if qc is not None:
                safe = [v if math.isfinite(v) else 0.0 for v in qc]
            safe = [min(max(v, lo), hi) for v, lo, hi in zip(safe, self._lo, self._hi)]
            return IKResult(tuple(safe), False, math.inf, "non-finite or wrong-length current joints")
        if pv is None or rv is None:
            return IKResult(tuple(qc), False, math.inf, "target must be a 3-vector and a 3x3 rotation")
        if not _all_finite(pv + rv):
            return IKResult(tuple(qc), False, math.inf, "non-finite target")
        return np.array(pv), np.array(rv).reshape(3, 3), np.array(qc)

    def solve_all(self, p: Sequence[float], R, q_current: Optional[Sequence[float]] = None
                  ) -> List[Joints]:
        """Every IK solution inside the joint ranges (empty if none or unreachable).

        q_current only matters at singularities (it supplies the kept theta1 / theta4).
        """
        arrays = self._arrays(p, R, (0.0,) * 6 if q_current is None else q_current)
        if isinstance(arrays, IKResult):
            return []
        w = self.work
        if K.solve(self.packed, *arrays, True, w.buffer) != K.OK:
            return []
        return [tuple(c) for c in w.cands[:int(w.info[K.I_N])].tolist()]

    def solve(self, p: Sequence[float], R, q_current: Sequence[float]) -> IKResult:
        """The solution nearest q_current (paper's rule: theta1 first), as an `IKResult`."""
        if not plain_arrays(p, R, q_current):
            arrays = self._arrays(p, R, q_current)
            if isinstance(arrays, IKResult):
                return arrays
            p, R, q_current = arrays
        w = self.work
        status = K.solve(self.packed, p, R, q_current, False, w.buffer)
        if status == K.OK:
            return solved(tuple(w.q.tolist()), w.info.item(K.I_RES))
        if status == K.NON_FINITE:
            return self._arrays(p, R, q_current)
        return failure(status, w.info, q_current, self.packed)


_new = object.__new__


def solved(q: Joints, residual: float) -> IKResult:
    """IKResult(q, True, residual, ""), built without the frozen dataclass's __init__: its
    five object.__setattr__ calls cost ~1 µs, a fifth of the IK budget (same object, same ==)."""
    result = _new(IKResult)
    result.__dict__.update(q=q, ok=True, residual=residual, reason="", nearest=None)
    return result


def failure(status: int, info: np.ndarray, q_current: np.ndarray, packed: np.ndarray) -> IKResult:
    """The IKResult of a failed `ik_kernel.solve` (q_current back, the reason in words)."""
    qc = tuple(q_current.tolist())
    if status == K.UNREACHABLE:
        rho = info[K.I_RHO]
        rel, bound = (">", packed[K.RMAX]) if info[K.I_FAR] else ("<", packed[K.RMIN])
        return IKResult(qc, False, math.inf, f"unreachable: wrist centre {rho:.3g} m from shoulder "
                        f"{rel} {bound:.3g} m", tuple(info[K.I_NEAR:K.I_NEAR + 3].tolist()))
    if status == K.LIMITS:
        return IKResult(qc, False, math.inf, f"all {int(info[K.I_RAW])} solutions outside joint limits")
    res = info.item(K.I_RES)
    return IKResult(qc, False, res, f"residual {res:.3g} > {packed[K.RTOL]:.3g} (is R a rotation matrix?)")
