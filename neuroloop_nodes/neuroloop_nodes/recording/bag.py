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
no summary or footer, so :class:`~neuroloop_nodes.recording.reader.BagReader` reads it by
streaming, and :func:`~neuroloop_nodes.recording.recover.recover` turns it into a complete file that
every reader opens.

ROS-free: only ``mcap`` and ``yaml``.
"""

from __future__ import annotations

import errno
import os
import shutil
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import CompressionType, Writer

from neuroloop_nodes.recording.metadata import BagInfo, TopicInfo, write_metadata
from neuroloop_nodes.recording.msgdefs import MessageDefinitions, full_name
from neuroloop_nodes.recording.qos_profiles import QosSpec, dump_profiles

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
LIBRARY = "neuroloop-recording/0.1 (mcap-python)"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
# the writer's defaults, which the recorder node's parameters read (recorder_config.py): written once
COMPRESSION = "zstd"
FLUSH_INTERVAL_S = 0.5  # a chunk is closed at the latest after this: bounds what a crash loses
METADATA_INTERVAL_S = 1.0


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


class DirectFile:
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

    def __init__(self, path: Path | str, *, chunk_size: int = 64 * 1024, compression: str = COMPRESSION,
                 flush_interval_s: float = FLUSH_INTERVAL_S, metadata_interval_s: float = METADATA_INTERVAL_S,
                 fsync: bool = False,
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
        self._file = DirectFile(self.mcap_path, disk_reserve_bytes)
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
