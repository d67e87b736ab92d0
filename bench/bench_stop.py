"""How fast `vuf run` stops its graph (the orchestrator's promise: every node stopped within 3 s
of a node's death or of SIGINT; docs/benchmarks.md "bench_stop").

For each case, --repeat times: start `vuf run plane --duration 120` (ros backend, its own
domain), wait until all four nodes run and the recorder has flushed a chunk, then either
SIGKILL one node (`kill:<node>`) or send SIGINT to `vuf run` (`sigint`), and time from there
until every node process is gone (`nodes_gone_s`) and until `vuf run` has exited (`exit_s`,
which adds the orchestrator's own teardown). One JSON line per case with the samples, their
maximum and the exit codes; the tests assert the behaviour (tests/vuf_bringup/test_run_backends.py,
tests/failsafe/test_failsafe_orchestrator_sigint.py), this measures the time.

    python bench/bench_stop.py [--repeat 3] [--cases sigint,kill:arm_sim,...] [--domain 120]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

import yaml

NODES = ("arm_sim", "impedance_controller", "ik_pid", "mcap_recorder")
TARGET_S = 3.0
CASES = ("sigint",) + tuple(f"kill:{n}" for n in NODES)


def node_children(pid: int) -> Dict[str, int]:
    """{node executable: pid} of the direct children of `pid` (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat.rpartition(")")[2].split()[1]) != pid:
            continue
        names = {Path(a.decode(errors="replace")).name for a in argv[:2]}
        found.update({node: int(entry.name) for node in NODES if node in names})
    return found


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def recorded(bag: Path) -> int:
    meta = bag / "metadata.yaml"
    if not meta.exists():
        return 0
    info = (yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {})
    return sum(int(e["message_count"]) for e in info.get("topics_with_message_count", []))


def one(case: str, domain: int, workdir: Path) -> Dict[str, float]:
    vuf = str(Path(sys.executable).with_name("vuf"))
    out = workdir / f"{case.replace(':', '-')}-{time.monotonic_ns()}"
    proc = subprocess.Popen([vuf, "run", "plane", "--duration", "120", "--out", str(out), "--domain", str(domain)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120.0
        pids: Dict[str, int] = {}
        while not (len(pids) == 4 and recorded(out / "bag") > 0):
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"{case}: the run did not get going ({pids}, exit {proc.poll()})")
            pids = node_children(proc.pid)
            time.sleep(0.05)  # polling /proc and a file
        if case == "sigint":
            proc.send_signal(signal.SIGINT)
        else:
            os.kill(pids[case.split(":", 1)[1]], signal.SIGKILL)
        start = time.monotonic()
        gone = None
        while proc.poll() is None or gone is None:
            if gone is None and not any(alive(p) for p in pids.values()):
                gone = time.monotonic() - start
            if time.monotonic() - start > 60.0:
                raise RuntimeError(f"{case}: not stopped after 60 s")
            time.sleep(0.005)
        exit_s = time.monotonic() - start
        return {"nodes_gone_s": round(gone, 3), "exit_s": round(exit_s, 3), "code": proc.returncode}
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        proc.stderr.close()


def main(argv: List[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--domain", type=int, default=120, help="ROS_DOMAIN_ID of the runs")
    args = parser.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {unknown}; known: {', '.join(CASES)}")
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="bench_stop-") as tmp:
        for case in cases:
            samples = []
            for i in range(args.repeat):
                print(f"{case}: run {i + 1} of {args.repeat}", file=sys.stderr, flush=True)
                samples.append(one(case, args.domain, Path(tmp)))
            gone = max(s["nodes_gone_s"] for s in samples)
            worst = max(worst, gone)
            print(json.dumps({"bench": "stop", "case": case, "machine": platform.node(),
                              "load_avg_1min": round(os.getloadavg()[0], 2),
                              "nodes_gone_s": [s["nodes_gone_s"] for s in samples], "max_nodes_gone_s": gone,
                              "exit_s": [s["exit_s"] for s in samples], "codes": [s["code"] for s in samples],
                              "target_s": TARGET_S}), flush=True)
    return 0 if worst <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
