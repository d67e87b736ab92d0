"""Sweep grids, run hashes, records, tables, metric expressions and map axes (no runs)."""
import csv
import io
import json

import numpy as np
import pytest

from vuf_bringup import scenario as scenarios
from vuf_bringup.sweep import grid as grids
from vuf_bringup.sweep.maps import cell_edges, parse_axes, spacing
from vuf_bringup.sweep.store import RunStore, failed_record
from vuf_bringup.sweep.tables import csv_text, flatten, markdown, parse_metric


def test_values_lists_and_spacings():
    assert grids.parse_grid(["controller.d=40, 100,350"]) == [("controller.d", ["40", "100", "350"])]
    (key, values), = grids.parse_grid(["environment.k_e=log:100:30000:6"])
    expected = np.geomspace(100, 30000, 6)
    assert [float(v) for v in values] == [float(f"{x:.4g}") for x in expected]
    assert float(values[0]) == 100.0 and float(values[-1]) == 30000.0
    assert grids.parse_grid(["task.f_r=lin:1:20:4"])[0][1] == ["1.0", "7.333", "13.67", "20.0"]
    for bad in ("controller.d", "controller.d=", "=1,2", "k=log:0:10:3", "k=log:1:10:1", "k=lin:1:x:3"):
        with pytest.raises(ValueError):
            grids.parse_grid([bad])
    with pytest.raises(ValueError, match="given twice"):
        grids.parse_grid(["controller.d=1", "controller.d=2"])


def test_expand_is_the_cartesian_product_in_grid_order_with_scenarios_outermost():
    runs = grids.expand(["plane", "sine"], grids.parse_grid(["controller.d=40,350", "task.f_r=2,5"]),
                        duration=0.5)
    assert [(r.scenario, r.grid_values["controller.d"], r.grid_values["task.f_r"]) for r in runs] == [
        (s, d, f) for s in ("plane", "sine") for d in (40, 350) for f in (2, 5)]
    for r in runs:  # the resolved scenario is what vuf run would load with the same --set values
        expected = scenarios.load(r.scenario, [f"controller.d={r.grid_values['controller.d']}",
                                               f"task.f_r={r.grid_values['task.f_r']}"], duration=0.5)
        assert r.resolved == expected.to_dict()
    assert len({r.run_id for r in runs}) == 8


def test_run_hash_covers_every_parameter_the_backend_and_the_version():
    one = grids.expand(["plane"], grids.parse_grid(["controller.d=40"]))[0]
    same = grids.expand(["plane"], grids.parse_grid(["controller.d=40.0"]))[0]
    assert one.run_id == same.run_id  # 40 and 40.0 resolve to the same scenario
    assert grids.expand(["plane"], grids.parse_grid(["controller.d=40"]), ["sensor.seed=1"])[0].run_id != one.run_id
    assert grids.expand(["plane"], grids.parse_grid(["controller.d=40"]), duration=2.0)[0].run_id != one.run_id
    assert grids.expand(["plane"], grids.parse_grid(["controller.d=40"]), backend="ros")[0].run_id != one.run_id
    other = dict(one.versions, vuf_controller="9.9.9")
    assert grids.run_hash(one.resolved, "core", other) != one.run_id
    assert grids.run_hash(json.loads(json.dumps(one.resolved)), "core", one.versions) == one.run_id


def test_bad_keys_and_values_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"--grid controller\.bogus=1: .*unknown key 'controller\.bogus'"):
        grids.expand(["plane"], grids.parse_grid(["controller.bogus=1,2"]))
    with pytest.raises(ValueError, match=r"--grid controller\.strategy=pid: .*pid"):
        grids.expand(["plane"], grids.parse_grid(["controller.strategy=constant,pid"]))
    with pytest.raises(ValueError, match="unknown scenario 'nowhere'"):
        grids.expand(["nowhere"], grids.parse_grid(["controller.d=40"]))
    with pytest.raises(ValueError, match="same run"):
        grids.expand(["plane"], grids.parse_grid(["controller.d=40,40.0"]))
    with pytest.raises(ValueError, match="not both"):
        grids.expand(["plane"], grids.parse_grid(["scenario=plane,sine"]))
    assert [r.scenario for r in grids.expand([], grids.parse_grid(["scenario=plane,sine"]))] == ["plane", "sine"]
    with pytest.raises(ValueError, match="--strategy fixes controller.strategy"):
        grids.expand(["plane"], grids.parse_grid(["controller.strategy=constant,ftsmc"]), strategy="constant")
    with pytest.raises(ValueError, match="--duration fixes duration"):
        grids.expand(["plane"], grids.parse_grid(["duration=1,2"]), duration=3.0)


def test_the_resolved_scenario_round_trips_through_from_dict():
    sc = scenarios.load("incline", ["controller.d=123.5"], strategy="ftsmc", duration=3.0)
    again = scenarios.from_dict(json.loads(json.dumps(sc.to_dict())))
    assert again.to_dict() == sc.to_dict()
    with pytest.raises(ValueError, match="unknown key"):
        scenarios.from_dict({**sc.to_dict(), "controller": {"nope": 1}})


