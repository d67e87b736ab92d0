"""vuf tune: Optuna on the sweep engine finds values no worse than the scenario's own, writes a
best.yaml that `vuf run` reproduces, keeps the study, and refuses bad spaces."""
import csv
import io
import json

import optuna
import pytest
import yaml

from vuf_bringup.cli import main

pytestmark = pytest.mark.timeout(900)
# constant impedance on the plane with d = 350 approaches slowly: after 1 s it is far from f_r
BASE = ["plane", "--strategy", "constant", "--set", "controller.d=350", "--duration", "1"]
SPACE = ["--space", "controller.d=20:400:log", "--objective", "abs(steady_state_error_N)"]


def test_tune_beats_the_starting_point_and_best_yaml_reproduces_the_best_trial(tmp_path, capsys):
    out = tmp_path / "tune"
    # the starting point's objective, measured on its own with vuf run
    assert main(["run", *BASE, "--backend", "core", "--out", str(tmp_path / "start")]) == 0
    start = abs(json.loads((tmp_path / "start" / "metrics.json").read_text())["force"]["steady_state_error_N"])
    assert main(["tune", *BASE, *SPACE, "--trials", "5", "--serial", "--out", str(out)]) == 0
    best = json.loads((out / "best.json").read_text())
    assert best["start"]["params"] == {"controller.d": 350.0} and best["start"]["value"] == start
    assert best["value"] <= start
    assert best["value"] < 0.5 * start  # the search moved: d well below 350 settles far closer in 1 s
    trials = list(csv.DictReader(io.StringIO((out / "trials.csv").read_text())))
    assert len(trials) == 5 and all(t["state"] == "COMPLETE" for t in trials)
    assert min(float(t["value"]) for t in trials) == best["value"]
    assert (out / "history.png").is_file() and (out / "study.db").is_file()
    scenario = yaml.safe_load((out / "best.yaml").read_text())
    assert scenario["controller"]["d"] == best["params"]["controller.d"] and scenario["duration"] == 1.0
    # vuf run on best.yaml gives the best trial's metrics exactly
    assert main(["run", str(out / "best.yaml"), "--backend", "core", "--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert again["force"] == best["runs"]["plane"]["metrics"]["force"]
    assert abs(again["force"]["steady_state_error_N"]) == best["value"]
    capsys.readouterr()
    # the study is kept: the same command with more trials goes on from trial 5, here on a LocalCluster
    assert main(["tune", *BASE, *SPACE, "--trials", "6", "--workers", "1", "--out", str(out)]) == 0
    assert "5 of 6 trials done" in capsys.readouterr().out
    study = optuna.load_study(study_name="vuf-tune", storage=f"sqlite:///{out / 'study.db'}")
    assert [t.number for t in study.trials] == list(range(6))
    (run,) = study.trials[5].user_attrs["runs"]
    assert json.loads((out / "runs" / f"{run}.json").read_text())["worker"].startswith("tcp://")
    trials_after = list(csv.DictReader(io.StringIO((out / "trials.csv").read_text())))
    assert len(trials_after) == 6 and trials_after[:5] == trials


def test_bad_spaces_and_a_changed_setup_are_refused(tmp_path, capsys):
    out = tmp_path / "tune"
    for space, message in (("controller.nope=1:2", "unknown key 'controller.nope'"),
                           ("controller.d=400:20", "expected LO < HI"),
                           ("controller.d=-5:20", "controller.d = -5.0 is out of range"),
                           ("controller.d=0:20:log", "LO > 0 for log"),
                           ("controller.strategy=constant,pid", "pid")):
        assert main(["tune", "plane", "--space", space, "--out", str(out)]) == 2, space
        assert message in capsys.readouterr().err, space
    assert main(["tune", "plane", "--space", "controller.d=20:40", "--objective", "nope", "--out", str(out)]) == 2
    assert "no such metric" in capsys.readouterr().err
    assert main(["tune", *BASE, *SPACE, "--trials", "1", "--serial", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["tune", *BASE, "--space", "controller.d=20:100", "--objective", "abs(steady_state_error_N)",
                 "--trials", "2", "--serial", "--out", str(out)]) == 2
    assert "holds a study started with a different space" in capsys.readouterr().err
