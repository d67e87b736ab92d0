"""StepBatch + BagWriter.write_steps: the bag a batch of steps makes is, byte for byte, the bag
the per-message encoder and `BagWriter.write` make from the same steps (irregular messages
where they were inserted, plain writes before and after)."""
import struct

import numpy as np
import pytest

from vuf_bringup.bag.reader import BagReader
from vuf_bringup.bag.writer import BagWriter, WriterOptions
from vuf_bringup.step_batch import StepBatch
from vuf_msgs_py import cdr, cdr_batch, topics

SLOTS = [(topics.WRENCH, cdr_batch.wrench_stamped()), (topics.CLOCK_TOPIC, cdr_batch.clock()),
         (topics.OFFSET, cdr_batch.vector3_stamped())]


def _contents(bag_dir):
    return [(m.topic, m.log_time_ns, m.raw) for m in BagReader(bag_dir).messages(decode=False)]


@pytest.mark.parametrize("options", [WriterOptions(), WriterOptions(chunk_size=1024, flush_interval_s=0.005)],
                         ids=["default", "small chunks"])
def test_batched_steps_make_the_per_message_bag(tmp_path, options):
    rng = np.random.default_rng(5)
    direct = BagWriter(tmp_path / "direct" / "bag", options)
    batched = BagWriter(tmp_path / "batched" / "bag", options)
    for writer in (direct, batched):
        writer.add_graph_topics()
    steps = StepBatch(batched, SLOTS, capacity=4)  # 10 steps: two full batches and a partial one
    first = cdr.point_stamped(0, (1.0, 2.0, 3.0))
    direct.write(topics.SURFACE, first, 0)
    batched.write(topics.SURFACE, first, 0)
    for k in range(10):
        t_ns = k * 2_000_000
        w, x = rng.normal(size=6), rng.normal()
        if k % 3 == 0:  # a report between the clock and the offset, as the core loop's diagnostics
            steps.insert(topics.DIAGNOSTICS, bytes([k]) * 8, t_ns, before=topics.OFFSET)
        direct.write(topics.WRENCH, cdr.wrench_stamped(t_ns, w[:3], w[3:]), t_ns)
        direct.write(topics.CLOCK_TOPIC, cdr.clock(t_ns), t_ns)
        if k % 3 == 0:
            direct.write(topics.DIAGNOSTICS, bytes([k]) * 8, t_ns)
        direct.write(topics.OFFSET, cdr.vector3_stamped(t_ns, (x, 0.0, 0.0)), t_ns)
        if k in (3, 7):  # after the step, logged at the next step's time (a protective stop's report)
            steps.insert(topics.DIAGNOSTICS, b"stop", t_ns + 2_000_000)
            steps.insert(topics.DIAGNOSTICS, b"stop again", t_ns + 2_000_000)
            direct.write(topics.DIAGNOSTICS, b"stop", t_ns + 2_000_000)
            direct.write(topics.DIAGNOSTICS, b"stop again", t_ns + 2_000_000)
        steps.step(t_ns, (*w.tolist(), x, 0.0, 0.0))
    steps.insert(topics.DIAGNOSTICS, b"an open step", 99)  # never closed: dropped with its step
    steps.flush()
    last = cdr.clock(10**9)
    direct.write(topics.CLOCK_TOPIC, last, 10**9)
    batched.write(topics.CLOCK_TOPIC, last, 10**9)
    assert batched.counts == direct.counts and batched.flushed_counts == direct.flushed_counts
    direct.close()
    batched.close()
    want = _contents(direct.path)
    assert len(want) == 1 + 30 + 4 + 4 + 1
    assert _contents(batched.path) == want
    assert batched.mcap_path.read_bytes() == direct.mcap_path.read_bytes()
    assert (batched.path / "metadata.yaml").read_text() == (direct.path / "metadata.yaml").read_text()


def test_bad_steps_are_refused(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_graph_topics()
    steps = StepBatch(writer, SLOTS)
    with pytest.raises(struct.error, match="not a float"):  # a None is no number: no NaN made up for it
        steps.step(0, (0.0,) * 6 + (None, 0.0, 0.0))
    with pytest.raises(struct.error, match="expected 9 items"):
        steps.step(0, (0.0,) * 8)
    with pytest.raises(ValueError, match=f"{topics.WRENCH}: 76 bytes are not 2 messages of 76"):
        writer.write_steps([0, 1], [(topics.WRENCH, 76, b"\0" * 76)])
    with pytest.raises(ValueError, match="outside the 1 steps"):
        writer.write_steps([0], [(topics.CLOCK_TOPIC, 12, cdr.clock(0))], [(1, 0, topics.DIAGNOSTICS, b"", 0)])
    with pytest.raises(KeyError, match="'/nope' was not added"):
        writer.write_steps([0], [("/nope", 12, cdr.clock(0))])
    writer.close()
    assert sum(writer.counts.values()) == 0, "nothing refused was counted or written"
    assert _contents(writer.path) == []
