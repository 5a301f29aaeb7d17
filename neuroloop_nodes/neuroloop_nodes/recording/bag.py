"""Bags: MCAP files in rosbag2 layout, written crash-safely and read back.

A bag is a directory ``<name>/`` with ``metadata.yaml`` (rosbag2 v9) and
``<name>_0.mcap`` (profile ``ros2``; one ``ros2msg`` schema per type with the
full concatenated definition; channels with message encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``; messages are the
raw CDR bytes). ``ros2 bag play``, Foxglove, the ``mcap`` tools,
``mcap-ros2-support`` and ``rosbags`` read these bags.

A full disk: the writer holds back ``disk_reserve_bytes`` (a preallocated file beside the MCAP).
When a write fails for lack of space it frees that reserve, finishes the write, closes the bag
(summary, footer, metadata.yaml: readable by every reader) and raises :class:`BagDiskFull`, so a
recorder stops with a complete bag of everything up to that message instead of a cut-off file.

Crash safety: :class:`BagWriter` writes each MCAP chunk straight to the
operating system as soon as it is complete (no user-space buffering), closes
a chunk when it reaches ``chunk_size`` bytes or when ``flush_interval_s`` has
passed, and rewrites ``metadata.yaml`` atomically after chunks. A writer that
dies (``kill -9``) leaves a file whose complete chunks are all intact: it has
no summary or footer, so :class:`BagReader` reads it by streaming, and
:func:`recover` turns it into a complete file that every reader opens.

ROS-free: only ``mcap`` and ``yaml``.
"""

from __future__ import annotations

