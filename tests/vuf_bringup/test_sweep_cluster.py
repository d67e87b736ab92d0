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
    out = tmp_path / "sweep"
    log = tmp_path / "sweep.log"
    with DaskCluster(tmp_path / "cluster", workers=2) as cluster:
        cmd = [str(Path(sys.executable).with_name("vuf")), "sweep", "plane", *GRID, "--duration", "3",
               "--scheduler", cluster.address, "--out", str(out)]
        with open(log, "w") as stream:
            sweep = subprocess.Popen(cmd, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            runs = out / "runs"
            wait_until(lambda: runs.is_dir() and any(runs.glob("*.json")), "first finished run", proc=sweep)
            busy = {}
            wait_until(lambda: busy.update({w: k for w, k in cluster.processing().items() if k}) or busy,
                  "a worker with a run", proc=sweep)
            victim = sorted(busy)[0]
            info = cluster.info()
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
    for key in busy[victim]:  # what the killed worker was running: retried on the other one (or failed, said so)
        record = records[key.split("-")[2]]
        assert record["status"] == "failed" or record["worker"] == survivor, (record, text)
    assert "sweep done: 6/6 runs recorded" in text
