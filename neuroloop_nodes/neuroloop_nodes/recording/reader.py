"""Reading a bag by streaming, so that one whose writer died opens too (no summary or footer needed)."""

from __future__ import annotations

import io
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from neuroloop_nodes.recording.bag import MAGIC, PROFILE, BagError
from neuroloop_nodes.recording.metadata import METADATA_FILE, BagInfo, TopicInfo, read_metadata
from neuroloop_nodes.recording.qos_profiles import load_profiles

class BagMessage(NamedTuple):
    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


@dataclass
class ScanResult:
    """What a streaming pass over an MCAP file found."""

    topics: dict[str, TopicInfo] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)  # type -> definition text
    complete: bool = False  # footer and summary present
    good_bytes: int = 0  # end of the last intact record of the data section
    file_bytes: int = 0
    chunks: int = 0
    first_ns: int | None = None
    last_ns: int = 0
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    error: str = ""  # why reading stopped early ('' when the data section ended properly)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def lost_bytes(self) -> int:
        return 0 if self.complete else self.file_bytes - self.good_bytes


def _read_record(fh: io.BufferedReader) -> tuple[int, bytes] | None:
    head = fh.read(9)
    if len(head) < 9:
        return None
    opcode, length = struct.unpack("<BQ", head)
    if length > 1 << 34:
        raise BagError(f"implausible record length {length}")
    body = fh.read(length)
    if len(body) < length:
        return None
    return opcode, head + body


def _parse(raw: bytes):
    return next(StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=True).records)


def iter_records(path: Path, scan: ScanResult) -> Iterator[object]:
    """Yields the data-section records (chunks opened) of an MCAP file, tolerating a cut-off end."""
    scan.file_bytes = path.stat().st_size
    with path.open("rb") as fh:
        if fh.read(8) != MAGIC:
            raise BagError(f"{path} is not an MCAP file (bad magic)")
        scan.good_bytes = 8
        while True:
            try:
                rec = _read_record(fh)
            except BagError as exc:
                scan.error = str(exc)
                return
            if rec is None:
                scan.error = f"file ends inside a record at byte {scan.good_bytes} (writer did not finish)"
                return
            opcode, raw = rec
            try:
                record = _parse(raw)
            except (McapError, struct.error, ValueError, UnicodeDecodeError) as exc:
                scan.error = f"unreadable record (opcode {opcode:#x}) at byte {scan.good_bytes}: {exc}"
                return
            if isinstance(record, Chunk):
                try:
                    inner = list(breakup_chunk(record, validate_crc=True))
                except Exception as exc:  # noqa: BLE001 - zstd/lz4/CRC errors all mean: a damaged chunk
                    scan.error = f"damaged chunk at byte {scan.good_bytes}: {exc}"
                    return
                scan.chunks += 1
                scan.good_bytes += len(raw)
                yield from inner
                continue
            scan.good_bytes += len(raw)
            if isinstance(record, DataEnd):
                break
            yield record
        # Summary section and footer: present only when the writer finished.
        rest = fh.read()
        scan.complete = rest.endswith(MAGIC) and len(rest) >= 8 + 29


class BagReader:
    """Reads a bag directory (or one .mcap file) by streaming, so a cut-off bag opens too.

    ``info`` is metadata.yaml (None if absent); ``scan()`` does one pass and
    returns the topics with their real counts; ``messages()`` yields raw CDR
    messages in file order (the recording's receive order).
    """

    def __init__(self, path: Path | str) -> None:
        path = Path(path)
        if path.is_dir():
            self.path = path
            mcaps = sorted(path.glob("*.mcap"))
            if not mcaps:
                raise BagError(f"no .mcap file in bag directory {path}")
            self.mcap_path = mcaps[0]
            meta = path / METADATA_FILE
            self.info: BagInfo | None = read_metadata(path) if meta.is_file() else None
            if self.info and self.info.files and (path / self.info.files[0]).is_file():
                self.mcap_path = path / self.info.files[0]
        elif path.is_file():
            self.path, self.mcap_path, self.info = path.parent, path, None
        else:
            raise BagError(f"no bag at {path}")
        self._scan: ScanResult | None = None

    def _records(self, scan: ScanResult) -> Iterator[BagMessage | None]:
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema] = {}
        for record in iter_records(self.mcap_path, scan):
            if isinstance(record, Message):
                ch = channels.get(record.channel_id)
                if ch is None:
                    continue  # message before its channel: not a valid MCAP, skip
                t = scan.topics[ch.topic]
                t.message_count += 1
                scan.first_ns = record.log_time if scan.first_ns is None else min(scan.first_ns, record.log_time)
                scan.last_ns = max(scan.last_ns, record.log_time)
                yield BagMessage(ch.topic, t.type, bytes(record.data), record.log_time, record.publish_time,
                                 record.sequence)
            elif isinstance(record, Schema):
                schemas[record.id] = record
                scan.schemas[record.name] = record.data.decode()
            elif isinstance(record, Channel):
                channels[record.id] = record
                if record.topic not in scan.topics:
                    sch = schemas.get(record.schema_id)
                    scan.topics[record.topic] = TopicInfo(
                        name=record.topic, type=sch.name if sch else "",
                        offered_qos_profiles=load_profiles(record.metadata.get("offered_qos_profiles", "")),
                        type_description_hash=record.metadata.get("topic_type_hash", ""),
                        serialization_format=record.message_encoding)
            elif isinstance(record, Metadata):
                scan.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Header):
                if record.profile != PROFILE:
                    scan.error = f"profile is {record.profile!r}, not {PROFILE!r}"

    def scan(self) -> ScanResult:
        """One pass over the file: topics, real counts, completeness, where a cut-off file ends."""
        if self._scan is None:
            scan = ScanResult()
            for _ in self._records(scan):
                pass
            self._scan = scan
        return self._scan

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return self.scan().topics

    @property
    def complete(self) -> bool:
        return self.scan().complete

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        wanted = set(topics) if topics is not None else None
        scan = ScanResult()
        for m in self._records(scan):
            if m is not None and (wanted is None or m.topic in wanted):
                yield m
        if self._scan is None:
            self._scan = scan
