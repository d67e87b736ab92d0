"""Real-time scheduling of a node process: SCHED_FIFO on every thread when asked (read back from
/proc, the kernel's own account), a refusal warned and reported, never raised; and the start-up
heap frozen out of the garbage collector."""
import gc
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vuf_msgs_py import runtime

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from procfs import SCHED_FIFO, SCHED_OTHER, fifo_permitted, thread_policies  # noqa: E402


def test_priority_zero_leaves_the_normal_scheduler():
    before = os.sched_getscheduler(0)
    assert runtime.configure_scheduling(0, pytest.fail) == "SCHED_OTHER"
    assert os.sched_getscheduler(0) == before


@pytest.mark.parametrize("bad", [-1, 100])
def test_out_of_range_priority_is_an_error(bad):
    with pytest.raises(ValueError, match=f"realtime_priority = {bad}"):
        runtime.configure_scheduling(bad, pytest.fail)


def test_a_refusal_warns_and_says_so(monkeypatch):
    def refuse(*_args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    warnings = []
    status = runtime.configure_scheduling(50, warnings.append)
    assert status.startswith("SCHED_OTHER (SCHED_FIFO 50 refused")
    assert len(warnings) == 1 and "could not set SCHED_FIFO priority 50" in warnings[0]
    assert "Operation not permitted" in warnings[0]


def test_every_thread_runs_fifo_including_those_started_before_and_after():
    """Where the machine refuses SCHED_FIFO, the same process must say so and stay normal."""
    # In a child process: a FIFO test process would outrank the rest of the test run.
    permitted = fifo_permitted()
    script = (
        "import os, threading, time\n"
        "from vuf_msgs_py import runtime\n"
        "stop = threading.Event()\n"
        "before = threading.Thread(target=stop.wait); before.start()\n"
        "print(runtime.configure_scheduling(7, print), flush=True)\n"
        "after = threading.Thread(target=stop.wait); after.start()\n"
        "print('threads', threading.active_count(), flush=True)\n"
        "input()\n"
        "stop.set()\n")
    child = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        lines = [child.stdout.readline().strip() for _ in range(3 if not permitted else 2)]
        assert lines[-1] == "threads 3"
        policies = thread_policies(child.pid)
        assert len(policies) >= 3
        if permitted:
            assert lines[0] == "SCHED_FIFO 7"
            assert set(policies.values()) == {(SCHED_FIFO, 7)}, policies
        else:  # the warning, then the status
            assert lines[0].startswith("could not set SCHED_FIFO priority 7"), lines
            assert lines[1].startswith("SCHED_OTHER (SCHED_FIFO 7 refused"), lines
            assert set(policies.values()) == {(SCHED_OTHER, 0)}, policies
    finally:
        child.communicate("\n", timeout=10)


def test_freezing_the_startup_heap_moves_it_out_of_collection():
    gc.unfreeze()
    try:
        runtime.freeze_startup_heap()
        assert gc.get_freeze_count() > 1000  # pytest's and our modules' objects
        assert gc.get_count()[0] < 50
    finally:
        gc.unfreeze()