import errno
import io
import os
import shutil
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from neuroloop_nodes.recording.metadata import METADATA_FILE, BagInfo, TopicInfo, read_metadata, write_metadata
from neuroloop_nodes.recording.msgdefs import MessageDefinitions, full_name
from neuroloop_nodes.recording.qos import QosSpec, dump_profiles, load_profiles

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
LIBRARY = "neuroloop-recording/0.1 (mcap-python)"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says why and where."""


class BagDiskFull(BagError):
    """The disk filled up; the bag was closed (complete and readable) with what was written before."""

    def __init__(self, message: str, info=None) -> None:
        super().__init__(message)
        self.info = info


RESERVE_FILE = ".neuroloop_disk_reserve"


def mcap_name(bag_dir: Path) -> str:
    return f"{bag_dir.name}_0.mcap"


class _DirectFile:
    """An unbuffered file for mcap.Writer: each record batch goes to the OS at once.

    mcap.Writer writes a finished chunk (and its message indexes) in a few
    ``write`` calls; with no Python-side buffer they are in the page cache the
    moment the chunk is finished, so a killed process loses only the open chunk.
    """

    def __init__(self, path: Path, reserve_bytes: int = 0) -> None:
        self.path = path
        self.reserve = path.parent / RESERVE_FILE if reserve_bytes > 0 else None
        self.reserve_used = False  # the disk filled once: the reserve is gone
        if self.reserve is not None:
            # claim the space before the bag grows into it; a disk that cannot hold it fails here, at start
            with open(self.reserve, "wb") as fh:
                try:
                    os.posix_fallocate(fh.fileno(), 0, reserve_bytes)
                except OSError as exc:
                    self.reserve.unlink(missing_ok=True)
                    raise BagError(f"cannot reserve {reserve_bytes} bytes for closing the bag in {path.parent}: "
                                   f"{exc.strerror}") from exc
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def free_reserve(self) -> bool:
        """Give the reserved space back (once); True if there was any."""
        if self.reserve is None or self.reserve_used:
            return False
        self.reserve_used = True
        self.reserve.unlink(missing_ok=True)
        return True

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._fd, view)
            except OSError as exc:
                # out of space: spend the reserve on this write and on closing the bag (BagWriter checks
                # reserve_used after every call); without one left the error goes up
                if exc.errno in (errno.ENOSPC, errno.EDQUOT) and self.free_reserve():
                    continue
                raise
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
        if self.reserve is not None and not self.reserve_used:
            self.reserve.unlink(missing_ok=True)


@dataclass
class _Topic:
    info: TopicInfo
    channel_id: int
    count: int = 0  # written (some may still be in the open chunk)
    committed: int = 0  # in finished chunks, on disk
    bytes: int = 0


class BagWriter:
    """Writes one bag directory. Not thread-safe; call from one thread.

    ``chunk_size``: uncompressed bytes after which a chunk is closed.
    ``flush_interval_s``: a chunk holding messages older than this is closed on
    the next ``write`` or ``tick`` (bounds what a crash loses in time; 0 = only
    by size). ``metadata_interval_s``: minimum seconds between metadata.yaml
    rewrites (it is always rewritten on ``flush`` and ``close``).
    ``disk_reserve_bytes``: space held back for closing the bag when the disk fills (module
    docstring); 0 = none (a full disk then leaves a cut-off bag for :func:`recover`).
    """

    def __init__(self, path: Path | str, *, chunk_size: int = 64 * 1024, compression: str = "zstd",
                 flush_interval_s: float = 0.5, metadata_interval_s: float = 1.0, fsync: bool = False,
                 overwrite: bool = False, custom_data: dict[str, str] | None = None,
                 definitions: MessageDefinitions | None = None, disk_reserve_bytes: int = 0) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if chunk_size < 1024:
            raise BagError(f"chunk_size must be >= 1024 bytes, got {chunk_size}")
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            if not overwrite:
                raise BagError(f"bag directory {self.path} exists and is not empty (pass overwrite=True to replace it)")
            shutil.rmtree(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = mcap_name(self.path)
        self.mcap_path = self.path / self.file_name
        self.chunk_size = chunk_size
        self.compression = compression
        self.flush_interval_s = flush_interval_s
        self.metadata_interval_s = metadata_interval_s
        self.fsync = fsync
        self.custom_data = dict(custom_data or {})
        self.definitions = definitions or MessageDefinitions()
        if disk_reserve_bytes < 0:
            raise BagError(f"disk_reserve_bytes must be >= 0, got {disk_reserve_bytes}")
        self._file = _DirectFile(self.mcap_path, disk_reserve_bytes)
        self._mcap = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._first_ns: int | None = None
        self._last_ns = 0
        self._committed_first_ns: int | None = None
        self._committed_last_ns = 0
        self._pending = 0  # messages in the open chunk
        self._pending_since = 0.0
        self._last_metadata = 0.0
        self._metadata_dirty = False
        self.chunks_written = 0
        self.closed = False
        self.write_metadata(force=True)

    # topics ---------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, offered_qos_profiles: Iterable[QosSpec] = (),
                  type_hash: str = "", definition: str | None = None) -> TopicInfo:
        """Registers a topic (schema + channel); returns its TopicInfo. Idempotent per name."""
        if name in self._topics:
            return self._topics[name].info
        type_name = full_name(type_name)
        if type_name not in self._schemas:
            text = definition if definition is not None else self.definitions.definition(type_name).text
            self._schemas[type_name] = self._mcap.register_schema(type_name, SCHEMA_ENCODING, text.encode())
        qos = list(offered_qos_profiles)
        type_hash = type_hash or self.definitions.type_hash(type_name)
        metadata = {"offered_qos_profiles": dump_profiles(qos), "topic_type_hash": type_hash}
        cid = self._mcap.register_channel(name, MESSAGE_ENCODING, self._schemas[type_name], metadata)
        info = TopicInfo(name=name, type=type_name, offered_qos_profiles=qos, type_description_hash=type_hash)
        self._topics[name] = _Topic(info, cid)
        return info

    def add_offered_qos(self, name: str, profile: QosSpec) -> None:
        """A publisher that joined later: listed in metadata.yaml (the channel record is already written)."""
        info = self._topics[name].info
        if profile not in info.offered_qos_profiles:
            info.offered_qos_profiles.append(profile)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return {k: t.info for k, t in self._topics.items()}

    # messages -------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Adds one message (raw CDR bytes) to a registered topic."""
        if self.closed:
            raise BagError(f"the bag {self.path} is closed; nothing more can be written to it")
        t = self._topics.get(topic)
        if t is None:
            raise BagError(f"topic {topic!r} is not registered; call add_topic first")
        before = self._file.tell()
        if self._pending == 0:
            self._pending_since = time.monotonic()
        self._mcap.add_message(t.channel_id, int(log_time_ns), data,
                               int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                               sequence & 0xFFFFFFFF)
        t.count += 1
        t.bytes += len(data)
        self._pending += 1
        self._first_ns = log_time_ns if self._first_ns is None else min(self._first_ns, log_time_ns)
        self._last_ns = max(self._last_ns, log_time_ns)
        if self._file.tell() != before:  # mcap closed the chunk (size reached): all so far are on disk
            self._committed()
        else:
            self.tick()
        self._stop_if_full()

    def _stop_if_full(self) -> None:
        """After a write that needed the reserve: close the bag now, while the reserve's space lasts."""
        if self._file.reserve_used and not self.closed:
            info = self.close()
            raise BagDiskFull(f"the disk holding {self.path} is full: the bag was closed with the "
                              f"{self.committed_count} messages written before ({self.mcap_path.name} complete, "
                              "readable by every MCAP/rosbag2 reader); free space and record again", info)

    def tick(self) -> None:
        """Closes the open chunk if it is older than flush_interval_s; call periodically."""
        if self._pending and self.flush_interval_s > 0 and time.monotonic() - self._pending_since >= self.flush_interval_s:
            self.flush(metadata=False)
        self.write_metadata()
        self._stop_if_full()

    def flush(self, metadata: bool = True) -> None:
        """Closes the open chunk now and, by default, rewrites metadata.yaml."""
        if self._pending:
            self._mcap.flush()
            self._committed()
        if metadata:
            self.write_metadata(force=True)
        self._stop_if_full()

    def _committed(self) -> None:
        self.chunks_written += 1
        self._pending = 0
        for t in self._topics.values():
            t.committed = t.count
        self._committed_first_ns, self._committed_last_ns = self._first_ns, self._last_ns
        if self.fsync:
            self._file.fsync()
        self._metadata_dirty = True
        self.write_metadata()

    # metadata -------------------------------------------------------------
    def info(self, committed: bool = True) -> BagInfo:
        """metadata.yaml content: of what is on disk (committed) or of everything written."""
        first = self._committed_first_ns if committed else self._first_ns
        last = self._committed_last_ns if committed else self._last_ns
        topics = [TopicInfo(t.info.name, t.info.type, list(t.info.offered_qos_profiles), t.info.type_description_hash,
                            message_count=t.committed if committed else t.count) for t in self._topics.values()]
        return BagInfo(files=[self.file_name], topics=topics, starting_time_ns=first or 0,
                       duration_ns=(last - first) if first is not None else 0, custom_data=self.custom_data)

    def write_metadata(self, force: bool = False) -> None:
        """Rewrites metadata.yaml (atomically) if chunks were finished since, at most every metadata_interval_s."""
        now = time.monotonic()
        if force or (self._metadata_dirty and now - self._last_metadata >= self.metadata_interval_s):
            try:
                write_metadata(self.path, self.info(committed=True), fsync=self.fsync)
            except OSError as exc:  # the disk filled under metadata.yaml: its last version stays; spend the reserve
                if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not self._file.free_reserve():
                    raise
                write_metadata(self.path, self.info(committed=True), fsync=self.fsync)
            self._last_metadata = now
            self._metadata_dirty = False

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    @property
    def committed_count(self) -> int:
        return sum(t.committed for t in self._topics.values())

    def counts(self) -> dict[str, int]:
        return {k: t.count for k, t in self._topics.items()}

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    # end ------------------------------------------------------------------
    def close(self) -> BagInfo:
        """Finishes the MCAP (summary, indexes, footer) and writes the final metadata.yaml."""
        if self.closed:
            return self.info()
        self.closed = True
        if self._pending:
            self._mcap.flush()
            self._committed()
        info = self.info(committed=True)
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": info.serialized(), "ROS_DISTRO": info.ros_distro})
        self._mcap.finish()
        if self.fsync:
            self._file.fsync()
        self._file.close()
        write_metadata(self.path, info, fsync=self.fsync)
        return info

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# reading ------------------------------------------------------------------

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


