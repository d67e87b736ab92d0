"""ControllerParams: metadata on every field, validation errors that name field, value and range."""
from __future__ import annotations

import math
from dataclasses import fields

import pytest

from vuf_controller.params import ControllerParams


def test_every_field_has_metadata_and_defaults_validate():
    params = ControllerParams().validate()
    for f in fields(ControllerParams):
        meta = f.metadata
        assert meta["description"], f.name
        assert "unit" in meta, f.name
        if f.type == "str":
            assert getattr(params, f.name) in meta["choices"], f.name
        else:
            lo, hi = meta["range"]
            assert lo <= getattr(params, f.name) <= hi, f.name
    meta = ControllerParams.metadata()
    assert meta["strategy"]["choices"] == ("constant", "vuf_mraic", "ftsmc")
    assert meta["grid_points"]["type"] == "integer" and meta["m"]["type"] == "double"
    assert meta["strategy"]["type"] == "string" and meta["grid_points"]["default"] == 1001
    assert (params.m, params.d, params.k, params.f_r) == (2.0, 40.0, 0.0, 5.0)


@pytest.mark.parametrize("name,value,pattern", [
    ("m", -1.0, r"m=-1.0: expected a finite value in \[0.001, 1000.0\] kg"),
    ("d", math.nan, r"d=nan: expected a finite value"),
    ("f_r", math.inf, r"f_r=inf"),
    ("strategy", "pid", r"strategy='pid': expected one of \('constant', 'vuf_mraic', 'ftsmc'\)"),
    ("mode", "both", r"mode='both'"),
    ("guard_mode", "on", r"guard_mode='on'"),
    ("grid_points", 1001.5, r"grid_points=1001.5: expected a int"),
    ("omega", True, r"omega=True"),
    ("rule_base", "/no/such.yaml", r"rule_base='/no/such.yaml': expected one of .* or a path"),
])
def test_validate_names_field_value_and_expectation(name, value, pattern):
    with pytest.raises(ValueError, match=pattern):
        ControllerParams(**{name: value}).validate()


def test_relations_and_changes(tmp_path):
    with pytest.raises(ValueError, match="d_min=10.0: expected <= d_max=5.0"):
        ControllerParams(d_min=10.0, d_max=5.0).validate()
    with pytest.raises(ValueError, match=r"unknown controller parameter\(s\) \['gain'\]"):
        ControllerParams().with_changes(gain=1.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text("rules:\n  - {e: NB, ec: QQ, delta_d: PB}\n")
    with pytest.raises(ValueError, match="unknown label 'QQ'"):
        ControllerParams(rule_base=str(bad)).validate()
    changed = ControllerParams().with_changes(strategy="ftsmc", d=350.0)
    assert (changed.strategy, changed.d) == ("ftsmc", 350.0)
