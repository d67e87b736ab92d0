"""Fast exact centroid for FC2: seven clipped NB..PB sets on a uniform grid, no per-step arrays.

Computes the number `fuzzy.augmented_centroid` computes (grid plus cut crossings, piecewise
linear, trapezoid area and moment; equal to skfuzzy's control API) from a few scalar operations.
At any point at most two adjacent sets are non-zero, so the aggregate is

    A = sum_j min(c_j, T_j) - sum_(j, j+1) min(c_j, c_j+1, T_j, T_j+1)      (max = a + b - min)

and the trapezoid sums are linear in the point values:

* each set's own contribution (its clipped grid values plus the crossing points it inserts),
  as a function of its cut alone, is a cubic in c between consecutive sampled values of the
  set: tabulated once from the general engine (one bisect and two Horner steps per call);
* the overlap term ("tent") needs only grid sums, linear in the smaller cut between the tent's
  sampled values; where the neighbour dominates, a set's cut kink vanishes from A and the
  triangle its crossing point added (h^2/2 * s(1 - s)) must come off again.  Both together are
  again cubics in the smaller cut, tabulated per overlap.

Configurations where these shortcuts do not hold (a crossing point in a grid cell that holds a
set vertex and a second active set, or in the cell of an overlap kink) take the general path
(`_generic`: prefix sums for the grid, crossing points inserted one by one), exact in every
case.  In a closed-loop run they are ~5 % of the steps, almost all at the noise-free steady
state, where cuts of 1e-12 sit next to a vertex.  Fast and general paths agree to ~1e-14.
"""
from __future__ import annotations

from bisect import bisect_left
from typing import List, Sequence, Tuple

import numpy as np

from .fuzzy import augmented_integrals, seven_sets

HALF_WIDTH = 3.0  # normalised output universe [-3, 3] (V_init of Eq. 25)
_MARGIN = 1e-9
_TAU = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
_VANDER_INV = np.linalg.inv(np.vander(_TAU, 4, increasing=True))
_ALL = tuple(range(7))


def _sorted_sums(values: np.ndarray, z: np.ndarray) -> Tuple[list, list, list, list, int]:
    order = np.argsort(values, kind="stable")
    v, zz = values[order], z[order]
    p0 = np.concatenate([[0.0], np.cumsum(v)])
    p1 = np.concatenate([[0.0], np.cumsum(zz * v)])
    q = np.concatenate([np.cumsum(zz[::-1])[::-1], [0.0]])
    return v.tolist(), p0.tolist(), p1.tolist(), q.tolist(), len(v)


def _fit_cubics(edges: np.ndarray, f) -> list:
    """(lo, 1/width, 4 area coefficients, 4 moment coefficients) per interval of `edges`."""
    lo, hi = edges[:-1], edges[1:]
    c = lo[:, None] + _TAU[None, :] * (hi - lo)[:, None]
    area, moment = f(c.ravel())
    ca = area.reshape(-1, 4) @ _VANDER_INV.T
    cm = moment.reshape(-1, 4) @ _VANDER_INV.T
    at_zero = lo == 0.0
    ca[at_zero, 0] = cm[at_zero, 0] = 0.0   # exactly 0 at cut 0: keeps tiny areas relatively exact
    return [(float(lo[i]), 1.0 / float(hi[i] - lo[i]), *map(float, ca[i]), *map(float, cm[i]))
            for i in range(len(lo))]


def _isolated_table(z: np.ndarray, mf_j: np.ndarray) -> Tuple[list, list]:
    """Piecewise-cubic (in the cut) area and moment of one clipped set alone."""
    u = np.unique(mf_j[mf_j > 0.0])
    edges = np.concatenate([[0.0], u])
    coef = _fit_cubics(edges, lambda c: augmented_integrals(z, mf_j[None, :], c[:, None]))
    top_a, top_m = augmented_integrals(z, mf_j[None, :], np.array([[1.0]]))
    coef.append((float(u[-1]), 0.0, float(top_a[0]), 0.0, 0.0, 0.0, float(top_m[0]), 0.0, 0.0, 0.0))
    return edges.tolist(), coef


