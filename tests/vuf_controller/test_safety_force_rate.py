"""A force rising faster than f_rate_max between two good samples retracts and latches the
fault as a force above f_max does (safety.supervise, through ImpedanceStage)."""
from dataclasses import replace

import pytest

from vuf_controller import safety
from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams

DT = 0.002


def _stage(**safety_values):
    return ImpedanceStage(replace(ControllerParams(), strategy="constant"), safety.SafetyParams(**safety_values))


def test_a_rise_below_the_limit_does_not_latch():
    stage = _stage(f_rate_max=5000.0)
    f = 0.0
    for k in range(1, 6):
        f += 4000.0 * DT  # 4000 N/s, under the limit, and under f_max (40 N at the end)
        out = stage.step(k * DT, f, DT)
        assert out["fault"] == 0.0 and not stage.guard.fault


def test_an_impact_latches_and_retracts_until_reset():
    stage = _stage(f_rate_max=5000.0)
    for k in range(1, 5):
        stage.step(k * DT, 5.0, DT)
    out = stage.step(5 * DT, 5.0 + 12.0, DT)  # +12 N in one 2 ms sample: 6000 N/s, still < f_max
    assert "f_rate_max 5000 N/s" in stage.guard.fault and "6000 N/s" in stage.guard.fault
    assert out["fault"] == 1.0 and stage.guard.retract is not None
    x = [stage.step((5 + k) * DT, 0.0, DT)["delta_x"] for k in range(1, 50)]
    assert all(b <= a for a, b in zip(x, x[1:])) and x[-1] < x[0]  # retracting along -x
    assert stage.guard.fault  # latched with the force gone
    ok, message = stage.reset()
    assert ok and "cleared" in message and not stage.guard.fault


def test_rate_limit_is_a_validated_parameter():
    with pytest.raises(ValueError, match="f_rate_max"):
        safety.SafetyParams(f_rate_max=0.0)
    assert safety.SafetyParams().f_rate_max == 5000.0
