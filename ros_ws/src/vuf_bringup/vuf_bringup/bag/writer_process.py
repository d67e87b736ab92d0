"""A `BagWriter` in a process of its own: the core backend's bag is written on the other core.

Writing nine messages a step through mcap's pure-Python chunk builder costs ~160 µs, a quarter
of a core-backend step (docs/benchmarks.md). `BagWriterProcess` takes the same calls as
`BagWriter` (`add_graph_topics`, `write`, `close`, `counts`) and hands the messages in batches
to a child process that owns the real writer, so the bag is the same file, written the same way.

Nothing is lost on the way: the parent keeps what the child has not acknowledged it is ready
for, a child that fails makes the next call raise with its error, and a parent that dies leaves
the child to close the bag with every batch it received (end of file on the pipe).
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing
import signal
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

from vuf_msgs_py.topics import TOPICS

from .writer import BagWriter, WriterOptions

BATCH_MESSAGES = 2048  # per pipe message: ~230 steps of the graph's nine topics
_START_TIMEOUT_S = 60.0


class BagWriterError(RuntimeError):
    """The writer process failed; the message has its error and what is on disk."""


def _child(conn, path: str, options: WriterOptions, names: Sequence[str]) -> bool:
    """Write what the parent sends until it says close (or is gone); False after an error."""
    # Ctrl-C reaches the whole process group: the parent decides when the bag closes.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    writer = None
    try:
        writer = BagWriter(path, options)
        writer.add_graph_topics(list(names))
        conn.send(("ready",))
        write = writer.write
        while True:
            try:
                item = conn.recv()
            except EOFError:  # the parent is gone: keep what arrived
                break
            if item[0] == "close":
                break
            if item[0] == "steps":
                _write_steps(write, names, *item[1:])
                continue
            for index, data, log_time_ns in item[1]:
                write(names[index], data, log_time_ns)
        writer.close()
        conn.send(("closed", writer.counts))
        return True
    except BaseException as err:  # reported to the parent, which raises it
        detail = "".join(traceback.format_exception_only(type(err), err)).strip()
        try:
            conn.send(("error", detail))
        except OSError:
            pass
        if writer is not None and not writer.closed:
            try:
                writer.close()
            except Exception:  # the first error is the one to report
                pass
        return False


def _write_steps(write, names: Sequence[str], times: Sequence[int], slots, extras) -> None:
    """Step i: each slot's i-th message at log time times[i], each extra before its slot."""
    extras = list(reversed(extras))
    last = len(slots)
    for i, t in enumerate(times):
        for slot in range(last + 1):
            while extras and extras[-1][0] == i and extras[-1][1] == slot:
                _, _, index, data, log_time_ns = extras.pop()
                write(names[index], data, log_time_ns)
            if slot < last:
                index, length, data = slots[slot]
                write(names[index], data[i * length:(i + 1) * length], t)


