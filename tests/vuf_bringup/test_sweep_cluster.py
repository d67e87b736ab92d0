"""vuf sweep --scheduler on a real cluster: `dask scheduler` and two `dask worker` processes on
localhost. The workers do the runs, a rerun reuses all of them, and a worker killed mid-sweep
loses no run."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from dask_cluster import DaskCluster, wait_until  # noqa: E402

from vuf_bringup.cli import main  # noqa: E402

pytestmark = pytest.mark.timeout(900)
GRID = ["--grid", "controller.d=40,100,350", "--grid", "task.f_r=2,5", "--strategy", "constant"]


def test_runs_go_to_the_clusters_workers_and_a_rerun_reuses_all_six(tmp_path, capsys):
    out = tmp_path / "sweep"
    with DaskCluster(tmp_path / "cluster", workers=2) as cluster:
        workers = cluster.info()
        args = ["sweep", "plane", *GRID, "--duration", "1", "--scheduler", cluster.address, "--out", str(out)]
        assert main(args) == 0
        err = capsys.readouterr().err
        assert "sweep: 6 runs, 0 reused from earlier, 6 to run on scheduler" in err
        records = json.loads((out / "sweep.json").read_text())
        assert len(records) == 6 and all(r["status"] == "ok" for r in records)
        assert {r["worker"] for r in records} == set(workers)  # both workers took runs, nothing ran here
        for r in records:
            assert r["pid"] == workers[r["worker"]]["pid"] != os.getpid()
            cluster.started_pid(r["pid"])  # a child of a `dask worker` we started
        assert main(args) == 0
        printed = capsys.readouterr()
        assert "sweep: 6 runs, 6 reused from earlier, nothing to run" in printed.err
        assert "6/6 runs recorded (6 reused, 0 run now, 0 failed)" in printed.out
        assert json.loads((out / "sweep.json").read_text()) == records  # the same records: nothing ran again


def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path):
    """The worker killed is one that holds a 60 s run (seconds of work, so it is mid-run when
    the SIGKILL lands, however loaded the machine): that run is retried on the other worker or
    fails saying KilledWorker; a run the worker had already delivered keeps its record."""
    from vuf_bringup.sweep.grid import expand

    grid = [("duration", ["3", "4", "60"]), ("task.f_r", ["2", "5"])]
    long_runs = {spec.run_id for spec in expand(["plane"], grid, strategy="constant")
                 if spec.resolved["duration"] == 60.0}
    assert len(long_runs) == 2
    out = tmp_path / "sweep"
    log = tmp_path / "sweep.log"
    with DaskCluster(tmp_path / "cluster", workers=2) as cluster:
        info = cluster.info()
        cmd = [str(Path(sys.executable).with_name("vuf")), "sweep", "plane", "--strategy", "constant",
               *[arg for key, values in grid for arg in ("--grid", f"{key}={','.join(values)}")],
               "--scheduler", cluster.address, "--out", str(out)]
        with open(log, "w") as stream:
            sweep = subprocess.Popen(cmd, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            held = {}

            def holding_a_long_run():
                held.update({w: [k for k in keys if k.split("-")[2] in long_runs]
                             for w, keys in cluster.processing().items()})
                return any(held.values())

            wait_until(holding_a_long_run, "a worker with a 60 s run", proc=sweep)
            victim = sorted(w for w, keys in held.items() if keys)[0]
            survivor = next(w for w in info if w != victim)
            cluster.kill_worker(cluster.started_pid(info[victim]["pid"]))
            code = sweep.wait(timeout=600)
        finally:
            if sweep.poll() is None:
                sweep.kill()
                sweep.wait()
    text = log.read_text()
    records = {r["run"]: r for r in json.loads((out / "sweep.json").read_text())}
    assert len(records) == 6, text
    assert len(list((out / "runs").glob("*.json"))) == 6
    failed = [r for r in records.values() if r["status"] != "ok"]
    assert code == len(failed), text  # the exit status counts the failures
    assert all(r["status"] == "ok" or "KilledWorker" in r["error"] for r in records.values()), text
    for key in held[victim]:  # mid-run when it died: retried on the other worker, or failed, said so
        record = records[key.split("-")[2]]
        assert record["status"] == "failed" or record["worker"] == survivor, (record, text)
    assert "sweep done: 6/6 runs recorded" in text
