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

The class builds the tables once (numpy); `table()` packs them into one float64 array (`packed.pack`,
parts read back with `packed.part`) and `centroid` is the numba kernel that evaluates them.
"""
from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np
from vuf_msgs_py.jit import kernel

from .fuzzy import augmented_integrals, seven_sets
from .packed import cols, pack, part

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
        self._table = _centroid_table(self)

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
        return centroid(self._table, np.asarray(cuts, dtype=float))

    def table(self) -> np.ndarray:
        """The packed tables (`C_*` parts) the kernels read."""
        return self._table


# parts of the packed centroid tables (order of `_centroid_table`)
(C_ISO_EDGES, C_ISO_COEF, C_ISO_N, C_OV_EDGES, C_OV_COEF, C_OV_N, C_OV_FULL, C_THR, C_MID, C_Z, C_SCAL,
 C_SUMS, C_SUMS_N, C_TENTS, C_TENTS_N, C_RISE, C_RISE_META, C_FALL, C_FALL_META, C_CELLS, C_CELLS_N) = range(21)
C_PARTS = 21


def _padded(rows: Sequence[Sequence[float]], width: int) -> np.ndarray:
    out = np.full((len(rows), width), np.inf)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def _coef_block(tables: Sequence[list], width: int) -> np.ndarray:
    out = np.zeros((len(tables) * width, 10))
    for i, coef in enumerate(tables):
        out[i * width:i * width + len(coef)] = np.asarray(coef)
    return out


def _centroid_table(c: "SevenSetCentroid") -> np.ndarray:
    """The tables of `c` as `C_*` parts (ragged lists padded to one width per part)."""
    iso_e = [e for e, _ in c.iso]
    le = max(map(len, iso_e))
    over = [t for store in (c.overlap_a, c.overlap_b, c.overlap_ab) for t in store]   # s * 6 + m
    ov_e = [e for e, _ in over]
    lo = max(map(len, ov_e))
    thr = [c.rise_thr, c.fall_thr, c.peak_thr, [max(a, b) for a, b in zip(c.rise_thr, c.fall_thr)]]

    def sums(items):
        width = max(len(s[1]) for s in items)
        return _padded([row for s in items for row in s[:4]], width), [[s[4] for s in items]]

    sums_rows, sums_n = sums(c.sums)
    tents_rows, tents_n = sums(c.tents)
    cells = np.zeros(((c.n - 1) * 3, 3))
    for k, cell in enumerate(c.cells):
        cells[3 * k:3 * k + len(cell)] = cell
    return pack([_padded(iso_e, le), _coef_block([t for _, t in c.iso], le), [[len(e) for e in iso_e]],
                 _padded(ov_e, lo), _coef_block([t for _, t in over], lo), [[len(e) for e in ov_e]],
                 c.overlap_full, thr, c.mid_cell, [c.z], [[c.n, c.h, c.inv_h, c.z0]],
                 sums_rows, sums_n, tents_rows, tents_n,
                 _padded([r for r, _ in c.rising], max(len(r) for r, _ in c.rising)),
                 [[len(r), b] for r, b in c.rising],
                 _padded([f for f, _ in c.falling], max(len(f) for f, _ in c.falling)),
                 [[len(f), b] for f, b in c.falling],
                 cells, [[len(cell) for cell in c.cells]]])


@kernel
def bisect_left(row, count, x):
    """bisect.bisect_left on row[:count]."""
    lo, hi = 0, count
    while lo < hi:
        mid = (lo + hi) // 2
        if row[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def _cubic(coef, r, c):
    """Area and moment of tabulated cubic row r (10 columns) at cut c."""
    q = 10 * r
    t = (c - coef[q]) * coef[q + 1]
    return (coef[q + 2] + t * (coef[q + 3] + t * (coef[q + 4] + t * coef[q + 5])),
            coef[q + 6] + t * (coef[q + 7] + t * (coef[q + 8] + t * coef[q + 9])))


@kernel
def centroid(t, cuts):
    """The shortcut path (module docstring) on packed tables t; `generic` where it does not hold
    (called from one place: each call site would be compiled in again)."""
    if _shortcut_holds(t, cuts):
        return _shortcut(t, cuts)
    return generic(t, cuts)


@kernel
def _shortcut_holds(t, cuts):
    """False where a crossing point may sit in a cell with a set vertex or an overlap kink."""
    thr, mid_cell, z, scal = part(t, C_THR), part(t, C_MID), part(t, C_Z), part(t, C_SCAL)
    h, inv_h, z0 = scal[1], scal[2], scal[3]
    prev_j = -2
    ca = 0.0
    for j in range(7):
        c = cuts[j]
        if c <= 0.0:
            continue
        if c < thr[21 + j] or c > thr[14 + j]:   # a crossing may sit in a vertex cell (rows of 7)
            if c < thr[j] and ((j > 0 and cuts[j - 1] > 0.0) or (j > 1 and cuts[j - 2] > 0.0)):
                return False
            if c < thr[7 + j] and ((j < 6 and cuts[j + 1] > 0.0) or (j < 5 and cuts[j + 2] > 0.0)):
                return False
            if c > thr[14 + j] and (cuts[j - 1] > 0.0 or cuts[j + 1] > 0.0):
                return False
        if prev_j == j - 1:
            m = j - 1
            left = j - 4.0
            ct = ca if ca < c else c
            if ct < 0.5 and ca < c and (c - ca < h or 1.0 - 2.0 * ca < h):
                k = int((left + ca - z0) * inv_h)   # cell of the overlap kink
                if left + c < z[k + 1] or left + 1.0 - ca < z[k + 1]:
                    return False
            elif ct < 0.5 and c < ca and (ca - c < h or 1.0 - 2.0 * c < h):
                k = int((left + 1.0 - c - z0) * inv_h)
                if left + 1.0 - ca > z[k] or left + c > z[k]:
                    return False
            elif ct >= 0.5 and (ca - 0.5 < h or c - 0.5 < h):
                if left + 1.0 - ca > mid_cell[2 * m] or left + c < mid_cell[2 * m + 1]:
                    return False
        prev_j = j
        ca = c
    return True


@kernel
def _shortcut(t, cuts):
    """Isolated-set cubics less the overlap cubics (module docstring), where `_shortcut_holds`."""
    iso_e, iso_c, iso_n = part(t, C_ISO_EDGES), part(t, C_ISO_COEF), part(t, C_ISO_N)
    ov_e, ov_c, ov_n, ov_full = part(t, C_OV_EDGES), part(t, C_OV_COEF), part(t, C_OV_N), part(t, C_OV_FULL)
    le, lo_w = cols(t, C_ISO_EDGES), cols(t, C_OV_EDGES)
    area = moment = 0.0
    prev_j = -2
    ca = 0.0
    for j in range(7):
        c = cuts[j]
        if c <= 0.0:
            continue
        da, dm = _cubic(iso_c, j * le + bisect_left(iso_e[j * le:], int(iso_n[j]), c) - 1, c)
        area += da
        moment += dm
        if prev_j == j - 1:
            # overlap of sets j-1 (cut ca, falling) and j (cut c, rising) on [left, left + 1]
            m = j - 1
            if ca < c:
                ct = ca
                s = 0
            elif c < ca:
                ct = c
                s = 1
            else:
                ct = c
                s = 2
            if ct >= 0.5:
                area -= ov_full[2 * m]
                moment -= ov_full[2 * m + 1]
            else:
                row = s * 6 + m
                da, dm = _cubic(ov_c, row * lo_w + bisect_left(ov_e[row * lo_w:], int(ov_n[row]), ct) - 1, ct)
                area -= da
                moment -= dm
        prev_j = j
        ca = c
    if area <= 0.0:
        return 0.0
    return moment / area


@kernel
def _sums_at(rows, width, r, count, c):
    """Grid sums of min(c, values) from sorted values and prefix sums (rows r .. r + 3)."""
    q = r * width
    i = bisect_left(rows[q:], count, c)
    return rows[q + width + i] + c * (count - i), rows[q + 2 * width + i] + c * rows[q + 3 * width + i]


@kernel
def generic(t, cuts):
    """Exact in every configuration: grid sums by prefix sums, crossing points one by one."""
    sums, sums_n, tents, tents_n = part(t, C_SUMS), part(t, C_SUMS_N), part(t, C_TENTS), part(t, C_TENTS_N)
    rise, rise_meta, fall, fall_meta = part(t, C_RISE), part(t, C_RISE_META), part(t, C_FALL), part(t, C_FALL_META)
    z, scal = part(t, C_Z), part(t, C_SCAL)
    n, h = int(scal[0]), scal[1]
    sums_w, tents_w, rise_w, fall_w = cols(t, C_SUMS), cols(t, C_TENTS), cols(t, C_RISE), cols(t, C_FALL)
    s0 = s1 = 0.0
    cell = np.empty(14, dtype=np.int64)    # crossing points: at most one rising, one falling per set
    frac = np.empty(14)
    count = 0
    prev = False
    for j in range(7):
        c = cuts[j]
        if c <= 0.0:
            prev = False
            continue
        a, b = _sums_at(sums, sums_w, 4 * j, int(sums_n[j]), c)
        s0 += a
        s1 += b
        if prev:
            ct = c if c < cuts[j - 1] else cuts[j - 1]
            a, b = _sums_at(tents, tents_w, 4 * (j - 1), int(tents_n[j - 1]), ct)
            s0 -= a
            s1 -= b
        prev = True
        if j > 0:
            r, length, base = rise[j * rise_w:], int(rise_meta[2 * j]), int(rise_meta[2 * j + 1])
            i = bisect_left(r, length, c)
            if 0 < i < length:
                cell[count], frac[count] = base + i - 1, (c - r[i - 1]) / (r[i] - r[i - 1])
                count += 1
        if j < 6:
            f, length, top = fall[j * fall_w:], int(fall_meta[2 * j]), int(fall_meta[2 * j + 1])
            i = bisect_left(f, length, c)
            if 0 < i < length:
                cell[count], frac[count] = top - i, (c - f[i]) / (f[i - 1] - f[i])
                count += 1
    if s0 <= 0.0:
        return 0.0
    a_first, a_last = cuts[0], cuts[6]
    area = h * (s0 - 0.5 * (a_first + a_last))
    moment = (h * (s1 - 0.5 * (z[0] * a_first + z[n - 1] * a_last)) + h * h / 6.0 * (a_first - a_last))
    for i in range(1, count):              # insertion sort by (cell, fraction), as sorting the pairs
        k, s = cell[i], frac[i]
        p = i - 1
        while p >= 0 and (cell[p] > k or (cell[p] == k and frac[p] > s)):
            cell[p + 1], frac[p + 1] = cell[p], frac[p]
            p -= 1
        cell[p + 1], frac[p + 1] = k, s
    d_area, d_moment = _insertions(t, cell, frac, count, cuts)
    area += d_area
    moment += d_moment
    return moment / area if area > 0.0 else 0.0


@kernel
def _insertions(t, cell, frac, count, cuts):
    """Area and moment added by inserting crossing points (sorted by cell, then fraction)."""
    cells, cells_n, z, h = part(t, C_CELLS), part(t, C_CELLS_N), part(t, C_Z), part(t, C_SCAL)[1]
    d_area = d_moment = 0.0
    last_cell = -1
    left_s = left_v = 0.0
    for p in range(count):
        k, s = cell[p], frac[p]
        ak = ak1 = ac = 0.0
        for r in range(3 * k, 3 * k + int(cells_n[k])):
            c = cuts[int(cells[3 * r])]
            if c > 0.0:
                ta, tb = cells[3 * r + 1], cells[3 * r + 2]
                ak = max(ak, min(c, ta))
                ak1 = max(ak1, min(c, tb))
                ac = max(ac, min(c, ta + (tb - ta) * s))
        if k != last_cell:
            left_s, left_v = 0.0, ak
        width = 1.0 - left_s
        if width > 0.0:
            delta = ac - (left_v + (ak1 - left_v) * (s - left_s) / width)
            part_area = 0.5 * h * width * delta
            d_area += part_area
            d_moment += part_area * (3.0 * z[k] + h * (left_s + s + 1.0)) / 3.0
        last_cell, left_s, left_v = k, s, ac
    return d_area, d_moment
