"""`ros2 bag info` for our bags: facts from the MCAP files themselves (summary statistics when
indexed, a scan up to the last complete chunk when not), formatted like rosbag2_py does."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from mcap.reader import SeekingReader

from .metadata import METADATA_FILE, STORAGE_ID, read_metadata_yaml
from .reader import BagReader

PathLike = Union[str, Path]
_INDENT = " " * 19  # rosbag2's column: the longest label ("Topic information: ")


def bag_info(path: PathLike) -> Dict[str, Any]:
    """Files, size, storage, time range, counts and per-topic type/count/format of a bag."""
    path = Path(path)
    reader = BagReader(path)
    counts: Dict[str, int] = {}
    types: Dict[str, str] = {}
    formats: Dict[str, str] = {}
    start: Optional[int] = None
    end: Optional[int] = None
    for f in reader.files:
        for topic, n, low, high in _file_counts(f, types, formats):
            counts[topic] = counts.get(topic, 0) + n
            if n:
                start = low if start is None else min(start, low)
                end = high if end is None else max(end, high)
    metadata = _metadata(path)
    total = sum(counts.values())
    return {
        "path": str(path),
        "files": [f.path.name for f in reader.files],
        "bag_size": sum(f.path.stat().st_size for f in reader.files),
        "storage_id": STORAGE_ID,
        "ros_distro": metadata.get("ros_distro") or "unknown",
        "start_ns": start if total else 0,
        "end_ns": end if total else 0,
        "duration_ns": (end - start) if total else 0,
        "message_count": total,
        "topics": [{"name": t, "type": types.get(t, ""), "count": counts[t],
                    "serialization_format": formats.get(t, "")} for t in counts],
        "indexed": reader.indexed,
        "truncated": any(f.scan is not None and not f.scan.complete for f in reader.files),
        "custom_data": metadata.get("custom_data") or {},
    }


def _file_counts(f, types: Dict[str, str], formats: Dict[str, str]):
    """(topic, count, first log time, last log time) per channel of one file."""
    if f.indexed:
        with f.path.open("rb") as handle:
            summary = SeekingReader(handle).get_summary()
        stats = summary.statistics
        by_channel = dict(stats.channel_message_counts) if stats else {}
        span = (stats.message_start_time, stats.message_end_time) if stats else (0, 0)
        per_topic = {c.id: (by_channel.get(c.id, 0), span) for c in summary.channels.values()}
    else:
        per_topic = {}
        for _schema, channel, message in f.messages(None):
            n, (low, high) = per_topic.get(channel.id, (0, (message.log_time, message.log_time)))
            per_topic[channel.id] = (n + 1, (min(low, message.log_time), max(high, message.log_time)))
    rows = []
    for channel in f.channels.values():
        schema = f.schemas.get(channel.schema_id)
        types[channel.topic] = schema.name if schema else ""
        formats[channel.topic] = channel.message_encoding
        n, (low, high) = per_topic.get(channel.id, (0, (0, 0)))
        rows.append((channel.topic, n, low, high))
    return rows


def _metadata(path: Path) -> Dict[str, Any]:
    if path.is_dir() and (path / METADATA_FILE).is_file():
        try:
            return read_metadata_yaml(path)
        except (OSError, ValueError):
            return {}
    return {}


def _file_size(size: int) -> str:
    value, index = float(size), 0
    units = ("B", "KiB", "MiB", "GiB", "TiB")
    while value >= 1024 and index < 4:
        value /= 1024
        index += 1
    return f"{value:.0f} {units[index]}" if index == 0 else f"{value:.1f} {units[index]}"


def _seconds(ns: int) -> str:
    ms = ns // 1_000_000
    return f"{ms // 1000}.{ms % 1000:03d}"


def _time_point(ns: int) -> str:
    ms = ns // 1_000_000
    local = time.localtime(ms // 1000)
    date = time.strftime("%b %e %Y", local)
    clock = time.strftime("%H:%M:%S", local)
    return f"{date} {clock}.{ms % 1000:03d} ({_seconds(ns)})"


def _lines(first: str, rest: List[str]) -> str:
    if not rest:
        return first + "\n"
    return first + rest[0] + "\n" + "".join(_INDENT + item + "\n" for item in rest[1:])


def format_bag_info(info: Dict[str, Any]) -> str:
    """Text in the layout of `ros2 bag info` (rosbag2_py format_bag_meta_data)."""
    topics = [f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}" for t in info["topics"]]
    text = "\n"
    text += _lines("Files:             ", list(info["files"]))
    text += f"Bag size:          {_file_size(info['bag_size'])}\n"
    text += f"Storage id:        {info['storage_id']}\n"
    text += f"ROS Distro:        {info['ros_distro']}\n"
    text += f"Duration:          {_seconds(info['duration_ns'])}s\n"
    text += f"Start:             {_time_point(info['start_ns'])}\n"
    text += f"End:               {_time_point(info['end_ns'])}\n"
    text += f"Messages:          {info['message_count']}\n"
    text += _lines("Topic information: ", topics)
    if info.get("truncated"):
        text += "Note:              file is truncated (no index); counts are up to its last complete chunk\n"
    return text
