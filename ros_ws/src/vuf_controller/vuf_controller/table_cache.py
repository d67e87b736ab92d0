"""Tables computed once per install, kept on disk beside numba's kernels.

The controller's fuzzy tables (FC1's phi at 2401 points, FC2's centroid and rule tables) take
0.6-1.1 s to build in every process that steps a controller: each node start, each core run,
each sweep worker, each test that starts a node. They depend only on a few parameters (FC1's
sigmas, the grid, the rule base) and on the code that builds them, so they are stored as
`.npy` files keyed by a digest of both, and a process that finds its file loads it in ~1 ms.

Why this is safe:
- the key covers the bytes of every module that builds the tables (`BUILDERS`) and the
  values the builder receives, so an edited builder or another rule base never reads a stale
  table;
- a file is written to a temporary name and renamed, so a reader sees a whole file or none;
- a file that does not load (truncated, foreign) is built again and replaced: a cache, never
  a result of its own (tests/vuf_controller/test_table_cache.py compares loaded and built
  tables bit for bit).

The newest `KEEP_FILES` files are kept, older ones removed.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
from vuf_msgs_py import jit

BUILDERS = ("fuzzy.py", "centroid.py", "vuf_fuzzy.py", "packed.py", "rulebase.py", "table_cache.py")
KEEP_FILES = 64
SUFFIX = ".npy"


@lru_cache(maxsize=1)
def _builders_digest() -> bytes:
    h = hashlib.sha256(np.__version__.encode() + b"\0")  # the builders' arithmetic is numpy's
    here = Path(__file__).resolve().parent
    for name in BUILDERS:
        h.update(name.encode() + b"\0" + (here / name).read_bytes() + b"\0")
    return h.digest()


def key(kind: str, *values: object) -> str:
    """The file name stem for a table of `kind` built from `values` (their repr) by this code."""
    h = hashlib.sha256(_builders_digest())
    h.update(kind.encode() + b"\0" + repr(values).encode())
    return f"{kind}-{h.hexdigest()[:24]}"


def folder() -> Path:
    return jit.cache_root() / "tables"


def array(stem: str, build: Callable[[], np.ndarray]) -> np.ndarray:
    """The float64 array stored as `stem`, or `build()` stored there now (read-only either way)."""
    path = folder() / (stem + SUFFIX)
    try:
        table = np.load(path, allow_pickle=False)
        if table.dtype == np.float64:
            table.setflags(write=False)
            return table
    except (OSError, ValueError, EOFError):
        pass  # absent, truncated or not ours: built again below
    table = np.ascontiguousarray(build(), dtype=np.float64)
    _store(path, table)
    table.setflags(write=False)
    return table


def _store(path: Path, table: np.ndarray) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    except OSError:
        return  # a read-only install: the table is still returned, built in this process
    try:
        with os.fdopen(fd, "wb") as handle:
            np.save(handle, table, allow_pickle=False)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide it from the install's other users
        os.replace(tmp, path)
    except OSError:
        return
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    _prune(path.parent)


def _prune(where: Path) -> None:
    try:
        files = sorted(where.glob("*" + SUFFIX), key=lambda p: p.stat().st_mtime, reverse=True)
        for old in files[KEEP_FILES:]:
            old.unlink()
    except OSError:
        pass  # another process pruned first
