"""How every per-step kernel of vuf-force is compiled: one decorator, the same options everywhere.

The per-step numerics (rigid-body dynamics, plant, IK, PID, fuzzy controller) are numba
``njit`` functions: numba compiles the one Python source to machine code, so there is no second
copy of any piece of maths, and ``NUMBA_DISABLE_JIT=1`` runs the very same source as plain
Python for debugging (DESIGN §10, issue 14). The compiled code is cached on disk next to the
source (``cache=True``): the compile happens on the first run after install, never again.

Options, and why:
- ``cache=True``: compile once per install, not per process (set-up ≤ 1 s when warm).
- ``fastmath=False``: results stay bit-comparable with the Python source and with Pinocchio;
  the core and graph backends run the same kernels, so ros = core holds to rounding.
- ``error_model="python"``: a division by zero raises, as the Python source does, instead of
  returning inf and letting a NaN travel silently into a torque.

`kernel` registers each decorated function (`kernels` lists them), so that a run can tell
whether they still have to be compiled and compile them ahead of a timed loop.
"""
from __future__ import annotations

import os
from typing import Callable, List

import numba

DISABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
_OPTIONS = dict(cache=True, fastmath=False, error_model="python", nogil=True)
_REGISTRY: List[Callable] = []


def kernel(fn: Callable = None, **options):
    """``numba.njit`` with our options (keyword overrides allowed); registers the dispatcher."""
    def wrap(f: Callable) -> Callable:
        compiled = numba.njit(**{**_OPTIONS, **options})(f)
        _REGISTRY.append(compiled)
        return compiled
    return wrap(fn) if fn is not None else wrap


def kernels() -> List[Callable]:
    """Every dispatcher decorated with `kernel` in the modules imported so far."""
    return list(_REGISTRY)
