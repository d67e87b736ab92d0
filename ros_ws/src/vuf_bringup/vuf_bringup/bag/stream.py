"""Reading an MCAP file front to back with mcap's StreamReader, stopping cleanly where it is cut.

A file left by a killed writer ends inside some record. The scan ends at the last complete
record: a short read anywhere is EndOfFile (the file is wrapped so that no partial read reaches
a record parser), a cut inside a record's fixed fields is a struct error, and a chunk counts
only when its whole record is present and its CRC (when the writer stored one) checks out.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Iterator, Union

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

DataRecord = Union[Schema, Channel, Message, Metadata, Attachment]


class _ExactReader:
    """A file whose short read means "the file ends here" (EndOfFile), never a partial record."""

    def __init__(self, stream: BinaryIO) -> None:
        self._stream = stream
        self.offset = 0

    def read(self, size: int = -1) -> bytes:
        data = self._stream.read(size)
        if size >= 0 and len(data) != size:
            raise EndOfFile()
        self.offset += len(data)
        return data


@dataclass
class ScanReport:
    """How far a scan got: `complete` means it reached the end of the data section."""

    path: str
    file_size: int = 0
    complete: bool = False
    bytes_used: int = 0  # end offset of the last complete record
    chunks: int = 0
    messages: int = 0
    stop_reason: str = ""


def scan_records(path: Union[str, Path], report: ScanReport) -> Iterator[DataRecord]:
    """Schema, Channel, Message, Metadata and Attachment records of the data section, in file
    order, from complete records only; `report` says where and why the scan stopped."""
    path = Path(path)
    report.file_size = path.stat().st_size
    with path.open("rb") as handle:
        exact = _ExactReader(handle)
        reader = StreamReader(exact, emit_chunks=True, validate_crcs=False)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                report.complete = True
                return
            except (EndOfFile, struct.error) as err:
                report.stop_reason = f"file ends inside a record at byte {exact.offset}: {type(err).__name__}"
                return
            except (McapError, ValueError, UnicodeDecodeError) as err:
                report.stop_reason = f"unreadable record after byte {report.bytes_used}: {err}"
                return
            if isinstance(record, (DataEnd, Footer)):
                # The summary section repeats schemas and channels; the data section is done.
                report.bytes_used = exact.offset
                report.complete = True
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as err:  # noqa: BLE001 - any decoder's error means a corrupt chunk
                    report.stop_reason = f"chunk at byte {report.bytes_used} is corrupt: {err}"
                    return
                report.chunks += 1
                report.bytes_used = exact.offset
                for item in inner:
                    if isinstance(item, Message):
                        report.messages += 1
                    yield item
                continue
            report.bytes_used = exact.offset
            if isinstance(record, Message):
                report.messages += 1
            if isinstance(record, (Schema, Channel, Message, Metadata, Attachment)):
                yield record
