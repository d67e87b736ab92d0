"""The controller core's contract: one step shape, bumpless strategy switching, run-time parameter
changes, the output fields the node publishes, and nothing non-finite out."""
from __future__ import annotations

import copy
import math
import pickle
from dataclasses import fields, replace

import numpy as np
import pytest

from vuf_controller.params import ControllerParams
from vuf_controller.strategies import ControllerInputs, ControllerOutput, ControllerState, initial_state, step
from vuf_msgs_py.state_layout import FT_STATE_LABELS, IMPEDANCE_STATE_LABELS

DT = 0.002
REQUIRED = ("delta_x", "delta_xd", "d", "k", "delta_d", "delta_k", "alpha", "beta1", "beta2", "k_a",
            "y_m", "e", "ec", "guard_violations", "guard_active")


def _wall(x: float, t: float) -> float:
    return max(0.0, 320.0 * (x - (0.4 - 0.0051 * t)))


def _run(params_at, n: int, state=None):
    """Closed loop on a moving wall; params_at(i) gives the params for step i."""
    state = state or initial_state(params_at(0))
    outputs, x = [], 0.395
    for i in range(n):
        state, out = step(state, ControllerInputs(_wall(x, i * DT)), params_at(i), DT)
        outputs.append(out)
        x = 0.395 + out.delta_x
    return state, outputs


def test_output_has_every_published_field():
    names = {f.name for f in fields(ControllerOutput)}
    assert set(REQUIRED) <= names
    # the node adds t, strategy_id, stale, dropped; ImpedanceStage's F/T part adds FT_STATE_LABELS
    owned = set(IMPEDANCE_STATE_LABELS) - {"t", "strategy_id", "stale", "dropped"} - set(FT_STATE_LABELS)
    assert owned <= names, owned - names
    _, outputs = _run(lambda i: ControllerParams(), 50)
    values = outputs[-1].values()
    assert set(REQUIRED) <= set(values) and all(math.isfinite(v) for v in values.values())


def test_state_and_output_behave_as_their_dataclasses():
    """`step` returns thin views of the kernel's buffer: equal to the plain dataclasses with the
    same values, same field types, replace/copy/pickle give plain ones, and stepping from a
    plain copy of a state continues exactly as from the view."""
    params = ControllerParams()
    state, outputs = _run(lambda i: params, 300)
    out = outputs[-1]
    plain = ControllerOutput(**{f.name: getattr(out, f.name) for f in fields(ControllerOutput)})
    assert out == plain and plain == out and out.values() == plain.values()
    assert isinstance(out.guard_violations, int) and isinstance(out.guard_active, bool)
    assert isinstance(out.delta_x, float) and out.strategy == "vuf_mraic"
    moved = replace(state, delta_x=0.01)
    assert type(moved) is ControllerState and moved.delta_x == 0.01 and moved.k_a == state.k_a
    assert pickle.loads(pickle.dumps(state)) == state and copy.copy(out) == out
    plain_state = ControllerState(**{f.name: getattr(state, f.name) for f in fields(ControllerState)})
    assert plain_state == state
    inputs = ControllerInputs(4.0)
    assert step(plain_state, inputs, params, DT) == step(state, inputs, params, DT)


@pytest.mark.parametrize("first,second", [("vuf_mraic", "constant"), ("constant", "vuf_mraic"),
                                          ("vuf_mraic", "ftsmc"), ("ftsmc", "vuf_mraic"),
                                          ("ftsmc", "constant")])
def test_strategy_switch_is_bumpless(first, second):
    a, b = ControllerParams(strategy=first), ControllerParams(strategy=second)
    _, outputs = _run(lambda i: a if i < 3000 else b, 6000)
    before, after = outputs[2999], outputs[3000]
    # delta_x continues from where it was: the first new step moves it by one period's rate
    assert after.delta_x == pytest.approx(before.delta_x + DT * after.delta_xd, abs=1e-12)
    assert abs(after.delta_xd - before.delta_xd) <= 0.01        # m/s: no jump of the commanded rate
    assert after.strategy == second and before.strategy == first
    assert abs(np.mean([5.0 - o.f for o in outputs[-500:]])) <= (1.8 * 1.01 if second == "constant" else 0.05)


def test_parameter_change_applies_next_step():
    base = ControllerParams(strategy="constant")
    stiff = replace(base, d=350.0)
    _, outputs = _run(lambda i: base if i < 2000 else stiff, 2001)
    assert outputs[1999].d == 40.0 and outputs[2000].d == 350.0


def test_non_finite_inputs_are_held_and_flagged():
    params = ControllerParams()
    state, outputs = _run(lambda i: params, 1000)
    good = outputs[-1]
    for bad in (ControllerInputs(math.nan), ControllerInputs(math.inf), ControllerInputs(5.0, f_r=math.nan),
                ControllerInputs(5.0, f_r_dot=-math.inf)):
        state, out = step(state, bad, params, DT)
        assert not out.input_ok
        assert all(math.isfinite(v) for v in out.values().values())
    assert state.rejected == 4 and math.isfinite(state.delta_x + state.k_a + state.y_m + state.f_filt)
    assert abs(state.delta_x - good.delta_x) < 1e-3
    held, out = step(state, ControllerInputs(5.0), params, math.nan)
    assert held is state and not out.input_ok
    held, out = step(state, ControllerInputs(5.0), params, 0.0)
    assert held is state


def test_random_abuse_never_yields_non_finite():
    rng = np.random.default_rng(7)
    pool = [0.0, -3.0, 1e6, -1e6, math.nan, math.inf, 1e-300, 5.0]
    for strategy in ("vuf_mraic", "ftsmc", "constant"):
        params = ControllerParams(strategy=strategy, guard_mode="enforce")
        state = initial_state(params)
        for i in range(3000):
            f = rng.choice(pool) if rng.uniform() < 0.3 else rng.uniform(-2.0, 40.0)
            state, out = step(state, ControllerInputs(float(f)), params, DT)
            assert all(math.isfinite(v) for v in out.values().values()), (strategy, i, f)
            assert abs(out.delta_x) <= params.delta_x_limit
