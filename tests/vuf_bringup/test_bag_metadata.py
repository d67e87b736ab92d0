"""MetadataYaml (metadata.yaml rewritten after every chunk, its integers put into one dump's
text): always the text `dump_yaml` makes, whatever the topics, counts, times and custom data,
and it takes the fast path when only integers change."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_bringup.bag.metadata import (
    METADATA_FILE,
    MetadataYaml,
    TopicEntry,
    bagfile_information,
    dump_yaml,
    qos_profiles,
    read_metadata_yaml,
)
from vuf_msgs_py.topics import TOPICS

PLACEHOLDER = str(MetadataYaml._PLACEHOLDER)
# text that could fool a placeholder search: digits, the placeholder itself, YAML specials
texts = st.one_of(st.text(max_size=20), st.sampled_from([PLACEHOLDER, PLACEHOLDER + "1", "123", "- a: b", "'", "\n"]))
ints = st.one_of(st.integers(0, 10**6), st.integers(0, 2**64), st.sampled_from([10**40, 10**40 + 1]))


def _entries(names, counts):
    specs = list(TOPICS.values())
    return [TopicEntry(name, specs[i % len(specs)].type, "cdr", qos_profiles(specs[i % len(specs)].qos),
                       "RIHS01_x", count) for i, (name, count) in enumerate(zip(names, counts))]


@settings(max_examples=60, deadline=None)
@given(names=st.lists(texts, min_size=1, max_size=4, unique=True), custom=st.dictionaries(texts, texts, max_size=3),
       rounds=st.lists(st.tuples(ints, ints, st.lists(ints, min_size=4, max_size=4)), min_size=1, max_size=5))
def test_always_the_text_dump_yaml_makes(tmp_path_factory, names, custom, rounds):
    writer = MetadataYaml(tmp_path_factory.mktemp("m"))
    for start, end, counts in rounds:
        info = bagfile_information(["bag_0.mcap"], _entries(names, counts), start, end, custom)
        want = dump_yaml({"rosbag2_bagfile_information": dict(info)})
        assert writer.text(info) == want
    writer.write(info)
    assert (writer.path.parent / METADATA_FILE).read_text() == want


def test_only_integers_changed_takes_the_pieces(tmp_path):
    writer = MetadataYaml(tmp_path)
    names = list(TOPICS)
    writer.write(bagfile_information(["bag_0.mcap"], _entries(names, [0] * len(names)), None, None))
    assert writer._pieces is not None
    pieces = writer._pieces
    info = bagfile_information(["bag_0.mcap"], _entries(names, range(len(names))), 5, 10**10)
    assert writer.text(info) == dump_yaml({"rosbag2_bagfile_information": dict(info)})
    assert writer._pieces is pieces, "the counts and times changed, nothing else: no new dump"
    writer.write(info)
    assert read_metadata_yaml(tmp_path)["message_count"] == sum(range(len(names)))
    grown = bagfile_information(["bag_0.mcap"], _entries(names + ["/new"], range(len(names) + 1)), 5, 10**10)
    assert writer.text(grown) == dump_yaml({"rosbag2_bagfile_information": dict(grown)})
    assert writer._pieces is not pieces, "a topic more: the pieces are made again"


def test_a_placeholder_in_the_text_falls_back_to_dump_yaml(tmp_path):
    writer = MetadataYaml(tmp_path)
    info = bagfile_information(["bag_0.mcap"], _entries(["/a"], [3]), 1, 2, {"note": PLACEHOLDER})
    assert writer.text(info) == dump_yaml({"rosbag2_bagfile_information": dict(info)})
    assert writer._pieces is None
