"""A real-time run through the orchestrator: the loop nodes under SCHED_FIFO at the scenario's
priority, the recorder one level below, asynchronous publication; lockstep runs none of it. The
kernel's account (/proc) is the truth, and arm_sim reports what it runs under."""
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.orchestrator import GraphRun, node_environment, node_parameters
from vuf_msgs_py import topics

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from procfs import SCHED_FIFO, SCHED_OTHER, fifo_permitted, thread_policies  # noqa: E402

LOOP = ("arm_sim", "impedance_controller", "ik_pid")


def test_realtime_parameters_and_environment():
    rt = scenarios.load("incline", ["mode=realtime", "realtime_priority=30"], duration=1.0)
    params = node_parameters(rt, Path("/tmp/bag"))
    assert {n: params[n]["realtime_priority"] for n in (*LOOP, "mcap_recorder")} == {
        "arm_sim": 30, "impedance_controller": 30, "ik_pid": 30, "mcap_recorder": 29}
    assert node_environment(rt, {})["RMW_FASTRTPS_PUBLICATION_MODE"] == "ASYNCHRONOUS"
    assert node_environment(rt, {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"})[
        "RMW_FASTRTPS_PUBLICATION_MODE"] == "SYNCHRONOUS"  # the user's choice is kept

    lockstep = scenarios.load("incline", ["realtime_priority=30"], duration=1.0)
    params = node_parameters(lockstep, Path("/tmp/bag"))
    assert all(params[n]["realtime_priority"] == 0 for n in (*LOOP, "mcap_recorder"))
    # a lockstep step waits for its command longer than a loaded machine's slowest first answer,
    # and gives up before the orchestrator's stall guard would
    from vuf_bringup.orchestrator import STALL_TIMEOUT_S
    assert 10.0 <= params["arm_sim"]["lockstep_timeout"] < STALL_TIMEOUT_S
    assert "RMW_FASTRTPS_PUBLICATION_MODE" not in node_environment(lockstep, {})


def test_out_of_range_priority_is_refused_by_the_scenario():
    with pytest.raises(ValueError, match="realtime_priority"):
        scenarios.load("incline", ["mode=realtime", "realtime_priority=120"], duration=1.0)


def test_realtime_run_schedules_the_loop_fifo(tmp_path, ros_domain):
    """Where the machine refuses SCHED_FIFO, the run goes on and arm_sim reports the refusal."""
    permitted = fifo_permitted()
    sc = scenarios.load("incline", ["mode=realtime", "realtime_priority=20"], duration=3.0)
    graph = GraphRun(sc, tmp_path, domain_id=ros_domain)
    seen, done = {}, threading.Event()

    def watch():  # read each node's threads once it has built its node (diagnostics prove that)
        while not done.is_set():
            for name, proc in list(graph.processes.items()):
                try:
                    policies = thread_policies(proc.pid)
                except OSError:
                    continue
                if len(policies) > 3:  # DDS threads are up
                    seen[name] = set(policies.values())
            time.sleep(0.1)  # sampling period, not a synchronisation

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        result = graph.run()
    finally:
        done.set()
        watcher.join(timeout=5)
    assert result.lost == {}
    reports = [kv.value for msg in BagReader(result.bag_dir).messages([topics.DIAGNOSTICS], decode=True)
               for st in msg.decoded.status if st.name == "arm_sim" for kv in st.values if kv.key == "scheduling"]
    if not permitted:
        assert all(seen[name] == {(SCHED_OTHER, 0)} for name in (*LOOP, "mcap_recorder")), seen
        assert reports and all(r.startswith("SCHED_OTHER (SCHED_FIFO 20 refused") for r in reports), reports
        return
    for name in LOOP:
        assert seen[name] == {(SCHED_FIFO, 20)}, (name, seen[name])
    assert seen["mcap_recorder"] == {(SCHED_FIFO, 19)}, seen["mcap_recorder"]
    assert reports and set(reports) == {"SCHED_FIFO 20"}


def test_lockstep_run_stays_on_the_normal_scheduler(tmp_path, ros_domain):
    sc = scenarios.load("incline", ["realtime_priority=20"], duration=0.2)
    graph = GraphRun(sc, tmp_path, domain_id=ros_domain)
    result = graph.run()
    reports = [kv.value for msg in BagReader(result.bag_dir).messages([topics.DIAGNOSTICS], decode=True)
               for st in msg.decoded.status if st.name == "arm_sim" for kv in st.values if kv.key == "scheduling"]
    assert reports and set(reports) == {"SCHED_OTHER"}


def test_a_graph_that_stops_making_progress_ends_the_run(tmp_path, ros_domain):
    """A livelocked or frozen node (here arm_sim stopped by SIGSTOP once the orchestrator has
    seen sim time move) must not hang the run: no sim-time progress for stall_timeout_s raises
    and stops every node."""
    from vuf_bringup.orchestrator import LOCKSTEP_TIMEOUT_S, RunStalled

    # the orchestrator's own progress report is the event: a tick seen by another participant
    # can come before the orchestrator has discovered arm_sim, and a frozen process never answers
    moving = threading.Event()
    sc = scenarios.load("incline", duration=30.0)
    # the stall guard must be longer than arm_sim's own wait for a lockstep command: a loaded
    # machine's first answer can take seconds, which is slowness, not a stall
    graph = GraphRun(sc, tmp_path, domain_id=ros_domain, stall_timeout_s=LOCKSTEP_TIMEOUT_S + 5.0,
                     progress=lambda t: moving.set() if t > 0.0 else None)
    outcome = {}

    def run():
        try:
            graph.run()
        except BaseException as err:  # what the run raised, for the test thread
            outcome["error"] = err

    runner = threading.Thread(target=run, daemon=True)
    runner.start()
    deadline = time.monotonic() + 90.0
    while not moving.wait(timeout=0.1):
        assert time.monotonic() < deadline and runner.is_alive(), outcome
    os.kill(graph.processes["arm_sim"].pid, signal.SIGSTOP)
    runner.join(timeout=90.0)
    assert not runner.is_alive(), "the run did not end"
    assert isinstance(outcome.get("error"), RunStalled), outcome
    assert "sim time stood at" in str(outcome["error"])
    assert all(proc.poll() is not None for proc in graph.processes.values())
