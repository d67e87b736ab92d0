"""Acceptance of issue 17: a real-time run as a normal user runs it (SCHED_FIFO refused: no
CAP_SYS_NICE in the bounding set) on a machine overloaded by three busy loops fails safe. The
contact force stays <= 1.2 x f_max, no joint exceeds its velocity limit, the run ends by itself
with a summary that reports the overload (and the protective stop, failing the run), and the
bag opens. The busy loops are started here and stopped by pid."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vuf_bringup.bag.reader import BagReader
from vuf_bringup.bag.series import load_series
from vuf_controller.safety import SafetyParams

VUF = str(Path(sys.executable).with_name("vuf"))


@pytest.mark.timeout(1200)  # start-up alone took 100 s beside three busy loops
def test_overloaded_realtime_run_without_fifo_fails_safe(tmp_path, ros_domain):  # its own domain: see conftest
    out = tmp_path / "run"
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(3)]
    try:
        run = subprocess.run(["setpriv", "--bounding-set=-sys_nice", VUF, "run", "plane", "--strategy", "vuf_mraic",
                              "--set", "mode=realtime", "--duration", "4", "--out", str(out)],
                             capture_output=True, text=True, timeout=900, env=dict(os.environ))
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    metrics = json.loads((out / "metrics.json").read_text())
    assert run.returncode == (1 if metrics["failed"] else 0), (run.returncode, run.stdout, run.stderr[-3000:])
    rt = metrics["realtime"]
    assert rt["scheduling"].startswith("SCHED_OTHER (SCHED_FIFO 50 refused"), rt["scheduling"]
    # the machine cannot keep up, and the run says so
    assert rt["overloaded"] and rt["in_time_share"] < 0.999, rt
    assert "OVERLOADED" in run.stdout and "of steps got their torque in time" in run.stdout, run.stdout
    if metrics["protective_stops"]:
        assert "PROTECTIVE STOPS" in run.stdout and "RUN FAILED" in run.stdout, run.stdout
    # failing safe
    assert metrics["force"]["peak_force_N"] <= 1.2 * SafetyParams().f_max, metrics["force"]["peak_force_N"]
    assert metrics["peak_joint_speed"]["ratio"] <= 1.0, metrics["peak_joint_speed"]
    # the bag opens and holds every step of arm_sim's state
    series = load_series(out / "bag")
    assert metrics["recorder_lost"] == {} and series["t"].size == rt["steps"], (series["t"].size, rt["steps"])
    assert sum(1 for _ in BagReader(out / "bag").messages(["/diagnostics"])) > 0
