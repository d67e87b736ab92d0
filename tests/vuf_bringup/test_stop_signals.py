"""stop_signals: SIGINT/SIGTERM noted by the handler, raised at the loop's check; the core
backend stopped by Ctrl-C between two steps keeps a closed, readable bag of the steps it made.
(A serial `vuf sweep` interrupted beside two busy loops once aborted with "free(): double free
detected" instead of exiting 130, docs/benchmarks.md run 19; raised in the handler, the interrupt
can land inside rclpy's C++ serialisation, as it did in the orchestrator's loop.)"""
import os
import signal

import pytest

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup import core_backend
from vuf_bringup.stop_signals import deferred_stop_signals
from vuf_msgs_py import topics


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_is_raised_at_the_check_not_where_it_arrives(sig):
    before = signal.getsignal(sig)
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_stop_signals() as stop:
            os.kill(os.getpid(), sig)  # delivered to this (the main) thread before kill returns
            reached.append("after the signal")
            stop.check()
            reached.append("after the check")
    assert reached == ["after the signal"]
    assert signal.getsignal(sig) is before


def test_a_signal_after_the_last_check_still_interrupts():
    with pytest.raises(KeyboardInterrupt):
        with deferred_stop_signals():
            os.kill(os.getpid(), signal.SIGINT)


def test_the_core_backend_stops_between_steps_with_its_bag_closed(tmp_path, monkeypatch):
    """Ctrl-C arriving inside the step's rclpy serialisation (of the diagnostics) lets it finish;
    the run stops after that step, the bag closed with every step it made, whole."""
    sc = scenarios.load("plane", [], strategy="vuf_mraic", duration=2.0)
    real, calls = core_backend.serialize_message, []

    def serialize_with_a_signal(msg):
        if len(calls) == 1:  # the second report, at 1 s: mid-run
            os.kill(os.getpid(), signal.SIGINT)
        data = real(msg)
        calls.append(len(data))  # only reached when the signal did not interrupt the call
        return data

    monkeypatch.setattr(core_backend, "serialize_message", serialize_with_a_signal)
    with pytest.raises(KeyboardInterrupt):
        core_backend.run_core(sc, tmp_path)
    assert len(calls) == 2
    reader = BagReader(tmp_path / "bag")  # closed by the writer: summary and index written
    assert reader.indexed
    counts = {}
    for _schema, channel, _message in reader.raw_messages([topics.WRENCH, topics.TORQUE_CMD]):
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    # every step that was made is there whole: its wrench and the torque answering it
    assert 0 < counts[topics.WRENCH] < sc.steps
    assert counts[topics.TORQUE_CMD] == counts[topics.WRENCH]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
