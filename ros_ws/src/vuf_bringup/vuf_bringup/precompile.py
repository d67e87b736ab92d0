"""Compile every numba kernel once, before any run needs it: ``python -m vuf_bringup.precompile``.

`make setup` runs it (so `make test`, CI and a user's first `vuf run` find the cache warm), and
`ensure_compiled` runs it from `vuf run` / `vuf compare` / `vuf paper` / `vuf sweep` when the
cache is cold (a fresh install elsewhere, an edited kernel, another CPU), saying so on the
progress line first: a cold compile takes tens of seconds, and in a sweep every worker would
otherwise compile the same kernels at once.

A kernel's argument types are only known from a call, so the compile is a set of short core
runs that call every kernel the way the runs do: each strategy on each arm, a real F/T sensor,
every shipped surface. What is cached is numba's business (`vuf_msgs_py.jit`).

A kernel that no process has called yet has no index file, so `jit.cold` cannot tell it from
one compiled into its callers: after an edit, a process that ran only some kernels (a node, a
test) leaves the others uncompiled and the cache looking warm. So the warm-up runs, once they
have all passed, leave a marker in the cache directory (`complete_marker`, one per numba
version and CPU), and a cache without it is completed first: the kernels already there load
in milliseconds, the missing ones compile.
"""
from __future__ import annotations

import hashlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple

from vuf_msgs_py import jit

import numba  # noqa: E402  (after jit: it imports numba the way our processes do)

WARMUP_S = 2.0  # of sim time: long enough to reach contact on every surface (see test_run_backends.SHORT)
# a real sensor: bias, tool gravity, noise, drift, and the controller's zeroing and compensation
REAL_SENSOR = ("sensor.bias=[0.5, -0.3, 0.8, 0.02, -0.01, 0.03]", "sensor.tool_mass=0.5",
               "sensor.tool_com=[0.01, 0.0, 0.05]", "sensor.noise_std=0.02", "sensor.seed=7",
               "sensor.drift_walk=[0.01, 0.01, 0.01, 0.001, 0.001, 0.001]", "ft.tool_mass=0.5",
               "ft.tool_com=[0.01, 0.0, 0.05]")


def import_kernels() -> None:
    """Import the modules whose kernels a run calls (the core backend imports all three stages)."""
    from . import core_backend  # noqa: F401


def warmup_runs() -> List[Tuple[str, Sequence[str], str]]:
    """(scenario, overrides, strategy) of the short runs that call every kernel."""
    from vuf_description.arms import ARMS, DEFAULT_ARM_NAME
    from vuf_msgs_py.state_layout import STRATEGY_IDS

    from . import scenario as scenarios

    runs = [("incline", (f"plant.arm={arm}",) if arm != DEFAULT_ARM_NAME else (), strategy)
            for arm in ARMS for strategy in STRATEGY_IDS]
    runs.append(("incline", REAL_SENSOR, "vuf_mraic"))
    runs += [(name, (), "vuf_mraic") for name in scenarios.shipped() if name != "incline"]
    return runs


def precompile() -> float:
    """Run `warmup_runs` (each kernel compiled and cached at its first call, each argument type
    a run passes included); wall seconds taken."""
    from . import scenario as scenarios
    from .core_backend import run_core

    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="vuf-precompile-") as tmp:
        for i, (name, overrides, strategy) in enumerate(warmup_runs()):
            sc = scenarios.load(name, list(overrides), strategy=strategy, duration=WARMUP_S)
            run_core(sc, Path(tmp) / str(i))
    return time.monotonic() - start


INCOMPLETE_NOTE = ("compiling what the numba kernel cache may lack (nothing records that every kernel was "
                   "compiled into it since the last edit; cached on disk for the next runs)")


def complete_marker() -> Optional[Path]:
    """The file the warm-up runs leave in numba's cache directory once every kernel is compiled
    there for this numba and this CPU; None without a compiled kernel or a cache directory."""
    compiled = [d for d in jit.kernels() if hasattr(d, "_cache")]
    if not compiled or not numba.config.CACHE_DIR:
        return None
    machine = repr(compiled[0].targetctx.codegen().magic_tuple()).encode()  # what numba keys its index on
    return Path(numba.config.CACHE_DIR) / f"complete-{numba.__version__}-{hashlib.sha256(machine).hexdigest()[:12]}"


def ensure_compiled(say: Optional[Callable[[str], None]] = None) -> bool:
    """Compile first if any kernel is cold or the cache lacks `complete_marker`, saying so
    through `say`; True if it compiled."""
    say = say or (lambda text: print(text, file=sys.stderr, flush=True))
    import_kernels()
    note = jit.compile_note()
    marker = complete_marker()
    if not note and (marker is None or marker.exists()):
        return False
    say(note or INCOMPLETE_NOTE)
    took = precompile()
    left = jit.cold()
    if marker is not None and not left:
        try:
            marker.touch()
        except OSError as err:  # numba wrote there, so rarely; the next run completes the cache again
            say(f"could not mark the kernel cache complete ({err})")
    where = sorted({row[3] for row in jit.status()})
    say(f"compiled in {took:.1f} s" + (f"; still stale (not called by the warm-up runs): {left}" if left else "")
        + (f"; cache: {', '.join(where)}" if len(where) <= 2 else f"; cache: {jit.CACHE_DIR or 'none'}"))
    return True


def main(argv: Optional[Sequence[str]] = None) -> int:
    import_kernels()
    kernels = jit.status()
    if not ensure_compiled(print):
        print(f"numba kernels: {len(kernels)} registered, nothing to compile (cached for this machine)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
