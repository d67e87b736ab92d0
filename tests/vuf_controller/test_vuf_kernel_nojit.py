"""The compiled controller step and its source run as plain Python (NUMBA_DISABLE_JIT=1, in a
subprocess) give the same outputs: one source of truth, debuggable as Python (issue 14)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

SCRIPT = r"""
import json, sys
from dataclasses import fields
from vuf_controller.params import ControllerParams
from vuf_controller.strategies import ControllerInputs, ControllerOutput, initial_state, step
names = [f.name for f in fields(ControllerOutput) if f.name != "strategy"]
rows = {}
for strategy in ("vuf_mraic", "constant", "ftsmc"):
    p = ControllerParams(strategy=strategy, grid_points=101).validate()
    state, x, out = initial_state(p), 0.395, []
    for i in range(300):
        f = max(0.0, 320.0 * (x - (0.4 - 0.0051 * i * 0.002)))
        state, o = step(state, ControllerInputs(f), p, 0.002)
        out.append([float(getattr(o, n)) for n in names])
        x = 0.395 + o.delta_x
    rows[strategy] = out
print(json.dumps(rows))
"""


def _run(disable_jit: bool) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1" if disable_jit else "0")
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_python_source_equals_compiled_kernel():
    compiled, python = _run(False), _run(True)
    for strategy, rows in compiled.items():
        worst = max(abs(a - b) for ra, rb in zip(rows, python[strategy]) for a, b in zip(ra, rb))
        assert worst <= 1e-12, (strategy, worst)
        assert any(r[0] != 0.0 for r in rows)  # the loop moved: the comparison is not of zeros
