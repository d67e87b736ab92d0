"""Many small tables as one float64 array, so that a kernel takes one argument for all of them
(numba's dispatch costs ~0.15 us per array argument, the controller step's budget is 5 us).

Layout: a header of (offset, rows, cols) per part, then each part in C order; offsets count
from the array's own start, so a packed array stored as a row of another one still reads.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from vuf_msgs_py.jit import kernel


def pack(parts: Sequence[np.ndarray]) -> np.ndarray:
    """One float64 array: a header of (offset, rows, cols) per part, then each part, C order."""
    parts = [np.atleast_2d(np.asarray(p, dtype=float)) for p in parts]
    header = np.zeros(3 * len(parts))
    offset = header.size
    for i, p in enumerate(parts):
        header[3 * i:3 * i + 3] = offset, p.shape[0], p.shape[1]
        offset += p.size
    return np.concatenate([header] + [p.ravel() for p in parts])


@kernel
def part(t, i):
    """Part i of a `pack`ed array, flat (row r, column k at [r * cols + k]): a 1-D slice costs
    ~3 ns in a kernel, a reshape to 2-D ~50 ns (numba calls a C helper), and a step reads ~30."""
    o, r, c = int(t[3 * i]), int(t[3 * i + 1]), int(t[3 * i + 2])
    return t[o:o + r * c]


@kernel
def cols(t, i):
    """The number of columns of part i."""
    return int(t[3 * i + 2])


@kernel
def part2d(t, i):
    """Part i as its 2-D view (for code off the per-step path, or a lookup that needs rows)."""
    o, r, c = int(t[3 * i]), int(t[3 * i + 1]), int(t[3 * i + 2])
    return t[o:o + r * c].reshape(r, c)
