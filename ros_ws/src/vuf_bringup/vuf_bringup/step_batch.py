"""The core backend's per-step messages, collected as numbers and encoded a batch of steps at once.

Each step of the core backend records the same ten messages (arm_sim's six, the controller's
two, ik_pid's two). `StepBatch` keeps one row of float64 per step (the float fields of the ten
messages side by side) and, every `capacity` steps, encodes each topic's column block with
`vuf_msgs_py.cdr_batch` (one numpy pass per topic instead of one `struct.pack` per message)
and hands the whole batch to `BagWriter.write_steps`, which lays out the records of all the
batch's messages with numpy too, in the order the loop produced them, step by step, with any
irregular message (a diagnostics report) where it came: the bag is byte for byte the file the
per-message loop wrote with `BagWriter.write`.

A run that stops mid-step (an error, Ctrl-C) records the steps it completed (`step`).
"""
from __future__ import annotations

import struct
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from vuf_msgs_py.cdr_batch import BatchEncoder

from .bag.writer import BagWriter

# ~2,560 messages a batch: numpy's per-call overhead spread thin. A SIGKILL loses the steps of
# the batch along with the open chunk; an error or Ctrl-C does not (run_core flushes them).
STEPS_PER_BATCH = 256


class StepBatch:
    """`insert` the irregular messages of a step, then `step` with its numbers to close it."""

    def __init__(self, writer: BagWriter, slots: Sequence[Tuple[str, BatchEncoder]],
                 capacity: int = STEPS_PER_BATCH) -> None:
        self.writer, self.capacity = writer, int(capacity)
        self.topics = [topic for topic, _ in slots]
        self.encoders = [encoder for _, encoder in slots]
        self.columns: Dict[str, slice] = {}
        start = 0
        for topic, encoder in slots:
            self.columns[topic] = slice(start, start + encoder.width)
            start += encoder.width
        self.width = start
        self._slot_of = {topic: i for i, topic in enumerate(self.topics)}
        self._values = np.zeros((self.capacity, self.width))
        # one C-level pack of a step's floats into its row; struct.error for a value that is not a
        # number (numpy would make a NaN of a None) and for a wrong count
        self._row = struct.Struct(f"={self.width}d")
        self._t_ns: List[int] = []
        self._extras: List[Tuple[int, int, str, bytes, int]] = []

    def insert(self, topic: str, data: bytes, log_time_ns: int, before: Optional[str] = None) -> None:
        """A message of the current step, written before the stepped topic `before` (None: after them all)."""
        slot = len(self.topics) if before is None else self._slot_of[before]
        self._extras.append((len(self._t_ns), slot, topic, data, int(log_time_ns)))

    def step(self, t_ns: int, values: Sequence[float]) -> None:
        """Close the step stamped `t_ns`: `values` are the float fields of every stepped topic,
        topic after topic in slot order (`columns`); a full batch goes to the writer."""
        n = len(self._t_ns)
        self._row.pack_into(self._values, n * self._row.size, *values)
        self._t_ns.append(t_ns)
        if n + 1 == self.capacity:
            self.flush()

    def free_rows(self) -> np.ndarray:
        """The rows the next steps fill in place (`commit` closes them): the rest of the batch."""
        return self._values[len(self._t_ns):]

    def commit(self, t_ns: Sequence[int]) -> None:
        """Close one step per stamp, each with the next row of `free_rows` already filled."""
        n = len(self._t_ns)
        if n + len(t_ns) > self.capacity:
            raise ValueError(f"commit: {len(t_ns)} steps do not fit the {self.capacity - n} rows left")
        self._t_ns.extend(t_ns)
        if len(self._t_ns) == self.capacity:
            self.flush()

    def flush(self) -> None:
        """Encode and hand over the closed steps (an open step's inserted messages are dropped)."""
        n = len(self._t_ns)
        extras = [e for e in self._extras if e[0] < n]
        t_ns = np.array(self._t_ns, np.int64)
        self._extras, self._t_ns = [], []
        if not n:
            return
        values = self._values[:n]
        messages = [(topic, encoder.length, encoder.encode(values[:, self.columns[topic]], t_ns))
                    for topic, encoder in zip(self.topics, self.encoders)]
        self.writer.write_steps(t_ns, messages, extras)
