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

Where the cache lives: one directory per content of our kernel sources, ``<root>/<digest>``, set
as numba's ``config.CACHE_DIR`` before any kernel is decorated. Why: numba keys a cached kernel
on its own file only, so after an edit of a kernel another module's kernel calls (or an update
of the install) the caller would keep running the old callee's code, silently. The digest
covers every module of our packages that compiles kernels (`kernel_sources`), so any change
there starts from a cold cache (and says so). ``<root>`` is ``$NUMBA_CACHE_DIR`` when set, else
``numba-cache/`` beside this module (the editable install: ros_ws/src/vuf_msgs_py/vuf_msgs_py/;
a colcon install: its site-packages), else ``~/.cache/vuf-force/numba`` when that is read-only.
The `KEEP_DIGESTS` newest digests are kept, older ones removed. An entry is valid for one numba
version and one CPU model: another machine compiles again (and says so).

Reading the cache index uses numba internals (``Dispatcher._cache``, its index file): pinned
numba versions only (requirements.lock, docker/Dockerfile); tests/vuf_msgs_py/test_jit.py checks
them, so a numba upgrade that moves them fails there, not in a run.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import shutil
import sys
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Tuple


@contextlib.contextmanager
def _hidden(module: str) -> Iterator[None]:
    """Inside, `import <module>` raises ImportError at once, importing nothing (unless the module
    is imported already): how numba is kept from optional imports it only probes for."""
    if module in sys.modules:
        yield
        return
    sys.modules[module] = None
    try:
        yield
    finally:
        if module in sys.modules and sys.modules[module] is None:
            del sys.modules[module]


# numba's coverage support imports `coverage` when it is installed (here colcon-core pulls it in
# through pytest-cov): 0.1-0.2 s of every process's start. It only matters to a process that
# measures coverage, and such a process imports coverage before numba (pytest-cov, or coverage's
# .pth for subprocesses), so it is hidden only when it is not imported yet.
with _hidden("coverage"):
    import numba
    import numba.core.config  # noqa: F401  (numba.config.CACHE_DIR is read when a kernel is decorated)

DISABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
_OPTIONS = dict(cache=True, fastmath=False, error_model="python", nogil=True)
_REGISTRY: List[Callable] = []
PACKAGES = ("vuf_msgs_py", "vuf_description", "vuf_arm_sim", "vuf_controller", "vuf_bringup")
KEEP_DIGESTS = 3
_MARKERS = (b"vuf_msgs_py.jit import", b"from .jit import")


def kernel_sources() -> List[Path]:
    """Every module of our packages that compiles kernels (imports this decorator), and this one."""
    found = [Path(__file__).resolve()]
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)  # locates the package without importing it
        for folder in (spec.submodule_search_locations or []) if spec else []:
            for path in sorted(Path(folder).glob("*.py")):
                if path.resolve() not in found and any(m in path.read_bytes() for m in _MARKERS):
                    found.append(path.resolve())
    return found


def source_digest() -> str:
    """A digest of the kernel sources' contents (names and bytes)."""
    h = hashlib.sha256()
    for path in kernel_sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return os.access(folder, os.W_OK)
    except OSError:
        return False


def cache_root() -> Path:
    """Where vuf-force keeps what it computes once per install (numba's kernels by source
    digest; `vuf_controller.table_cache`'s tables)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    beside = Path(__file__).resolve().parent / "numba-cache"
    return beside if _writable(beside) else Path.home() / ".cache" / "vuf-force" / "numba"


def _prune(root: Path, keep: str) -> None:
    """Remove all but the KEEP_DIGESTS newest digest directories (never `keep`)."""
    try:
        olds = sorted((d for d in root.iterdir() if d.is_dir() and d.name != keep and len(d.name) == 16),
                      key=lambda d: d.stat().st_mtime, reverse=True)[KEEP_DIGESTS - 1:]
    except OSError:
        return
    for old in olds:
        shutil.rmtree(old, ignore_errors=True)


def _use_digest_cache() -> str:
    root = cache_root()
    digest = source_digest()
    folder = root / digest
    folder.mkdir(parents=True, exist_ok=True)
    os.utime(folder)
    _prune(root, digest)
    numba.config.CACHE_DIR = str(folder)
    return str(folder)


def _array_maths_without_scipy() -> None:
    """Import numba's array maths with SciPy's BLAS hidden from it.

    `numba.np.arraymath` asks at import whether SciPy's BLAS is installed (`_check_blas`), and
    asking imports `scipy.linalg`: 0.2 s of every process's first kernel load (each node, each
    core run; docs/benchmarks.md, bench_loop_rtf). The answer only picks the inner product of
    np.correlate and np.convolve, which no kernel of ours calls; np.dot and np.linalg look for
    BLAS again when a function using them is compiled, after this (SciPy then imports as usual).
    No kernel of ours calls BLAS or LAPACK (ik_dls writes its solve and norms out), so a run
    never imports scipy.linalg (numba's own import still checks the version of the scipy
    package, ~20 ms): tests/vuf_msgs_py/test_jit.py checks both."""
    if "numba.np.arraymath" in sys.modules:
        return
    with _hidden("scipy.linalg.cython_blas"):
        import numba.np.arraymath  # noqa: F401


if not DISABLED:
    _array_maths_without_scipy()
CACHE_DIR = "" if DISABLED else _use_digest_cache()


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
