"""How every per-step kernel of vuf-force is compiled: one decorator, the same options everywhere.

The per-step numerics (rigid-body dynamics, plant, IK, PID, fuzzy controller) are numba
``njit`` functions: numba compiles the one Python source to machine code, so there is no second
copy of any piece of maths, and ``NUMBA_DISABLE_JIT=1`` runs the very same source as plain
Python for debugging (DESIGN §10, issue 14). The compiled code is cached on disk (``cache=True``):
the compile happens on the first run after install (`make setup` does it, `vuf_bringup.precompile`),
never again.

Options, and why:
- ``cache=True``: compile once per install, not per process (set-up ≤ 1 s when warm).
- ``fastmath=False``: results stay bit-comparable with the Python source and with Pinocchio;
  the core and graph backends run the same kernels, so ros = core holds to rounding.
- ``error_model="python"``: a division by zero raises, as the Python source does, instead of
  returning inf and letting a NaN travel silently into a torque.

`kernel` registers each decorated function (`kernels` lists them), so that a run can tell
whether they still have to be compiled (`cold`, `compile_note`: the progress line and the
nodes' log say so) and load what is cached before a timed loop (`warm`).

Where the cache lives (numba's own rules, first that is writable): ``$NUMBA_CACHE_DIR``; the
``__pycache__`` beside each module (the editable install: ros_ws/src/<pkg>/<pkg>/__pycache__;
a colcon install: install/<pkg>/lib/python3.X/site-packages/<pkg>/__pycache__); the user's
``~/.cache/numba``. Set ``NUMBA_CACHE_DIR`` when the install and the home are read-only.
An entry is valid for one numba version, one source file content and one CPU model: another
machine, or an edited module, compiles again (and says so).

Reading the cache index uses numba internals (``Dispatcher._cache``, its index file): pinned
numba versions only (requirements.lock, docker/Dockerfile); tests/vuf_msgs_py/test_jit.py checks
them, so a numba upgrade that moves them fails there, not in a run.
"""
from __future__ import annotations

import os
from typing import Callable, Dict, List, Tuple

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


def kernel_name(dispatcher: Callable) -> str:
    fn = getattr(dispatcher, "py_func", dispatcher)
    return f"{fn.__module__}.{fn.__qualname__}"


def _compiled() -> List[Callable]:
    """The registered kernels that are numba dispatchers (none under NUMBA_DISABLE_JIT)."""
    return [d for d in _REGISTRY if hasattr(d, "_cache")]


def cached_signatures(dispatcher: Callable) -> List[tuple]:
    """The argument types numba's on-disk cache holds for `dispatcher` on this machine (this
    numba, this source file content, this CPU); [] when cold or when caching is off."""
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(cache, "_cache_file", None)
    if index is None:  # NullCache: cache=False
        return []
    magic = dispatcher.targetctx.codegen().magic_tuple()
    return [key[0] for key in index._load_index() if key[1] == magic]


def cache_dir(dispatcher: Callable) -> str:
    """Where numba keeps `dispatcher`'s cache ('' when it has none)."""
    cache = getattr(dispatcher, "_cache", None)
    return getattr(cache, "cache_path", "") or ""


def _stale(dispatcher: Callable) -> bool:
    """An index file is there but holds nothing for this numba, source content and CPU."""
    index = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    return index is not None and os.path.exists(index._index_path) and not cached_signatures(dispatcher)


def cold() -> List[str]:
    """Names of the registered kernels whose next call compiles (seconds, not microseconds):
    all of them when none has code cached for this machine (a fresh install), else those whose
    cache is stale (an edited module, another numba or CPU). A kernel only ever called from
    other kernels is compiled into them and never gets a cache of its own: no index file, and
    not counted once the others are cached."""
    kernels = _compiled()
    if not any(cached_signatures(d) for d in kernels):
        return [kernel_name(d) for d in kernels]
    return [kernel_name(d) for d in kernels if _stale(d)]


def compile_note() -> str:
    """What a progress line or a node's log says when kernels are still to be compiled ('' if none)."""
    missing = cold()
    if not missing:
        return ""
    return (f"compiling {len(missing)} numba kernel{'s' if len(missing) != 1 else ''} (first run after "
            f"install or after an edit; cached on disk for the next runs)")


def warm() -> Dict[str, int]:
    """Load every cached overload of every registered kernel now, so that the first step of a
    timed loop does not pay for it; {kernel name: overloads loaded}. A cold kernel stays cold
    (its argument types are known only from a call)."""
    loaded: Dict[str, int] = {}
    for dispatcher in _compiled():
        sigs = [s for s in cached_signatures(dispatcher) if s not in dispatcher.overloads]
        for sig in sigs:
            dispatcher.compile(sig)  # found in the cache: loaded, not compiled
        loaded[kernel_name(dispatcher)] = len(sigs)
    return loaded


def status() -> List[Tuple[str, int, int, str]]:
    """(name, signatures cached on disk, loaded in this process, cache directory) per kernel."""
    return [(kernel_name(d), len(cached_signatures(d)), len(d.overloads), cache_dir(d)) for d in _compiled()]
