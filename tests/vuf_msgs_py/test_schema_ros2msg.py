"""ros2msg schema text in rosbag2's format, checked against the installed .msg files and two
independent decoders (mcap_ros2, rosbags)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from vuf_msgs_py.schema import SchemaNotFoundError, ros2msg_schema, split_type_name, type_hash
from vuf_msgs_py.topics import TOPICS

PREFIX = Path(os.environ.get("AMENT_PREFIX_PATH", sys.prefix).split(os.pathsep)[0])
RULE = "=" * 80


def raw_msg(pkg: str, name: str, prefix: Path = PREFIX) -> str:
    return (prefix / "share" / pkg / "msg" / f"{name}.msg").read_text()


def test_wrench_stamped_is_rosbag2_concatenation():
    # rosbag2: root text, then dependencies depth first, each definition's dependencies sorted
    # (geometry_msgs/Wrench < std_msgs/Header), each once, after "\n" + 80 '=' + "MSG: pkg/Type".
    expected = raw_msg("geometry_msgs", "WrenchStamped")
    for pkg, name in (("geometry_msgs", "Wrench"), ("geometry_msgs", "Vector3"),
                      ("std_msgs", "Header"), ("builtin_interfaces", "Time")):
        expected += f"\n{RULE}\nMSG: {pkg}/{name}\n" + raw_msg(pkg, name)
    assert ros2msg_schema("geometry_msgs/msg/WrenchStamped") == expected
    assert ros2msg_schema("geometry_msgs/WrenchStamped") == expected


def test_schema_sections_are_delimited_exactly():
    text = ros2msg_schema("geometry_msgs/msg/WrenchStamped")
    lines = text.split("\n")
    rule_lines = [i for i, line in enumerate(lines) if set(line) == {"="}]
    assert all(len(lines[i]) == 80 for i in rule_lines)
    names = [lines[i + 1] for i in rule_lines]
    assert names == ["MSG: geometry_msgs/Wrench", "MSG: geometry_msgs/Vector3", "MSG: std_msgs/Header",
                     "MSG: builtin_interfaces/Time"]
    # Vector3 is used twice (force, torque) but defined once.
    assert text.count("MSG: geometry_msgs/Vector3") == 1


def _wrench():
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345_000_000
    msg.header.frame_id = "base_link"
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = 4.75, -0.5, 1e-3
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = 0.25, 2.0, -3.5
    return msg


def test_mcap_ros2_decodes_a_message_with_the_schema():
    from mcap_ros2._dynamic import generate_dynamic

    msg = _wrench()
    name = "geometry_msgs/msg/WrenchStamped"
    decoded = generate_dynamic(name, ros2msg_schema(name))[name](serialize_message(msg))
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (12, 345_000_000)
    assert decoded.header.frame_id == "base_link"
    assert (decoded.wrench.force.x, decoded.wrench.force.y, decoded.wrench.force.z) == (4.75, -0.5, 1e-3)
    assert (decoded.wrench.torque.x, decoded.wrench.torque.y, decoded.wrench.torque.z) == (0.25, 2.0, -3.5)


def test_rosbags_decodes_a_message_with_the_schema():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    msg = _wrench()
    name = "geometry_msgs/msg/WrenchStamped"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(ros2msg_schema(name), name))
    decoded = store.deserialize_cdr(serialize_message(msg), name)
    assert decoded.header.frame_id == "base_link"
    assert decoded.header.stamp.nanosec == 345_000_000
    assert decoded.wrench.force.x == 4.75 and decoded.wrench.torque.z == -3.5


@pytest.mark.parametrize("type_name", sorted({t.type for t in TOPICS.values()}))
def test_every_graph_type_parses_in_rosbags_and_matches_its_hash(type_name):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(ros2msg_schema(type_name), type_name))
    # rosbags computes RIHS01 from the parsed definitions: a second implementation of the hash.
    assert store.hash_rihs01(type_name) == type_hash(type_name)


def test_unqualified_names_and_bare_header(tmp_path, monkeypatch):
    msg_dir = tmp_path / "share" / "fake_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    root = "# root\nZeta z\nAlpha[] alphas\nHeader header\nfloat64 x\n"
    alpha = "Zeta inner\nuint8 FLAG=1\nstring<=8 short_name\n"
    zeta = "int32[3] values\n"
    (msg_dir / "Root.msg").write_text(root)
    (msg_dir / "Alpha.msg").write_text(alpha)
    (msg_dir / "Zeta.msg").write_text(zeta)
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}{os.pathsep}{PREFIX}")
    # Sorted: fake_msgs/Alpha, fake_msgs/Zeta, std_msgs/Header; Zeta is first met inside Alpha.
    expected = (root + f"\n{RULE}\nMSG: fake_msgs/Alpha\n" + alpha + f"\n{RULE}\nMSG: fake_msgs/Zeta\n" + zeta
                + f"\n{RULE}\nMSG: std_msgs/Header\n" + raw_msg("std_msgs", "Header")
                + f"\n{RULE}\nMSG: builtin_interfaces/Time\n" + raw_msg("builtin_interfaces", "Time"))
    assert ros2msg_schema("fake_msgs/msg/Root") == expected


def test_missing_type_names_type_and_prefixes(tmp_path, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    with pytest.raises(SchemaNotFoundError) as err:
        ros2msg_schema("nosuch_msgs/msg/Thing")
    assert "nosuch_msgs/msg/Thing" in str(err.value) and str(tmp_path) in str(err.value)


def test_missing_dependency_is_reported(tmp_path, monkeypatch):
    msg_dir = tmp_path / "share" / "half_msgs" / "msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Top.msg").write_text("Missing m\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    with pytest.raises(SchemaNotFoundError, match="half_msgs/msg/Missing.*dependency of .half_msgs/msg/Top"):
        ros2msg_schema("half_msgs/Top")


@pytest.mark.parametrize("bad", ["WrenchStamped", "a/b/c/d", "geometry_msgs/msg/", "9pkg/Type", ""])
def test_bad_type_names(bad):
    with pytest.raises(ValueError, match="expected 'pkg/msg/Type'"):
        split_type_name(bad)


def test_results_are_cached():
    first = ros2msg_schema("sensor_msgs/msg/JointState")
    assert ros2msg_schema("sensor_msgs/msg/JointState") is first
    assert ros2msg_schema("sensor_msgs/JointState") is first


def test_prefix_walk_without_ament_index_python(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ament_index_python", None)
    monkeypatch.setitem(sys.modules, "ament_index_python.packages", None)
    # A fresh prefix list: the cache is keyed by AMENT_PREFIX_PATH, so this lookup really walks.
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}{os.pathsep}{PREFIX}")
    expected = raw_msg("geometry_msgs", "Vector3Stamped")
    for pkg, name in (("geometry_msgs", "Vector3"), ("std_msgs", "Header"), ("builtin_interfaces", "Time")):
        expected += f"\n{RULE}\nMSG: {pkg}/{name}\n" + raw_msg(pkg, name)
    assert ros2msg_schema("geometry_msgs/msg/Vector3Stamped") == expected