class BagWriterProcess:
    """`BagWriter` for the graph's topics, written by a child process (see the module doc)."""

    def __init__(self, path: Union[str, Path], options: WriterOptions = WriterOptions(),
                 topic_names: Optional[Sequence[str]] = None) -> None:
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise FileExistsError(f"bag path {self.path} exists and is not an empty directory; not overwriting")
        self.names: Tuple[str, ...] = tuple(topic_names if topic_names is not None else TOPICS)
        unknown = [n for n in self.names if n not in TOPICS]
        if unknown:
            raise ValueError(f"unknown topics {unknown}; graph topics are {sorted(TOPICS)}")
        self._index: Dict[str, int] = {name: i for i, name in enumerate(self.names)}
        self._counts: Dict[str, int] = dict.fromkeys(self.names, 0)
        # A fresh interpreter, not multiprocessing's fork (the parent may hold DDS or BLAS threads
        # mid-lock) nor its spawn (which re-imports the caller's main script: a user's script
        # without a __main__ guard would start itself again).
        self._conn, child_conn = multiprocessing.Pipe()
        fd = child_conn.fileno()
        self._process = subprocess.Popen(
            [sys.executable, "-m", __name__, str(fd), str(self.path), json.dumps(dataclasses.asdict(options)),
             *self.names], pass_fds=(fd,), stdin=subprocess.DEVNULL)
        child_conn.close()
        self._batch: List[Tuple[int, bytes, int]] = []
        self._waiting: List[tuple] = []  # pipe messages held until the child is ready
        self._ready = False
        self.closed = False
        self.final_counts: Optional[Dict[str, int]] = None

    def wait_ready(self, timeout: float = _START_TIMEOUT_S) -> None:
        """Block until the child has created the bag (writes never wait for it)."""
        if not self._ready:
            self._expect("ready", timeout)
        self._flush_waiting()

    @property
    def pid(self) -> int:
        return self._process.pid

    def _alive(self) -> bool:
        return self._process.poll() is None

    def add_graph_topics(self, names: Optional[Sequence[str]] = None) -> None:
        """The child registered `topic_names` at start; this checks the caller agrees."""
        if names is not None and tuple(names) != self.names:
            raise ValueError(f"topics {list(names)} differ from this writer's {list(self.names)}")

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        index = self._topic_index(topic)
        if self.closed:
            raise RuntimeError(f"bag {self.path} is closed")
        self._batch.append((index, data, int(log_time_ns)))
        self._counts[topic] += 1
        if len(self._batch) >= BATCH_MESSAGES:
            self._send_batch()

    def write_steps(self, times: Sequence[int], messages: Sequence[Tuple[str, int, bytes]],
                    extras: Sequence[Tuple[int, int, str, bytes, int]] = ()) -> None:
        """len(times) steps in one pipe message (vuf_bringup.step_batch): `messages` are
        (topic, length, data) with one `length`-byte message per step in `data`, logged at that
        step's time; `extras` (step, slot, topic, data, log time) go before slot `slot` of their
        step (slot len(messages): after the step), in the order given."""
        if self.closed:
            raise RuntimeError(f"bag {self.path} is closed")
        n = len(times)
        slots = []
        for topic, length, data in messages:
            if len(data) != n * length:
                raise ValueError(f"{topic}: {len(data)} bytes are not {n} messages of {length}")
            slots.append((self._topic_index(topic), int(length), data))
        rows = [(step, slot, self._topic_index(topic), data, int(t)) for step, slot, topic, data, t in extras]
        if any(not (0 <= step < n and 0 <= slot <= len(slots)) for step, slot, *_ in rows):
            raise ValueError(f"an extra message is outside the {n} steps or their {len(slots)} slots")
        for topic, _, _ in messages:
            self._counts[topic] += n
        for _, _, topic, _, _ in extras:
            self._counts[topic] += 1
        if self._batch:  # what was written before goes first
            self._waiting.append(("batch", self._batch))
            self._batch = []
        self._waiting.append(("steps", [int(t) for t in times], slots, sorted(rows, key=lambda r: r[:2])))
        self._send_waiting()

    def _topic_index(self, topic: str) -> int:
        try:
            return self._index[topic]
        except KeyError:
            raise KeyError(f"topic {topic!r} is not in this bag; its topics are {sorted(self.names)}") from None

    @property
    def counts(self) -> Dict[str, int]:
        """Messages accepted per topic (the child's own count once closed)."""
        return dict(self.final_counts if self.final_counts is not None else self._counts)

    def close(self) -> None:
        """Send what is left, let the child close the bag, and wait for it."""
        if self.closed:
            return
        self.closed = True
        try:
            if self._batch:
                self._waiting.append(("batch", self._batch))
                self._batch = []
            if not self._ready:
                self._expect("ready", _START_TIMEOUT_S)
            self._flush_waiting()
            try:
                self._conn.send(("close",))
            except OSError as err:  # the child died after the last batch went (a race a loaded machine wins)
                raise self._failure(f"cannot send to it ({err})") from None
            reply = self._expect("closed", None)
            self.final_counts = reply[1]
        finally:
            try:
                self._process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._conn.close()
        if self.final_counts != self._counts:
            raise BagWriterError(f"bag {self.path}: the writer process holds {self.final_counts}, "
                                 f"{self._counts} were written")

    # -- internals ----------------------------------------------------------------------
    def _send_batch(self) -> None:
        self._waiting.append(("batch", self._batch))
        self._batch = []
        self._send_waiting()

    def _send_waiting(self) -> None:
        if not self._ready and self._conn.poll():
            self._expect("ready", 0.0)
        if self._ready:
            self._flush_waiting()

    def _flush_waiting(self) -> None:
        if self._conn.poll():  # only an error can come before "closed"
            self._expect("no message", 0.0)
        for item in self._waiting:
            try:
                self._conn.send(item)
            except OSError as err:
                raise self._failure(f"cannot send to it ({err})") from None
        self._waiting = []

    def _expect(self, what: str, timeout: Optional[float]):
        """The child's next reply, which must be `what`; an error or a dead child raises."""
        waited = 0.0
        while not self._conn.poll(0.5 if timeout is None else min(0.5, max(timeout - waited, 0.0))):
            waited += 0.5
            if not self._alive():
                raise self._failure(f"it exited with code {self._process.returncode}")
            if timeout is not None and waited >= timeout:
                raise self._failure(f"no {what!r} within {timeout:g} s")
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):  # OSError: ECONNRESET when it died with our bytes unread
            raise self._failure(f"it closed the pipe (exit code {self._process.poll()})") from None
        if reply[0] == "error":
            raise self._failure(reply[1])
        if reply[0] != what:
            raise self._failure(f"unexpected reply {reply[0]!r}, expected {what!r}")
        if what == "ready":
            self._ready = True
        return reply

    def _failure(self, detail: str) -> BagWriterError:
        self.closed = True
        return BagWriterError(f"bag writer process for {self.path} failed: {detail}; "
                              f"what it had written is in {self.path} (vuf bag info)")


def main(argv: Sequence[str]) -> int:
    """The child: python -m vuf_bringup.bag.writer_process FD PATH OPTIONS_JSON TOPIC..."""
    fd, path, options, *names = argv
    return 0 if _child(Connection(int(fd)), path, WriterOptions(**json.loads(options)), names) else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