class SevenSetCentroid:
    """Centroid on [-3, 3] (grid of `grid_points`) of max_j min(cut_j, set_j), j = NB..PB."""

    def __init__(self, grid_points: int) -> None:
        n = int(grid_points)
        z = np.linspace(-HALF_WIDTH, HALF_WIDTH, n)
        mf = np.array([s(z) for _, s in seven_sets(HALF_WIDTH)])
        self.n, self.h = n, 2.0 * HALF_WIDTH / (n - 1)
        self.inv_h = 1.0 / self.h
        self.z0 = float(z[0])
        self.z = z.tolist()
        self.iso = [_isolated_table(z, mf[j]) for j in range(7)]
        self._init_vertices(z)
        self._init_generic(z, mf)
        self._init_overlaps()
        self.fast = self._make_fast()

    def _init_vertices(self, z: np.ndarray) -> None:
        """Thresholds on a cut beyond which a crossing lands in a cell holding a set vertex."""
        va, vb = {}, {}
        for v in range(-2, 3):
            k = int(np.searchsorted(z, v, side="right")) - 1
            a, b = v - float(z[k]), float(z[min(k + 1, self.n - 1)]) - v
            on_grid = min(a, b) <= 1e-12 * self.h
            va[v], vb[v] = (0.0, 0.0) if on_grid else (a, b)
        self.rise_thr, self.fall_thr, self.peak_thr = [], [], []
        for j in range(7):
            m = j - 3
            rise = vb.get(m - 1, 0.0) if j > 0 else 0.0
            fall = va.get(m + 1, 0.0) if j < 6 else 0.0
            self.rise_thr.append(rise + _MARGIN if rise > 0.0 else 0.0)
            self.fall_thr.append(fall + _MARGIN if fall > 0.0 else 0.0)
            peak = max(va.get(m, 0.0), vb.get(m, 0.0)) if 0 < j < 6 else 0.0
            self.peak_thr.append(1.0 - peak - _MARGIN if peak > 0.0 else 2.0)
        self.mid_cell = []
        for m in range(6):
            k = int(((m - 3.0 + 0.5) - self.z0) * self.inv_h)
            self.mid_cell.append((self.z[k], self.z[k + 1]))

    def _init_generic(self, z: np.ndarray, mf: np.ndarray) -> None:
        n = self.n
        self.sums = []
        self.rising: List[Tuple[list, int]] = []
        self.falling: List[Tuple[list, int]] = []
        for j in range(7):
            support = np.nonzero(mf[j] > 0.0)[0]
            self.sums.append(_sorted_sums(mf[j, support], z[support]))
            peak, lo, hi = int(np.argmax(mf[j])), int(support[0]), int(support[-1])
            self.rising.append((mf[j, max(lo - 1, 0):peak + 1].tolist(), max(lo - 1, 0)))
            self.falling.append((mf[j, peak:min(hi + 2, n)][::-1].tolist(), min(hi + 1, n - 1)))
        self.tents = []
        for j in range(6):
            both = np.nonzero((mf[j] > 0.0) & (mf[j + 1] > 0.0))[0]
            self.tents.append(_sorted_sums(np.minimum(mf[j, both], mf[j + 1, both]), z[both]))
        self.cells = [tuple((j, float(mf[j, k]), float(mf[j, k + 1])) for j in range(7)
                            if mf[j, k] > 0.0 or mf[j, k + 1] > 0.0) for k in range(n - 1)]

    def _init_overlaps(self) -> None:
        """Per overlap (sets m, m+1), as cubics in the smaller cut ct < 0.5: the tent's grid sums
        plus the triangle(s) of the hidden cut kink(s): 'a' hides set m's, 'b' set m+1's, 'ab' both."""
        h, z0, z = self.h, self.z0, np.asarray(self.z)
        self.overlap_a, self.overlap_b, self.overlap_ab, self.overlap_full = [], [], [], []
        for m in range(6):
            values, p0, p1, q, count = (np.asarray(x) if isinstance(x, list) else x for x in self.tents[m])
            left = m - 3.0

            def tent(ct, values=values, p0=p0, p1=p1, q=q, count=count):
                i = np.searchsorted(values, ct, side="left")
                return h * (p0[i] + ct * (count - i)), h * (p1[i] + ct * q[i])

            def hidden(x):
                t = (x - z0) / h
                k = np.floor(t).astype(int)
                s = t - k
                d = 0.5 * h * h * s * (1.0 - s)
                return d, d * (z[k] + h * (1.0 + s) / 3.0)

            def make(sides, left=left, tent=tent):
                def f(ct):
                    a, mo = tent(ct)
                    for side in sides:
                        da, dm = hidden(left + 1.0 - ct if side == "a" else left + ct)
                        a, mo = a + da, mo + dm
                    return a, mo
                return f

            edges = np.unique(np.concatenate([[0.0, 0.5], values[values < 0.5]]))
            for store, sides in ((self.overlap_a, "a"), (self.overlap_b, "b"), (self.overlap_ab, "ab")):
                store.append((edges.tolist(), _fit_cubics(edges, make(sides))))
            full_a, full_m = tent(np.array([1.0]))
            self.overlap_full.append((float(full_a[0]), float(full_m[0])))

    def __call__(self, cuts: Sequence[float]) -> float:
        """Centroid for cuts (7 floats in [0, 1], NB..PB); 0.0 when nothing fires."""
        return self.fast(_ALL, cuts)

    def _make_fast(self):
        """The shortcut path as a closure (locals, no attribute look-ups: it runs twice per step)."""
        iso, mid_cell, z, z0, inv_h, h = self.iso, self.mid_cell, self.z, self.z0, self.inv_h, self.h
        over_a, over_b, over_ab, over_full = self.overlap_a, self.overlap_b, self.overlap_ab, self.overlap_full
        foot_rise, foot_fall, peak_thr = self.rise_thr, self.fall_thr, self.peak_thr
        foot_any = [max(a, b) for a, b in zip(foot_rise, foot_fall)]
        iso_edges = [edges for edges, _ in iso]
        iso_coef = [coef for _, coef in iso]
        generic = self._generic

        def fast(active: Sequence[int], cuts: Sequence[float]) -> float:
            """Centroid from candidate labels (ascending; zero cuts are skipped) and the 7 cuts."""
            area = moment = 0.0
            prev_j = -2
            ca = 0.0
            for j in active:
                c = cuts[j]
                if c <= 0.0:
                    continue
                if c < foot_any[j] or c > peak_thr[j]:   # a crossing may sit in a vertex cell
                    if c < foot_rise[j] and ((j > 0 and cuts[j - 1] > 0.0) or (j > 1 and cuts[j - 2] > 0.0)):
                        return generic(cuts)
                    if c < foot_fall[j] and ((j < 6 and cuts[j + 1] > 0.0) or (j < 5 and cuts[j + 2] > 0.0)):
                        return generic(cuts)
                    if c > peak_thr[j] and (cuts[j - 1] > 0.0 or cuts[j + 1] > 0.0):
                        return generic(cuts)
                lo, inv, a0, a1, a2, a3, m0, m1, m2, m3 = iso_coef[j][bisect_left(iso_edges[j], c) - 1]
                t = (c - lo) * inv
                area += a0 + t * (a1 + t * (a2 + t * a3))
                moment += m0 + t * (m1 + t * (m2 + t * m3))
                if prev_j == j - 1:
                    # overlap of sets j-1 (cut ca, falling) and j (cut c, rising) on [left, left + 1]
                    m = j - 1
                    left = j - 4.0
                    if ca < c:
                        ct = ca
                        table = over_a[m]
                        if ct < 0.5 and (c - ca < h or 1.0 - 2.0 * ca < h):
                            k = int((left + ca - z0) * inv_h)   # cell of the overlap kink
                            if left + c < z[k + 1] or left + 1.0 - ca < z[k + 1]:
                                return generic(cuts)
                    elif c < ca:
                        ct = c
                        table = over_b[m]
                        if ct < 0.5 and (ca - c < h or 1.0 - 2.0 * c < h):
                            k = int((left + 1.0 - c - z0) * inv_h)
                            if left + 1.0 - ca > z[k] or left + c > z[k]:
                                return generic(cuts)
                    else:
                        ct = c
                        table = over_ab[m]
                    if ct >= 0.5:
                        if ca - 0.5 < h or c - 0.5 < h:
                            cell_lo, cell_hi = mid_cell[m]
                            if left + 1.0 - ca > cell_lo or left + c < cell_hi:
                                return generic(cuts)
                        fa, fm = over_full[m]
                        area -= fa
                        moment -= fm
                    else:
                        edges, coef = table
                        lo, inv, a0, a1, a2, a3, m0, m1, m2, m3 = coef[bisect_left(edges, ct) - 1]
                        t = (ct - lo) * inv
                        area -= a0 + t * (a1 + t * (a2 + t * a3))
                        moment -= m0 + t * (m1 + t * (m2 + t * m3))
                prev_j = j
                ca = c
            if area <= 0.0:
                return 0.0
            return moment / area

        return fast

    def _generic(self, cuts: Sequence[float]) -> float:
        """Exact in every configuration: grid sums by prefix sums, crossing points one by one."""
        s0 = s1 = 0.0
        points = []
        prev = False
        for j in range(7):
            c = cuts[j]
            if c <= 0.0:
                prev = False
                continue
            v, p0, p1, q, count = self.sums[j]
            i = bisect_left(v, c)
            s0 += p0[i] + c * (count - i)
            s1 += p1[i] + c * q[i]
            if prev:
                ct = c if c < cuts[j - 1] else cuts[j - 1]
                v, p0, p1, q, count = self.tents[j - 1]
                i = bisect_left(v, ct)
                s0 -= p0[i] + ct * (count - i)
                s1 -= p1[i] + ct * q[i]
            prev = True
            if j > 0:
                r, base = self.rising[j]
                i = bisect_left(r, c)
                if 0 < i < len(r):
                    points.append((base + i - 1, (c - r[i - 1]) / (r[i] - r[i - 1])))
            if j < 6:
                f, top = self.falling[j]
                i = bisect_left(f, c)
                if 0 < i < len(f):
                    points.append((top - i, (c - f[i]) / (f[i - 1] - f[i])))
        if s0 <= 0.0:
            return 0.0
        h = self.h
        a_first, a_last = cuts[0], cuts[6]
        area = h * (s0 - 0.5 * (a_first + a_last))
        moment = (h * (s1 - 0.5 * (self.z[0] * a_first + self.z[-1] * a_last))
                  + h * h / 6.0 * (a_first - a_last))
        points.sort()
        d_area, d_moment = self._insertions(points, cuts)
        area += d_area
        moment += d_moment
        return moment / area if area > 0.0 else 0.0

    def _insertions(self, points: list, cuts: Sequence[float]) -> Tuple[float, float]:
        """Area and moment added by inserting crossing points (sorted by cell, then fraction)."""
        h, z = self.h, self.z
        d_area = d_moment = 0.0
        last_cell = -1
        left_s = left_v = 0.0
        for k, s in points:
            ak = ak1 = ac = 0.0
            for j, ta, tb in self.cells[k]:
                c = cuts[j]
                if c > 0.0:
                    ak = max(ak, min(c, ta))
                    ak1 = max(ak1, min(c, tb))
                    ac = max(ac, min(c, ta + (tb - ta) * s))
            if k != last_cell:
                left_s, left_v = 0.0, ak
            width = 1.0 - left_s
            if width > 0.0:
                delta = ac - (left_v + (ak1 - left_v) * (s - left_s) / width)
                part = 0.5 * h * width * delta
                d_area += part
                d_moment += part * (3.0 * z[k] + h * (left_s + s + 1.0)) / 3.0
            last_cell, left_s, left_v = k, s, ac
        return d_area, d_moment