def test_store_files_records_atomically_and_reuses_only_finished_ones(tmp_path):
    spec = grids.expand(["plane"], grids.parse_grid(["controller.d=40"]))[0]
    store = RunStore(tmp_path)
    assert store.reusable(spec, keep_runs=False) is None
    store.put(failed_record(spec, "KilledWorker: it died"))
    assert store.get(spec.run_id)["error"] == "KilledWorker: it died"
    assert store.reusable(spec, keep_runs=False) is None  # failed runs run again
    ok = dict(failed_record(spec, ""), status="ok", error=None, metrics={"force": {"rms_error_N": 0.5}})
    store.put(ok)
    assert store.reusable(spec, keep_runs=False)["metrics"] == {"force": {"rms_error_N": 0.5}}
    assert store.reusable(spec, keep_runs=True) is None  # its bag was not kept
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [f"{spec.run_id}.json"]  # no temporary left


def _record(run, status, grid, metrics=None, error=None):
    return {"run": run, "status": status, "grid": grid, "metrics": metrics, "error": error,
            "worker": "tcp://w", "wall_s": 1.0}


def test_csv_has_every_grid_key_and_every_flattened_metrics_key():
    records = [_record("a", "ok", {"controller.d": 40}, {"scenario": "plane", "force": {"rms_error_N": 0.1,
                                                                                       "peak_force_N": 5.5},
                                                          "recorder_lost": {}, "new_block": {"x": {"y": 3}}}),
               _record("b", "failed", {"controller.d": 350}, error="ValueError: bad\nmore")]
    table = list(csv.DictReader(io.StringIO(csv_text(records))))
    assert list(table[0]) == ["run", "status", "controller.d", "scenario", "force.rms_error_N",
                              "force.peak_force_N", "new_block.x.y", "error", "worker", "wall_s"]
    assert table[0]["force.rms_error_N"] == "0.1" and table[0]["new_block.x.y"] == "3"
    assert table[1]["status"] == "failed" and table[1]["force.rms_error_N"] == "" and table[1]["error"].startswith("Va")
    clash = [_record("c", "ok", {"scenario": "sine"}, {"scenario": "sine-file"})]
    assert list(csv.DictReader(io.StringIO(csv_text(clash))))[0]["metrics.scenario"] == "sine-file"
    md = markdown(records)
    assert "| 40 | 0.1 | 5.5 | ok |" in md and "| 350 | — | — | failed: ValueError: bad |" in md
    assert flatten({"a": {"b": [1, 2]}}) == {"a.b": "[1, 2]"}


def test_metric_expressions_resolve_against_the_runs_keys():
    known = ["force.steady_state_error_N", "force.rms_error_N", "contact_time_s", "x.rms_error_N2"]
    m = parse_metric("abs(steady_state_error_N)", known)
    assert (m.key, m.absolute, m.label) == ("force.steady_state_error_N", True, "|force.steady_state_error_N|")
    assert m.value({"force": {"steady_state_error_N": -0.25}}) == 0.25
    assert m.value({"force": {"steady_state_error_N": None}}) is None and m.value(None) is None
    assert parse_metric("contact_time_s", known).value({"contact_time_s": 0.1}) == 0.1
    for bad in ("nope", "sqrt(rms_error_N)", "abs(rms_error_N"):
        with pytest.raises(ValueError):
            parse_metric(bad, known)
    # a last part in several blocks: the true force's block, else refused as ambiguous
    both = known + ["force_measured.steady_state_error_N", "force_measured.rms_error_N"]
    assert parse_metric("steady_state_error_N", both).key == "force.steady_state_error_N"
    with pytest.raises(ValueError, match="ambiguous"):
        parse_metric("rms_error_N2", both + ["y.rms_error_N2"])


def test_map_axes_spacing_and_cells():
    assert spacing([100.0, 316.2, 1000.0, 3162.0, 10000.0]) == "log"
    assert spacing([1.0, 7.333, 13.67, 20.0]) == "linear"
    assert spacing([1, 2, 10]) == "categorical" and spacing(["plane", "sine"]) == "categorical"
    assert spacing([1.0, 10.0]) == "linear"  # two values cannot show log spacing
    edges = cell_edges([100.0, 1000.0, 10000.0], "log")
    assert np.allclose(np.log10(edges), [1.5, 2.5, 3.5, 4.5])  # each value centred in its cell, in log
    assert np.allclose(cell_edges([1.0, 3.0, 5.0], "linear"), [0, 2, 4, 6])
    with pytest.raises(ValueError, match="not a grid key"):
        parse_axes("controller.d,task.f_r", ["controller.d"])
    with pytest.raises(ValueError, match="two different"):
        parse_axes("controller.d,controller.d", ["controller.d"])
