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
