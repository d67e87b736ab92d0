"""SIGINT and SIGTERM noted by the handler and raised as KeyboardInterrupt later, in our own
Python code: raised in the handler, the interrupt lands wherever the main thread is, which may be
inside rclpy's C++ (converting a message; pybind11 then turns it into a RuntimeError, loaded run 9
in docs/benchmarks.md) or another extension's callback. The run loops (`orchestrator`'s and
`core_backend`'s) call `check()` once per pass."""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator, Optional


class StopSignals:
    """The stop signal noted since the block began, if any."""

    def __init__(self) -> None:
        self.signum: Optional[int] = None

    def check(self) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_stop_signals() -> Iterator[StopSignals]:
    """The block's SIGINT and SIGTERM become KeyboardInterrupt at its next `check()`, or at its
    end (a signal after the last check is not lost). Python's handlers replace any others (rclpy's
    own, which would shut its context down first) and come back after. Off the main thread the
    handlers cannot be set: `check()` never raises there."""
    noted = StopSignals()
    if threading.current_thread() is not threading.main_thread():
        yield noted
        return

    def note(signum, _frame):
        noted.signum = signum

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield noted
        noted.check()
    finally:  # None: the previous handler was not set from Python (rclpy's own)
        signal.signal(signal.SIGTERM, previous[signal.SIGTERM] or signal.SIG_DFL)
        signal.signal(signal.SIGINT, previous[signal.SIGINT] or signal.default_int_handler)


class InterruptibleExecutor:
    """The run loop's executor: a stop signal noted by the handler is raised as
    KeyboardInterrupt here, after spin_once has returned, in our own Python code."""

    def __init__(self, executor, noted: StopSignals) -> None:
        self.executor, self.noted = executor, noted

    def spin_once(self, timeout_sec: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)
        self.check()

    def check(self) -> None:
        self.noted.check()


@contextlib.contextmanager
def signals_as_interrupt(executor):
    """SIGINT and SIGTERM end the run loop with KeyboardInterrupt (`stop_signals`). Python's own
    handlers replace rclpy's, which would shut the probe's context down first: a call on it
    could then fail with an RCLError instead (exit code 1, not 130) and skip the orderly stop.
    Yields the executor the loop must spin. Main thread only (the orchestrator's run loop)."""
    with deferred_stop_signals() as noted:
        yield InterruptibleExecutor(executor, noted)


@contextlib.contextmanager
def ignoring_stop_signals():
    """Clean-up that a second Ctrl-C or a SIGTERM must not interrupt (it would leave nodes
    running; SIGKILL still ends it)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous[signal.SIGTERM] or signal.SIG_DFL)
        signal.signal(signal.SIGINT, previous[signal.SIGINT] or signal.default_int_handler)
