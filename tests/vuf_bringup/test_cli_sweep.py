"""vuf sweep: the Cartesian product of --grid values, one table row per run, in grid order (the
Dask engine itself is tested in test_sweep_local.py and test_sweep_cluster.py)."""
import json

import pytest

from vuf_bringup.cli import main


def test_sweep_grid(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = main(["sweep", "plane", "--grid", "controller.d=40,350", "--grid", "task.f_r=2,5", "--strategy",
                 "constant", "--duration", "0.3", "--serial", "--out", str(out)])
    assert code == 0
    results = json.loads((out / "sweep.json").read_text())
    assert sorted(tuple(r["overrides"]) for r in results) == sorted(
        [(f"controller.d={d}", f"task.f_r={f}") for d in (40, 350) for f in (2, 5)])
    rows = [line for line in (out / "sweep.md").read_text().splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split("|")[1:3] for r in rows[1:]] == [[" 40 ", " 2 "], [" 40 ", " 5 "], [" 350 ", " 2 "], [" 350 ", " 5 "]]
    for r in results:  # the override reached the run
        assert r["metrics"]["strategy"] == "constant" and r["metrics"]["duration_s"] == 0.3


def test_sweep_refuses_bad_values_before_running(tmp_path, capsys):
    assert main(["sweep", "plane", "--grid", "controller.d=40,-3", "--out", str(tmp_path / "s")]) == 2
    assert "controller.d = -3.0 is out of range" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
    assert main(["sweep", "plane", "--grid", "controller.d"]) == 2
