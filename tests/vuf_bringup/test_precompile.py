"""vuf_bringup.precompile: a cold kernel is compiled before the run, said on the progress line
first and then how long it took; a warm cache says nothing and compiles nothing; the warm-up
runs cover every strategy, arm, a real sensor and every shipped surface."""
import importlib
import io
import sys

import numba
import numpy as np

import vuf_bringup.core_backend  # noqa: F401 - the run's kernels registered now, before the test empties the registry
from vuf_bringup import precompile, scenario as scenarios
from vuf_bringup.runner import ProgressBar
from vuf_description.arms import ARMS
from vuf_msgs_py import jit
from vuf_msgs_py.state_layout import STRATEGY_IDS

KERNEL = '''
from vuf_msgs_py.jit import kernel

@kernel
def scaled(a, x):
    out = x.copy()
    for i in range(x.shape[0]):
        out[i] = a * x[i]
    return out
'''


def test_a_cold_kernel_is_compiled_first_and_said(tmp_path, monkeypatch):
    monkeypatch.setattr(jit, "_REGISTRY", [])  # this test's kernel only, and gone after it
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "nbcache"))  # its cache too
    (tmp_path / "cold_kern.py").write_text(KERNEL)
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("cold_kern")
    monkeypatch.setitem(sys.modules, "cold_kern", module)
    calls = []
    # the warm-up runs stand for "call every kernel as a run does": here, call the one kernel
    monkeypatch.setattr(precompile, "precompile", lambda: calls.append(module.scaled(2.0, np.ones(2))) or 0.25)
    stream = io.StringIO()
    bar = ProgressBar("incline/vuf_mraic/core", 25.0, stream=stream)
    assert jit.cold() == ["cold_kern.scaled"]
    assert precompile.ensure_compiled(bar.say) is True
    lines = stream.getvalue().splitlines()
    assert lines[0] == "incline/vuf_mraic/core: compiling 1 numba kernel (first run after install or after an " \
                       "edit; cached on disk for the next runs)"
    assert lines[1].startswith("incline/vuf_mraic/core: compiled in 0.2 s; cache: ") and str(tmp_path) in lines[1]
    assert len(calls) == 1 and jit.cold() == []
    assert precompile.ensure_compiled(bar.say) is False, "warm: nothing to do"
    assert len(calls) == 1 and len(stream.getvalue().splitlines()) == 2, "and nothing said"


def test_the_warm_up_runs_cover_strategies_arms_sensor_and_surfaces():
    runs = precompile.warmup_runs()
    arms = {next((o.split("=")[1] for o in overrides if o.startswith("plant.arm=")), "default")
            for _, overrides, _ in runs}
    assert len(arms) == len(ARMS)
    assert {strategy for _, _, strategy in runs} == set(STRATEGY_IDS)
    assert {name for name, _, _ in runs} == set(scenarios.shipped())
    assert any("sensor.noise_std=0.02" in overrides for _, overrides, _ in runs)
    for name, overrides, strategy in runs:  # every one is a valid scenario
        scenarios.load(name, list(overrides), strategy=strategy, duration=precompile.WARMUP_S)


TWO_KERNELS = '''
from vuf_msgs_py.jit import kernel

@kernel
def doubled(x):
    return 2.0 * x

@kernel
def halved(x):
    return 0.5 * x
'''


def test_a_cache_one_process_filled_in_part_is_completed_first(tmp_path, monkeypatch):
    """After an edit a process that called one kernel leaves the other without an index file, and
    `jit.cold` then reads the cache as warm; without the warm-up runs' marker it is completed."""
    monkeypatch.setattr(jit, "_REGISTRY", [])
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "nbcache"))
    (tmp_path / "two_kern.py").write_text(TWO_KERNELS)
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("two_kern")
    monkeypatch.setitem(sys.modules, "two_kern", module)
    assert module.doubled(1.5) == 3.0  # a node, say: only its own kernel compiled and cached
    assert jit.cold() == [], "the gap: the uncalled kernel has no index file to look stale"
    calls = []
    monkeypatch.setattr(precompile, "precompile", lambda: calls.append(module.halved(3.0)) or 0.5)
    said = []
    assert precompile.ensure_compiled(said.append) is True
    assert said[0] == precompile.INCOMPLETE_NOTE and said[1].startswith("compiled in 0.5 s")
    assert calls == [1.5] and precompile.complete_marker().exists()
    assert precompile.ensure_compiled(said.append) is False and calls == [1.5] and len(said) == 2
