"""The orchestrator's stop signals: the handler only notes SIGINT/SIGTERM and the run loop raises
KeyboardInterrupt after the executor's spin has returned. Raised inside the spin, the interrupt
can land in rclpy's C++ while it converts a callback's message, and pybind11 turns it into a
RuntimeError: `vuf run` then exited 1 instead of 130 (a loaded make test run, 2026-12-17)."""
import os
import signal
import threading

import pytest

from vuf_bringup.stop_signals import signals_as_interrupt


class _SignalledSpin:
    """An executor whose spin receives a signal half-way and then finishes its work."""

    def __init__(self, sig: int) -> None:
        self.sig = sig
        self.finished = 0

    def spin_once(self, timeout_sec: float) -> None:
        os.kill(os.getpid(), self.sig)  # delivered to this (the main) thread before kill returns
        self.finished += 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_is_raised_after_the_spin_not_inside_it(sig):
    assert threading.current_thread() is threading.main_thread()
    spin = _SignalledSpin(sig)
    before = signal.getsignal(sig)
    with pytest.raises(KeyboardInterrupt):
        with signals_as_interrupt(spin) as loop:
            loop.spin_once(timeout_sec=0.05)
    assert spin.finished == 1  # the spin was not cut short
    assert signal.getsignal(sig) is before


def test_a_signal_after_the_last_spin_still_interrupts():
    with pytest.raises(KeyboardInterrupt):
        with signals_as_interrupt(_SignalledSpin(signal.SIGINT)):
            os.kill(os.getpid(), signal.SIGINT)


def test_no_signal_no_interrupt():
    class Quiet:
        def spin_once(self, timeout_sec):
            pass

    with signals_as_interrupt(Quiet()) as loop:
        loop.spin_once(timeout_sec=0.0)
        loop.check()