def _iter_records(path: Path, scan: ScanResult) -> Iterator[object]:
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
        for record in _iter_records(self.mcap_path, scan):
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


# recovery -----------------------------------------------------------------

@dataclass
class RecoverReport:
    path: Path
    was_complete: bool
    messages: int
    chunks: int
    dropped_bytes: int
    topics: dict[str, int]
    reason: str
    backups: list[Path] = field(default_factory=list)  # copies made before anything was rewritten
    metadata_messages: int | None = None  # what metadata.yaml said before, None if there was none
    rewrote: list[Path] = field(default_factory=list)  # files replaced

    @property
    def lost_vs_metadata(self) -> int:
        """Messages metadata.yaml counted that the file no longer holds (0 if it counted fewer)."""
        return max(0, (self.metadata_messages or 0) - self.messages)

    def __str__(self) -> str:
        state = "was complete (nothing to recover)" if self.was_complete else f"was cut off: {self.reason}"
        text = (f"{self.path}: {state}; {self.messages} messages on {len(self.topics)} topics in "
                f"{self.chunks} chunks kept, {self.dropped_bytes} bytes of unfinished data dropped")
        if self.lost_vs_metadata:
            text += (f"; LOST: metadata.yaml counted {self.metadata_messages} messages, the file held only "
                     f"{self.messages} ({self.lost_vs_metadata} lost before recovery)")
        if self.rewrote:
            text += f"; rewrote {', '.join(q.name for q in self.rewrote)}"
        if self.backups:
            text += f"; backups: {', '.join(str(b) for b in self.backups)}"
        return text


