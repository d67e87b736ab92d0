"""vuf_msgs_py.jit: a kernel is cold before its first compile, warm after it in every later
process (numba's on-disk cache, read through the internals jit.py relies on), cold again when
its source changes; `warm` loads the cached code without compiling; NUMBA_DISABLE_JIT=1 runs the
same source as Python. Each phase is a fresh interpreter: numba's in-memory state is per process."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

KERNEL = textwrap.dedent('''
    import numpy as np
    from vuf_msgs_py.jit import kernel

    @kernel
    def axpy(a, x, y):
        """y + a x, written out (a numba kernel takes float64 arrays and scalars)."""
        out = np.empty_like(x)
        for i in range(x.shape[0]):
            out[i] = a * x[i] + y[i]{edit}
        return out
''')

PROBE = textwrap.dedent('''
    import json, sys
    import numpy as np
    from vuf_msgs_py import jit
    import kern
    report = {"cold_before": jit.cold(), "note": jit.compile_note()}
    if "warm" in sys.argv:
        report["warmed"] = jit.warm()
        report["loaded_before_call"] = len(kern.axpy.overloads) if hasattr(kern.axpy, "overloads") else None
    report["value"] = kern.axpy(2.0, np.arange(3.0), np.ones(3)).tolist()
    if hasattr(kern.axpy, "stats"):
        report["cache_hits"] = sum(kern.axpy.stats.cache_hits.values())
        report["cache_misses"] = sum(kern.axpy.stats.cache_misses.values())
    report["cold_after"] = jit.cold()
    report["status"] = [list(row) for row in jit.status()]
    print(json.dumps(report))
''')


def _probe(tmp_path, *args, **env):
    environ = {k: v for k, v in os.environ.items() if k not in ("NUMBA_DISABLE_JIT", "NUMBA_CACHE_DIR")}
    environ.update(PYTHONPATH=str(tmp_path) + os.pathsep + environ.get("PYTHONPATH", ""),
                   NUMBA_CACHE_DIR=str(tmp_path / "nbcache"), **env)
    done = subprocess.run([sys.executable, "-c", PROBE, *args], cwd=tmp_path, env=environ,
                          capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.timeout(600)
def test_cold_then_warm_then_cold_after_an_edit(tmp_path):
    (tmp_path / "kern.py").write_text(KERNEL.format(edit=""))
    first = _probe(tmp_path)
    assert first["cold_before"] == ["kern.axpy"]
    assert first["note"].startswith("compiling 1 numba kernel (first run")
    assert first["value"] == [1.0, 3.0, 5.0]
    assert first["cache_misses"] == 1 and first["cache_hits"] == 0
    assert first["cold_after"] == [], "the compile was saved to disk"
    name, on_disk, loaded, where = first["status"][0]
    assert (name, on_disk, loaded) == ("kern.axpy", 1, 1)
    assert where.startswith(str(tmp_path / "nbcache") + os.sep), "under the digest directory of $NUMBA_CACHE_DIR"
    assert any(p.suffix == ".nbi" for p in Path(where).iterdir())

    second = _probe(tmp_path, "warm")
    assert second["cold_before"] == [] and second["note"] == ""
    assert second["warmed"] == {"kern.axpy": 1} and second["loaded_before_call"] == 1, "loaded before the first call"
    assert second["value"] == [1.0, 3.0, 5.0]
    assert second["cache_misses"] == 0, "nothing compiled in a warm process"

    (tmp_path / "kern.py").write_text(KERNEL.format(edit="  # an edit"))
    third = _probe(tmp_path)
    assert third["cold_before"] == ["kern.axpy"], "an edited source is compiled again"
    assert third["cold_after"] == []


@pytest.mark.timeout(300)
def test_disabled_jit_runs_the_same_source_as_python(tmp_path):
    (tmp_path / "kern.py").write_text(KERNEL.format(edit=""))
    report = _probe(tmp_path, "warm", NUMBA_DISABLE_JIT="1")
    assert report["value"] == [1.0, 3.0, 5.0]
    assert report["cold_before"] == [] and report["note"] == "" and report["warmed"] == {}
    assert "cache_hits" not in report, "a plain Python function, no dispatcher"
    assert not any(p.suffix in (".nbi", ".nbc") for p in tmp_path.rglob("*"))


def test_a_node_says_once_that_it_compiles_else_loads_the_cache(monkeypatch):
    from vuf_msgs_py import jit, runtime

    class Logger:
        def __init__(self):
            self.lines = []

        def info(self, text):
            self.lines.append(text)

    warmed = []
    monkeypatch.setattr(jit, "warm", lambda: warmed.append(1) or {})
    monkeypatch.setattr(jit, "compile_note", lambda: "compiling 3 numba kernels (first run after install)")
    logger = Logger()
    runtime._warm_kernels(logger)
    assert logger.lines == ["compiling 3 numba kernels (first run after install): the first steps wait for it "
                            "(make setup compiles at install)"] and warmed == []
    logger = Logger()
    runtime._warm_kernels(logger, preload=False)  # lockstep: said all the same, never silent
    assert len(logger.lines) == 1 and logger.lines[0].startswith("compiling 3") and warmed == []
    monkeypatch.setattr(jit, "compile_note", lambda: "")
    logger = Logger()
    runtime._warm_kernels(logger)
    assert logger.lines == [] and warmed == [1], "warm: the cached code is loaded before the first message"
    runtime._warm_kernels(logger, preload=False)
    assert logger.lines == [] and warmed == [1], "not preloaded: each kernel loads at its first call"


def test_the_cache_directory_follows_every_kernel_source(tmp_path, monkeypatch):
    """numba keys a cached kernel on its own file only: a caller in one module would keep an edited
    callee's old code. The cache directory is therefore named by a digest of every kernel module
    of our packages, so an edit of any of them starts from a cold cache."""
    from vuf_msgs_py import jit

    names = {(p.parent.name, p.name) for p in jit.kernel_sources()}
    for module in (("vuf_msgs_py", "jit.py"), ("vuf_controller", "vuf.py"), ("vuf_controller", "controller_kernel.py"),
                   ("vuf_description", "rbd_kernels.py"), ("vuf_arm_sim", "plant_kernels.py")):
        assert module in names
    assert jit.CACHE_DIR.endswith(os.sep + jit.source_digest())
    copies = []
    for path in jit.kernel_sources()[:3]:
        copy = tmp_path / path.name
        copy.write_bytes(path.read_bytes())
        copies.append(copy)
    monkeypatch.setattr(jit, "kernel_sources", lambda: copies)
    before = jit.source_digest()
    copies[-1].write_bytes(copies[-1].read_bytes() + b"\n# an edit of a callee\n")
    assert jit.source_digest() != before


def test_old_digest_directories_are_pruned(tmp_path):
    from vuf_msgs_py import jit

    for i, name in enumerate(["a" * 16, "b" * 16, "c" * 16, "d" * 16]):
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (1000 + i, 1000 + i))
    (tmp_path / "not-a-digest").mkdir()
    jit._prune(tmp_path, keep="a" * 16)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["a" * 16, "c" * 16, "d" * 16, "not-a-digest"], left


SCIPY_PROBE = textwrap.dedent('''
    import json, sys
    import numpy as np
    from vuf_bringup import scenario
    from vuf_bringup.core_backend import run_core  # imports numba through vuf_msgs_py.jit
    import numba
    report = {}
    for arm in ("kong_huang", "ur5e"):  # the closed-form IK and the damped least squares
        run = run_core(scenario.load("incline", ["plant.arm=" + arm], strategy="vuf_mraic", duration=0.5),
                       sys.argv[1] + "/" + arm)
        report[arm] = run.steps
    # numba's own import checks scipy's version (the package alone, ~20 ms): scipy.linalg is the 0.2 s
    report["scipy_linalg_after_runs"] = sorted(m for m in sys.modules if m.startswith("scipy.linalg"))
    report["coverage_imported"] = "coverage" in sys.modules

    @numba.njit(cache=False)
    def dot(a, b):
        return a @ b
    a = np.linspace(0.0, 1.0, 7)
    report["dot"] = [float(dot(a, a[::-1].copy())), float(np.dot(a, a[::-1]))]
    report["blas_after_dot"] = "scipy.linalg.cython_blas" in sys.modules
    print(json.dumps(report))
''')


@pytest.mark.timeout(600)
def test_a_run_never_imports_scipy_linalg_and_numba_keeps_its_blas(tmp_path):
    """jit.py hides SciPy's BLAS from numba's import-time probe (0.2 s a process) and `coverage`
    from numba's import (0.1 s): two core runs,
    one per IK kind, load and run every kernel of a step without importing scipy.linalg, and a function
    compiled afterwards with `@` still gets numba's BLAS dot, SciPy imported as usual."""
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    done = subprocess.run([sys.executable, "-c", SCIPY_PROBE, str(tmp_path)], env=environ,
                          capture_output=True, text=True, timeout=540)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["kong_huang"] == report["ur5e"] == 250
    assert report["scipy_linalg_after_runs"] == []
    assert report["dot"][0] == pytest.approx(report["dot"][1], rel=1e-15)
    assert report["blas_after_dot"]
    assert not report["coverage_imported"]


