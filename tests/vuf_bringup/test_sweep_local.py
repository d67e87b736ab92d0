"""vuf sweep on a LocalCluster and serially: the same table; failures recorded; resume after
Ctrl-C; --keep-runs; an unreachable scheduler."""
import csv
import io
import json
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from dask_cluster import wait_until  # noqa: E402

from vuf_bringup.cli import main  # noqa: E402

pytestmark = pytest.mark.timeout(900)
WALL_CLOCK = {"wall_time_s", "real_time_factor", "worker", "wall_s"}  # the only columns allowed to differ


def _table(out):
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK} for row in rows]


def test_local_cluster_gives_the_same_table_as_the_serial_run(tmp_path, capsys):
    grid = ["sweep", "plane", "--grid", "controller.d=40,350", "--grid", "controller.strategy=constant,vuf_mraic",
            "--duration", "1"]
    assert main(grid + ["--workers", "2", "--out", str(tmp_path / "cluster")]) == 0
    assert "on a LocalCluster with 2 workers" in capsys.readouterr().err
    assert main(grid + ["--serial", "--out", str(tmp_path / "serial"), "--map", "controller.d,controller.strategy",
                        "--metrics", "abs(steady_state_error_N)"]) == 0
    cluster, serial = _table(tmp_path / "cluster"), _table(tmp_path / "serial")
    assert len(cluster) == 4 and cluster == serial  # every metric to the last digit (csv holds repr of floats)
    assert {r["strategy"] for r in serial} == {"constant", "vuf_mraic"}
    records = json.loads((tmp_path / "cluster" / "sweep.json").read_text())
    assert {r["worker"] for r in records} != {"serial"} and all(r["worker"].startswith("tcp://") for r in records)
    assert (tmp_path / "serial" / "maps" / "plane-abs-force.steady_state_error_N.png").is_file()


def test_a_failing_run_is_recorded_and_counted_and_the_rest_goes_on(tmp_path, capsys):
    out = tmp_path / "s"
    # x_e = 1.5 m passes the scenario's checks but puts the reference out of the arm's reach: the run raises
    args = ["sweep", "plane", "--grid", "environment.x_e=0.4,1.5", "--duration", "0.5", "--serial", "--out", str(out)]
    assert main(args) == 1  # the exit status is the number of failed runs
    printed = capsys.readouterr()
    assert "1 failed" in printed.out and "ReferenceParams.x_start" in printed.out
    ok, bad = json.loads((out / "sweep.json").read_text())
    assert ok["status"] == "ok" and ok["metrics"]["force"]["overshoot_N"] is not None
    assert bad["status"] == "failed" and bad["error"].startswith("ValueError: ReferenceParams.x_start=1.495")
    assert "Traceback" in bad["traceback"] and bad["metrics"] is None
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert [r["status"] for r in rows] == ["ok", "failed"] and rows[1]["force.overshoot_N"] == ""
    assert "failed: ValueError" in (out / "sweep.md").read_text()
    # again: the finished run is reused, the failed one is tried again (and fails again)
    assert main(args) == 1
    assert "sweep: 2 runs, 1 reused from earlier, 1 to run" in capsys.readouterr().err
    # a wider grid reuses what it shares with the first
    assert main(["sweep", "plane", "--grid", "environment.x_e=0.4,0.41", "--duration", "0.5", "--serial",
                 "--out", str(out)]) == 0
    assert "sweep: 2 runs, 1 reused from earlier, 1 to run" in capsys.readouterr().err


def test_ctrl_c_keeps_finished_runs_and_the_same_command_computes_the_rest(tmp_path):
    out = tmp_path / "s"
    cmd = [str(Path(sys.executable).with_name("vuf")), "sweep", "plane", "--grid", "controller.d=40,60,80,100",
           "--duration", "1", "--serial", "--out", str(out)]
    log = tmp_path / "log"
    with open(log, "w") as stream:
        proc = subprocess.Popen(cmd, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        wait_until(lambda: (out / "runs").is_dir() and any((out / "runs").glob("*.json")), "a finished run",
                   proc=proc)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert code == 130, text
    assert "sweep interrupted" in text and "run the same command again" in text
    kept = json.loads((out / "sweep.json").read_text())
    assert 1 <= len(kept) < 4 and all(r["status"] == "ok" for r in kept)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"sweep: 4 runs, {len(kept)} reused from earlier, {4 - len(kept)} to run" in again.stderr
    assert len(json.loads((out / "sweep.json").read_text())) == 4


def test_keep_runs_keeps_bag_and_figures_and_asks_for_them_again(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", "plane", "--grid", "controller.d=40", "--duration", "0.5", "--serial", "--out", str(out)]
    assert main(args) == 0
    (record,) = json.loads((out / "sweep.json").read_text())
    assert record["kept"] is None and not (out / "runs" / record["run"]).exists()
    assert main(args + ["--keep-runs"]) == 0  # the first run kept nothing: run again, keeping it
    assert "1 reused" not in capsys.readouterr().err
    kept = out / "runs" / record["run"]
    assert (kept / "bag" / "metadata.yaml").is_file() and (kept / "force.png").is_file()
    assert json.loads((kept / "metrics.json").read_text())["force"] == record["metrics"]["force"]
    assert main(args + ["--keep-runs"]) == 0
    assert "1 reused from earlier" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["sweep", "plane", "--grid", "controller.d=40", "--scheduler", f"tcp://127.0.0.1:{port}",
                 "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 8 s" in err
    assert "Traceback" not in err


def test_bad_grid_input_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "plane", "--grid", "controller.nope=1,2", "--out", str(out)]) == 2
    assert "unknown key 'controller.nope'" in capsys.readouterr().err
    assert main(["sweep", "plane", "--grid", "controller.strategy=constant,pid", "--out", str(out)]) == 2
    assert "--grid controller.strategy=pid" in capsys.readouterr().err
    assert main(["sweep", "plane", "--grid", "controller.d=40,50", "--map", "controller.d,task.f_r",
                 "--out", str(out)]) == 2
    assert "'task.f_r' is not a grid key" in capsys.readouterr().err
    assert not out.exists()