def _backup(path: Path) -> Path:
    """Copy ``path`` to ``path.orig`` (``.orig.1``, ``.orig.2``, ... if taken); never overwrites a backup."""
    dst = path.with_name(path.name + ".orig")
    n = 0
    while dst.exists():
        n += 1
        dst = path.with_name(f"{path.name}.orig.{n}")
    shutil.copy2(path, dst)
    return dst


def _check_loss(old: BagInfo | None, scan: ScanResult, bag_dir: Path, src: Path, accept_loss: bool) -> None:
    """Refuse to record fewer messages than metadata.yaml counted, unless ``accept_loss``."""
    if old is None or accept_loss:
        return
    new = {k: t.message_count for k, t in scan.topics.items()}
    fewer = {k: (c, new.get(k, 0)) for k, c in _counts(old).items() if c > new.get(k, 0)}
    if not fewer:
        return
    detail = ", ".join(f"{k} {a} -> {b}" for k, (a, b) in sorted(fewer.items()))
    raise BagError(
        f"{bag_dir / METADATA_FILE} counts {old.message_count} messages but {src.name} "
        f"({scan.file_bytes} bytes{'; ' + scan.error if scan.error else ''}) holds only {scan.message_count} "
        f"({detail}): the file lost data after the metadata was written (a truncated copy?). Nothing was changed. "
        f"To write a bag of the {scan.message_count} messages that remain (backups of both files are kept), "
        f"run again with --accept-loss")


