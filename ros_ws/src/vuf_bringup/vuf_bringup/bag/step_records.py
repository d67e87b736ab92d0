"""The Message records of a batch of steps, built with numpy (`BagWriter.write_steps`).

A batch is n steps of S fixed-length messages ("slots", one topic each, all logged at the
step's time) plus a few irregular messages ("extras") that go before a given slot of a given
step. Every step without extras has the same layout, P bytes: slot after slot, a 31-byte
record header (constant but for the log and publish time) and the message. A run of such
steps is therefore one (steps, P) uint8 matrix, filled a column block at a time (a template
row, the times, each slot's messages): a handful of numpy copies per run instead of a
`struct.pack` and three appends per message. Steps with extras are packed message by message.
"""
from __future__ import annotations

from itertools import groupby
from typing import List, NamedTuple, Sequence, Tuple

import numpy as np

from .mcap_file import MESSAGE_HEADER, MESSAGE_LENGTH_BASE, MESSAGE_RECORD_OVERHEAD, OP_MESSAGE

_TIME_OFFSET = 15  # of the log time in a record header; the publish time follows it


class Slot(NamedTuple):
    channel: int
    length: int  # bytes of each message
    data: np.ndarray  # uint8 (n, length): step i's message in row i


class Extra(NamedTuple):
    step: int
    slot: int  # written before this slot's message; S: after the step's last
    channel: int
    data: bytes
    log_time: int


class Records(NamedTuple):
    data: np.ndarray  # uint8: the records back to back
    sizes: np.ndarray  # int64: bytes of each record
    channels: np.ndarray  # int64: channel id of each
    times: np.ndarray  # int64: log time (= publish time) of each


def step_records(times: np.ndarray, slots: Sequence[Slot], extras: Sequence[Extra]) -> Records:
    """The batch's records in `BagWriter.write_steps`' order: step by step, slot by slot, each
    extra (in the given order) just before its slot. `extras` sorted by (step, slot)."""
    n = len(times)
    sizes = np.array([MESSAGE_RECORD_OVERHEAD + s.length for s in slots], np.int64)
    step_bytes = int(sizes.sum())
    by_step = {step: list(group) for step, group in groupby(extras, key=lambda e: e.step)}
    extra_steps = list(by_step)
    total = n * step_bytes + sum(MESSAGE_RECORD_OVERHEAD + len(e.data) for e in extras)
    out = np.empty(total, np.uint8)
    template = _template(slots)
    pieces: List[Tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    position, step = 0, 0
    for irregular in extra_steps + [n]:
        if irregular > step:  # the regular run [step, irregular)
            rows = irregular - step
            view = out[position:position + rows * step_bytes].reshape(rows, step_bytes)
            _fill_run(view, template, times[step:irregular], slots, step)
            pieces.append(_run_meta(slots, sizes, times[step:irregular]))
            position += rows * step_bytes
        if irregular < n:
            record, meta = _irregular_step(irregular, int(times[irregular]), slots, by_step[irregular])
            out[position:position + len(record)] = np.frombuffer(record, np.uint8)
            pieces.append(meta)
            position += len(record)
        step = irregular + 1
    if position != total:
        raise AssertionError(f"step records: {position} bytes laid out, {total} expected")
    if not pieces:
        empty = np.empty(0, np.int64)
        return Records(out, empty, empty, empty)
    channels, times_out, record_sizes = (np.concatenate(parts) for parts in zip(*pieces))
    return Records(out, record_sizes, channels, times_out)


def _template(slots: Sequence[Slot]) -> np.ndarray:
    """One regular step's bytes with the times and messages zero."""
    parts = []
    for slot in slots:
        parts.append(MESSAGE_HEADER.pack(OP_MESSAGE, MESSAGE_LENGTH_BASE + slot.length, slot.channel, 0, 0, 0))
        parts.append(bytes(slot.length))
    return np.frombuffer(b"".join(parts), np.uint8)


def _fill_run(view: np.ndarray, template: np.ndarray, times: np.ndarray, slots: Sequence[Slot], first: int) -> None:
    """Rows of `view` = the steps from `first` on: template, then each slot's times and message."""
    view[:] = template
    stamps = np.empty((len(times), 2), "<u8")  # log time, publish time = log time
    stamps[:] = times[:, None]
    stamp_bytes = stamps.view(np.uint8)
    offset = 0
    for slot in slots:
        at = offset + _TIME_OFFSET
        view[:, at:at + 16] = stamp_bytes
        at += 16
        if slot.length:
            view[:, at:at + slot.length] = slot.data[first:first + len(times)]
        offset = at + slot.length


def _run_meta(slots: Sequence[Slot], sizes: np.ndarray, times: np.ndarray):
    """(channels, log times, sizes) of a regular run, message by message."""
    rows = len(times)
    channels = np.array([s.channel for s in slots], np.int64)
    return np.tile(channels, rows), np.repeat(times, len(slots)), np.tile(sizes, rows)


def _irregular_step(step: int, t: int, slots: Sequence[Slot], extras: Sequence[Extra]):
    """A step with extras, packed message by message: (its bytes, (channels, times, sizes))."""
    parts, channels, times, sizes = [], [], [], []

    def add(channel: int, data, log_time: int) -> None:
        parts.append(MESSAGE_HEADER.pack(OP_MESSAGE, MESSAGE_LENGTH_BASE + len(data), channel, 0, log_time, log_time))
        parts.append(data)
        channels.append(channel)
        times.append(log_time)
        sizes.append(MESSAGE_RECORD_OVERHEAD + len(data))

    pending = list(extras)
    for index in range(len(slots) + 1):
        while pending and pending[0].slot == index:
            extra = pending.pop(0)
            add(extra.channel, extra.data, extra.log_time)
        if index < len(slots):
            slot = slots[index]
            add(slot.channel, slot.data[step].tobytes(), t)
    if pending:
        raise AssertionError(f"step {step}: extras {pending} are not sorted by slot")
    return b"".join(parts), (np.array(channels, np.int64), np.array(times, np.int64), np.array(sizes, np.int64))
