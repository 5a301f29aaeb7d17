"""Completing a bag whose writer died: every intact record kept, summary, indexes and footer written."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Message, Schema
from mcap.writer import Writer

from neuroloop_nodes.recording.bag import COMPRESSION, COMPRESSIONS, LIBRARY, PROFILE, BagError, DirectFile
from neuroloop_nodes.recording.metadata import METADATA_FILE, BagInfo, write_metadata
from neuroloop_nodes.recording.reader import BagReader, ScanResult, iter_records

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
            chunk_size: int = 1024 * 1024, compression: str = COMPRESSION) -> RecoverReport:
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
    out = DirectFile(tmp)
    writer = Writer(out, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
    writer.start(profile=PROFILE, library=LIBRARY)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    rescan = ScanResult()
    for record in iter_records(src, rescan):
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