def recover(path: Path | str, *, force: bool = False, keep_original: bool = True, accept_loss: bool = False,
            chunk_size: int = 1024 * 1024, compression: str = "zstd") -> RecoverReport:
    """Makes a bag complete again after its writer died.

    Streams the MCAP, keeps every intact record (the last, unfinished chunk is
    dropped), writes a new MCAP with summary, indexes, statistics, the rosbag2
    metadata record and footer, replaces the old file and rewrites
    metadata.yaml from what the file really holds (QoS and hashes from the
    channel records, counts recounted). Before replacing either file it
    copies it to ``*.orig`` (``*.orig.1``, ... if that exists;
    ``keep_original=False`` skips the copies). A complete bag is left as it
    is unless ``force``; its metadata.yaml is rewritten if missing or wrong.
    When the file holds fewer messages on some topic than metadata.yaml
    counts (the file was cut after the metadata was written), nothing is
    changed and ``BagError`` says so, unless ``accept_loss``; the report
    then states the loss.
    """
    reader = BagReader(path)
    bag_dir, src = reader.path, reader.mcap_path
    old_info = reader.info
    meta_file = bag_dir / METADATA_FILE
    scan = reader.scan()
    old_count = old_info.message_count if old_info is not None else None
    topics = {k: t.message_count for k, t in scan.topics.items()}
    if scan.complete and not force:
        info = _info_from_scan(scan, src.name, old_info)
        report = RecoverReport(src, True, scan.message_count, scan.chunks, 0, topics, "",
                               metadata_messages=old_count)
        if old_info is None or _counts(old_info) != _counts(info):
            _check_loss(old_info, scan, bag_dir, src, accept_loss)
            if old_info is not None and keep_original:
                report.backups.append(_backup(meta_file))
            write_metadata(bag_dir, info)
            report.rewrote.append(meta_file)
        return report
    _check_loss(old_info, scan, bag_dir, src, accept_loss)
    tmp = src.with_name(src.name + ".recovering")
    out = _DirectFile(tmp)
    writer = Writer(out, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
    writer.start(profile=PROFILE, library=LIBRARY)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    rescan = ScanResult()
    for record in _iter_records(src, rescan):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            ch = channels.get(record.channel_id)
            if ch is None:
                continue
            if ch.id not in channel_ids:
                sid = 0
                if ch.schema_id:
                    if ch.schema_id not in schema_ids:
                        s = schemas[ch.schema_id]
                        schema_ids[ch.schema_id] = writer.register_schema(s.name, s.encoding, s.data)
                    sid = schema_ids[ch.schema_id]
                channel_ids[ch.id] = writer.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
            writer.add_message(channel_ids[ch.id], record.log_time, record.data, record.publish_time, record.sequence)
    # Topics registered but never written to still belong in the bag.
    for ch in channels.values():
        if ch.id not in channel_ids:
            sid = 0
            if ch.schema_id in schemas:
                if ch.schema_id not in schema_ids:
                    s = schemas[ch.schema_id]
                    schema_ids[ch.schema_id] = writer.register_schema(s.name, s.encoding, s.data)
                sid = schema_ids[ch.schema_id]
            channel_ids[ch.id] = writer.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
    info = _info_from_scan(scan, src.name, old_info)
    writer.flush()
    writer.add_metadata("rosbag2", {"serialized_metadata": info.serialized(), "ROS_DISTRO": info.ros_distro})
    writer.finish()
    out.fsync()
    out.close()
    report = RecoverReport(src, scan.complete, scan.message_count, scan.chunks, scan.lost_bytes, topics, scan.error,
                           metadata_messages=old_count)
    if keep_original:
        report.backups.append(_backup(src))
        if meta_file.is_file():
            report.backups.append(_backup(meta_file))
    os.replace(tmp, src)
    write_metadata(bag_dir, info, fsync=True)
    report.rewrote += [src, meta_file]
    return report


def _counts(info: BagInfo) -> dict[str, int]:
    return {t.name: t.message_count for t in info.topics}


def _info_from_scan(scan: ScanResult, file_name: str, old: BagInfo | None) -> BagInfo:
    topics = list(scan.topics.values())
    if old is not None:  # keep QoS that joined later (metadata.yaml only) when the channel had none
        for t in topics:
            try:
                o = old.topic(t.name)
            except KeyError:
                continue
            if len(o.offered_qos_profiles) > len(t.offered_qos_profiles):
                t.offered_qos_profiles = list(o.offered_qos_profiles)
    first = scan.first_ns
    return BagInfo(files=[file_name], topics=topics, starting_time_ns=first or 0,
                   duration_ns=(scan.last_ns - first) if first is not None else 0,
                   custom_data=dict(old.custom_data) if old else {})
