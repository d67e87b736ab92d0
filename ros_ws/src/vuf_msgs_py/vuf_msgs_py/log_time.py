"""The log time a bag gives each message of the graph (issue 16): its own sim time.

The core backend logs every message at the sim time of the step it belongs to; the graph's
recorder logs what it receives at the same time, read from the message itself (the header
stamp, the clock, the labelled state's ``t``), not its own sim clock on receipt, which lags
the stamps (up to 100 ms on a quiet machine, seconds under load). Then the two backends'
bags are equal message for message, log times included, and a Foxglove layout or an
analysis that goes by log time serves both. /robot_description, published once by arm_sim
before its first step and latched, is logged at 0, where the core backend logs it (a recorder
gets a latched message whenever it matches, 78 ms of sim time late in a measured run). A topic
without a rule ("receipt") keeps the recorder's clock.
"""
from __future__ import annotations

from typing import Callable, Optional

from . import cdr, state_layout, topics


def _leading_time(data: bytes) -> Optional[int]:
    try:
        return cdr.leading_time_ns(data)
    except ValueError:
        return None


def _receipt(_data: bytes) -> Optional[int]:
    return None


def _run_start(_data: bytes) -> Optional[int]:
    return 0


_READERS = {"stamp": _leading_time, "state_t": state_layout.stamp_ns, "run_start": _run_start,
            "receipt": _receipt}


def reader(topic_name: str) -> Callable[[bytes], Optional[int]]:
    """A function: the CDR bytes of one message of `topic_name` -> its log time in ns, or
    None where the message carries no time (or unreadable bytes): then the clock's."""
    spec = topics.topic(topic_name)
    if spec.log_time not in _READERS:
        raise ValueError(f"{topic_name}: unknown log_time {spec.log_time!r}; expected one of {sorted(_READERS)}")
    return _READERS[spec.log_time]
