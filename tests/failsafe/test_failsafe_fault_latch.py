"""A latched force fault survives every parameter change and clears only through reset (issue 16:
a change of `d` once cleared it, because replacing the controller parameters replaced the
safety state). Pure: the ImpedanceStage both backends run; the running node is tested in
test_failsafe_force_limit.py."""
import math
from dataclasses import fields, replace

import pytest

from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams
from vuf_controller.safety import SafetyParams

DT = 0.002
F_MAX = 3.0


def _other_value(f, default):
    """A valid value of field `f` other than its default."""
    meta = f.metadata
    if "choices" in meta:
        others = [c for c in meta["choices"] if c != default]
        return others[0] if others else None
    lo, hi = meta["range"]
    if isinstance(default, bool):
        return not default
    if isinstance(default, int):
        return default + 1 if default + 1 <= hi else default - 1
    hi = hi if math.isfinite(hi) else default * 2 + 1.0
    return default + 0.5 * (hi - default) if default < hi else 0.5 * (lo + default)


def _latched_stage():
    stage = ImpedanceStage(ControllerParams(strategy="constant"), SafetyParams(f_max=F_MAX))
    t = 0.0
    for f in (0.0, 1.0, 2.0, 4.0):  # 4 N > f_max trips it
        t += DT
        stage.step(t, f, DT)
    assert stage.fault and "f_max 3 N" in stage.fault
    return stage, t


def _changes():
    base = ControllerParams(strategy="constant")
    for f in fields(ControllerParams):
        value = _other_value(f, getattr(base, f.name))
        if value is None:
            continue
        try:
            yield f.name, replace(base, **{f.name: value})
        except ValueError:  # a value valid alone but not with the other defaults
            continue


CHANGES = list(_changes())


def test_every_controller_field_is_changed():
    assert len(CHANGES) >= len(fields(ControllerParams)) - 3, [n for n, _ in CHANGES]


@pytest.mark.parametrize("name,params", CHANGES, ids=[n for n, _ in CHANGES])
def test_fault_survives_a_controller_parameter_change(name, params):
    stage, t = _latched_stage()
    fault = stage.fault
    stage.params = params
    assert stage.fault == fault, f"changing {name} cleared the fault"
    for _ in range(10):  # the force is gone: the fault stays latched while stepping on
        t += DT
        values = stage.step(t, 0.0, DT)
        assert values["fault"] == 1.0 and stage.fault == fault, name


def test_fault_survives_safety_changes_and_clears_only_by_reset():
    stage, t = _latched_stage()
    stage.safety_params = SafetyParams(f_max=50.0)  # the sequence of issue 16
    stage.params = replace(stage.params, d=61.0)
    t += DT
    assert stage.step(t, 0.0, DT)["fault"] == 1.0
    ok, message = stage.reset()
    assert ok and message.startswith("fault cleared (was: force 4 N > f_max 3 N")
    t += DT
    assert stage.step(t, 0.0, DT)["fault"] == 0.0 and not stage.fault