def test_a_process_measuring_coverage_keeps_numbas_coverage_support():
    """jit.py hides `coverage` from numba only when nothing has imported it: under pytest-cov (or
    coverage's .pth in a subprocess) numba still reports the lines of compiled functions."""
    probe = ("import coverage, vuf_msgs_py.jit, numba.misc.coverage_support as c; "
             "print(c.coverage_available)")
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    done = subprocess.run([sys.executable, "-c", probe], env=environ, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True"]


PRELOAD_PROBE = """
import sys
import rclpy
from rclpy.node import Node
from vuf_msgs_py import runtime
from vuf_msgs_py.runtime import SchedulingParams

from vuf_msgs_py import jit

jit.warm = lambda: print("preloaded") or {}
jit.compile_note = lambda: ""  # a warm cache: only preload_kernels decides

def node(name, preload):
    class Done(Node):
        def __init__(self):
            super().__init__(name)
            self.finished = True  # the loop ends at once
            if preload is not None:
                self.params = {"sched": SchedulingParams(preload_kernels=preload)}
    return Done

wanted = [None if w == "none" else w == "on" for w in sys.argv[1:]]
sys.exit(runtime.run_nodes([node(f"n{i}", w) for i, w in enumerate(wanted)], ["probe"]))
"""


def test_kernels_are_preloaded_only_when_a_node_asks(ros_domain):
    """preload_kernels (SchedulingParams): real time loads every cached kernel before the first
    step; lockstep, where the orchestrator turns it off, loads each at its first call. In a
    composed process one node asking is enough; a node without scheduling parameters (the
    Foxglove bridge) does not ask."""
    def preloaded(*wanted):
        done = subprocess.run([sys.executable, "-c", PRELOAD_PROBE, *wanted], capture_output=True, text=True,
                              timeout=120, env=dict(os.environ))
        assert done.returncode == 0, done.stderr
        return done.stdout.count("preloaded")

    assert preloaded("on") == 1 and preloaded("off") == 0 and preloaded("none") == 0
    assert preloaded("off", "on", "off") == 1 and preloaded("off", "none", "off") == 0


def test_the_orchestrator_preloads_in_real_time_only(tmp_path):
    from vuf_bringup import scenario as scenarios
    from vuf_bringup.orchestrator import NODES, node_parameters

    for mode, expected in (("lockstep", False), ("realtime", True)):
        params = node_parameters(scenarios.load("incline", [f"mode={mode}"], duration=1.0), tmp_path)
        assert {n: params[n]["preload_kernels"] for n in NODES} == dict.fromkeys(NODES, expected), mode
