"""Recovering a truncated MCAP file (a recorder that died) into a new chunked, indexed one.

Every message of every complete chunk (and every complete unchunked message record) before
the cut is kept, with its channel, schema, log/publish time and sequence; metadata and
attachment records before the cut are kept too. The result has a summary, so seeking readers
(and rosbags, ros2 bag) open it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Union

from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, IndexType, Writer

from .metadata import TopicEntry, bagfile_information, parse_offered_qos, read_metadata_yaml, write_metadata_yaml
from .reader import bag_files
from .stream import ScanReport, scan_records

PathLike = Union[str, Path]


@dataclass
class RecoverReport:
    source: str
    destination: str
    source_bytes: int
    bytes_used: int  # source bytes up to the end of the last complete record
    complete: bool  # the source was not truncated after all
    chunks: int  # complete chunks read from the source
    messages: int  # messages written to the destination
    topics: Dict[str, int] = field(default_factory=dict)  # messages per topic
    stop_reason: str = ""


def recover(src_mcap: PathLike, dst_mcap: PathLike, chunk_size: int = 1 << 20,
            compression: str = "zstd") -> RecoverReport:
    """Stream `src_mcap` (cut anywhere) into a new indexed `dst_mcap`; never overwrites."""
    src, dst = Path(src_mcap), Path(dst_mcap)
    if dst.exists():
        raise FileExistsError(f"recover destination {dst} exists; not overwriting")
    if src.resolve() == dst.resolve():
        raise ValueError(f"recover source and destination are the same file: {src}")
    scan = ScanReport(str(src))
    header_profile = _profile(src)
    schema_ids: Dict[int, int] = {}
    channel_ids: Dict[int, int] = {}
    channels: Dict[int, Channel] = {}
    topics: Dict[str, int] = {}
    written = 0
    kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    with dst.open("xb") as out:
        writer = Writer(out, chunk_size=chunk_size, compression=kinds[compression], index_types=IndexType.ALL)
        writer.start(profile=header_profile, library="vuf-force recover")
        for record in scan_records(src, scan):
            if isinstance(record, Schema):
                if record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                if record.id not in channel_ids:
                    schema_id = schema_ids.get(record.schema_id, 0) if record.schema_id else 0
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schema_id, dict(record.metadata))
                    channels[record.id] = record
            elif isinstance(record, Message):
                if record.channel_id not in channel_ids:
                    continue  # a message whose channel record was lost: nothing can decode it
                writer.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                                   record.publish_time, record.sequence)
                topic = channels[record.channel_id].topic
                topics[topic] = topics.get(topic, 0) + 1
                written += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                      record.data)
        writer.finish()
    return RecoverReport(str(src), str(dst), scan.file_size, scan.bytes_used, scan.complete, scan.chunks,
                         written, topics, scan.stop_reason)


def recover_bag(src_dir: PathLike, dst_dir: PathLike) -> RecoverReport:
    """Recover a one-file rosbag2 directory into a new directory with a fresh metadata.yaml."""
    src, dst = Path(src_dir), Path(dst_dir)
    files = bag_files(src)
    if len(files) != 1:
        raise ValueError(f"recover_bag handles one-file bags; {src} has {len(files)} files")
    if dst.exists():
        raise FileExistsError(f"recover destination {dst} exists; not overwriting")
    dst.mkdir(parents=True)
    target = dst / f"{dst.name}_0.mcap"
    report = recover(files[0], target)
    with target.open("rb") as handle:
        summary = SeekingReader(handle).get_summary()
    entries = []
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        entries.append(TopicEntry(
            channel.topic, schema.name if schema else "", channel.message_encoding,
            parse_offered_qos(channel.metadata.get("offered_qos_profiles", "")),
            channel.metadata.get("topic_type_hash", ""), report.topics.get(channel.topic, 0)))
    stats = summary.statistics
    start, end = (stats.message_start_time, stats.message_end_time) if stats and stats.message_count else (None, None)
    old = _old_metadata(src)
    write_metadata_yaml(dst, bagfile_information([target.name], entries, start, end,
                                                 old.get("custom_data"), old.get("ros_distro")))
    return report


def _old_metadata(src: Path) -> dict:
    try:
        return read_metadata_yaml(src)
    except (OSError, ValueError):
        return {}


def _profile(src: Path) -> str:
    try:
        with src.open("rb") as handle:
            return SeekingReader(handle).get_header().profile
    except Exception:  # noqa: BLE001 - a header we cannot read: the scan reports why
        return "ros2"
