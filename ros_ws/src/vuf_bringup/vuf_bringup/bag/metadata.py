"""rosbag2 metadata: ``metadata.yaml`` (version 9, as Jazzy's ros2 bag record writes it) and
the ``offered_qos_profiles`` YAML of MCAP channels."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import yaml

from vuf_msgs_py.topics import QoSSpec

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
# RMW_DURATION_INFINITE as rosbag2 serializes it: what a default publisher offers.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}

QoSLike = Union[QoSSpec, Mapping[str, Any]]


def qos_profile(spec: QoSLike) -> Dict[str, Any]:
    """One offered QoS profile in rosbag2's v9 form (policy names, infinite durations)."""
    if isinstance(spec, Mapping):
        return dict(spec)
    return {
        "history": spec.history,
        "depth": int(spec.depth),
        "reliability": spec.reliability,
        "durability": spec.durability,
        "deadline": dict(INFINITE_DURATION),
        "lifespan": dict(INFINITE_DURATION),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE_DURATION),
        "avoid_ros_namespace_conventions": False,
    }


def qos_profiles(qos: Union[None, QoSLike, Sequence[QoSLike]]) -> List[Dict[str, Any]]:
    if qos is None:
        return []
    if isinstance(qos, (QoSSpec, Mapping)):
        qos = [qos]
    return [qos_profile(q) for q in qos]


# libyaml's emitter when present: metadata.yaml is rewritten after every chunk.
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False, default_flow_style=False)


def offered_qos_yaml(profiles: List[Dict[str, Any]]) -> str:
    """The channel-metadata string (rosbag2 stores the profile list as a YAML document)."""
    return dump_yaml(profiles).strip() if profiles else ""


def parse_offered_qos(text: str) -> List[Dict[str, Any]]:
    """Inverse of `offered_qos_yaml` ("" or malformed → no profiles)."""
    if not text:
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return [dict(p) for p in data if isinstance(p, Mapping)] if isinstance(data, list) else []


@dataclass
class TopicEntry:
    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: List[Dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


def bagfile_information(
    files: Sequence[str],
    topics: Sequence[TopicEntry],
    start_ns: Optional[int],
    end_ns: Optional[int],
    custom_data: Optional[Mapping[str, str]] = None,
    ros_distro: Optional[str] = None,
) -> Dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping for one-file-per-entry bags."""
    count = sum(t.message_count for t in topics)
    start = int(start_ns) if count and start_ns is not None else 0
    duration = max(0, int(end_ns) - start) if count and end_ns is not None else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": t.offered_qos_profiles,
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
            for name in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro or os.environ.get("ROS_DISTRO") or "jazzy",
    }


def write_metadata_yaml(bag_dir: Path, info: Mapping[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically, so a crash never leaves half a file."""
    return _replace(Path(bag_dir) / METADATA_FILE, dump_yaml({"rosbag2_bagfile_information": dict(info)}))


def _replace(path: Path, text: str) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


class MetadataYaml:
    """`write_metadata_yaml` for a bag whose metadata.yaml is rewritten after every chunk.

    Between two chunks only integers change (counts, start, duration), and PyYAML's
    representer takes ~3 ms for the ~600 nodes of the graph's eleven topics. So the text is
    dumped once with a placeholder number for each integer, cut at the placeholders, and the
    integers are put between the pieces (an int is a plain scalar, its digits change nothing
    around it). Whenever anything else changes (a topic added), the pieces are made again and
    checked against `dump_yaml` of the real values; if a placeholder's digits are also found
    elsewhere in the text (a topic name made of them), every write uses `dump_yaml`.
    """

    _PLACEHOLDER = 10**40  # + i: all of one width, so none contains another

    def __init__(self, bag_dir: Path) -> None:
        self.path = Path(bag_dir) / METADATA_FILE
        self._skeleton: Any = None
        self._pieces: Optional[List[str]] = None

    def write(self, info: Mapping[str, Any]) -> Path:
        return _replace(self.path, self.text(info))

    def text(self, info: Mapping[str, Any]) -> str:
        data = {"rosbag2_bagfile_information": dict(info)}
        values: List[int] = []
        skeleton = _lift_ints(data, values.append, lambda v: _INT)
        if skeleton != self._skeleton:
            self._skeleton = skeleton
            self._pieces = None
            full = dump_yaml(data)
            pieces = self._cut(data, len(values))
            if pieces is not None and _join(pieces, values) == full:
                self._pieces = pieces
            return full
        return dump_yaml(data) if self._pieces is None else _join(self._pieces, values)

    def _cut(self, data: Any, count: int) -> Optional[List[str]]:
        marks = iter(range(self._PLACEHOLDER, self._PLACEHOLDER + count))
        text = dump_yaml(_lift_ints(data, lambda v: None, lambda v: next(marks)))
        pieces, position = [], 0
        for i in range(count):
            mark = str(self._PLACEHOLDER + i)
            at = text.find(mark, position)
            if at < 0 or text.count(mark) != 1:  # only then is this the integer's own place
                return None
            pieces.append(text[position:at])
            position = at + len(mark)
        pieces.append(text[position:])
        return pieces


_INT = object()  # where an integer was, in a skeleton


def _lift_ints(value: Any, seen, replace) -> Any:
    """`value` rebuilt with each int (not bool) replaced by replace(int), in dump order; seen(int) for each."""
    if type(value) is int:
        seen(value)
        return replace(value)
    if isinstance(value, dict):
        return {k: _lift_ints(v, seen, replace) for k, v in value.items()}
    if isinstance(value, list):
        return [_lift_ints(v, seen, replace) for v in value]
    return value


def _join(pieces: List[str], values: List[int]) -> str:
    out = [pieces[0]]
    for value, piece in zip(values, pieces[1:]):
        out.append(str(value))
        out.append(piece)
    return "".join(out)


def read_metadata_yaml(bag_dir: Path) -> Dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping; ValueError names the file if malformed."""
    path = Path(bag_dir) / METADATA_FILE
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise ValueError(f"{path} is not rosbag2 metadata: no 'rosbag2_bagfile_information' mapping")
    return data["rosbag2_bagfile_information"]
