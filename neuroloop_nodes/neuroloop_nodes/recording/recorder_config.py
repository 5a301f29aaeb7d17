"""The recorder node's parameters, which topics it takes and the bag it writes, ROS-free
(nodes/recorder_node.py records)."""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_path, check_range, check_regex
from neuroloop_nodes.recording.bag import (COMPRESSION, COMPRESSIONS, FLUSH_INTERVAL_S, METADATA_INTERVAL_S, BagError,
                                           BagWriter)


@dataclass
class RecorderNodeConfig(ConfigSection):
    output_dir: str = "bags/run"  # bag directory; if it exists, a _YYYYmmdd_HHMMSS suffix is added
    overwrite: bool = False  # replace an existing output_dir instead
    topics: str = "all"  # "all" or comma-separated topic names
    regex: str = ""  # record topics matching this (then "all" selects nothing by itself)
    exclude: str = "^/(rosout|parameter_events)$"  # never record topics matching this
    discovery_period_s: float = 0.5  # seconds between looks for new topics and publishers
    depth: int = 1000  # subscription history depth (keep-last)
    chunk_size: int = 65536  # uncompressed bytes per MCAP chunk
    compression: str = COMPRESSION  # zstd | lz4 | none (per chunk)
    flush_interval_s: float = FLUSH_INTERVAL_S  # close a chunk at the latest after this: bounds a crash's loss
    metadata_interval_s: float = METADATA_INTERVAL_S  # metadata.yaml rewrites at most this often (and at every flush)
    fsync: bool = False  # fsync after each chunk (power-loss safety; kill -9 does not need it)
    progress_period_s: float = 5.0  # 0 = no progress log
    keep_empty: bool = False  # keep a bag that recorded no message (else it is removed on exit)
    disk_reserve_bytes: int = 16 * 1024 * 1024  # held back to close the bag cleanly if the disk fills (0 = none)

    def validate(self) -> None:
        check_path("output_dir", self.output_dir, "the bag directory to write")
        for name in ("regex", "exclude"):
            check_regex(name, getattr(self, name))
        check_choice("compression", self.compression, tuple(COMPRESSIONS))
        check_range("chunk_size", self.chunk_size, 1024)
        check_range("depth", self.depth, 1)
        for name in ("discovery_period_s", "flush_interval_s"):
            check_range(name, getattr(self, name), 0, lo_open=True)
        check_range("disk_reserve_bytes", self.disk_reserve_bytes, 0, hint="0 = none")
        for name in ("metadata_interval_s", "progress_period_s"):
            check_range(name, getattr(self, name), 0)


def output_path(output_dir: str, overwrite: bool) -> Path:
    path = Path(output_dir)
    if path.exists() and any(path.iterdir()) and not overwrite:
        path = path.with_name(f"{path.name}_{time.strftime('%Y%m%d_%H%M%S')}")
        n = 1
        base = path
        while path.exists():
            path, n = base.with_name(f"{base.name}_{n}"), n + 1
    return path


class TopicSelection:
    """Which topics the recorder takes: ``topics`` ("all" or names), ``regex``, never ``exclude``."""

    def __init__(self, c: RecorderNodeConfig) -> None:
        self.names = set() if c.topics.strip() == "all" else {
            t if t.startswith("/") else "/" + t for t in (s.strip() for s in c.topics.split(",")) if t}
        self.record_all = c.topics.strip() == "all" and not c.regex
        self.regex = re.compile(c.regex) if c.regex else None
        self.exclude = re.compile(c.exclude) if c.exclude else None

    def __call__(self, name: str) -> bool:
        if self.exclude is not None and self.exclude.search(name):
            return False
        return self.record_all or name in self.names or bool(self.regex and self.regex.search(name))


def open_writer(c: RecorderNodeConfig) -> BagWriter:
    """The bag the recorder writes, its settings in the metadata; a ConfigError names what failed."""
    try:
        out = output_path(c.output_dir, c.overwrite)
        # output_dir in custom_data: where the bag really is (a suffix may have been added)
        settings = {**c.to_dict(), "output_dir": str(out)}
        if str(out) != c.output_dir:
            settings["output_dir_requested"] = c.output_dir
        return BagWriter(out, chunk_size=c.chunk_size, compression=c.compression, flush_interval_s=c.flush_interval_s,
                         metadata_interval_s=c.metadata_interval_s, fsync=c.fsync, overwrite=c.overwrite,
                         disk_reserve_bytes=c.disk_reserve_bytes,
                         custom_data={"neuroloop_recorder": json.dumps(settings, sort_keys=True),
                                      "qos_history_depth": "of the graph's own topics: as their publishers declare "
                                      "them (nodes/qos.py); DDS discovery does not carry them"})
    except (BagError, OSError) as exc:
        raise ConfigError(f"cannot create the bag at '{c.output_dir}': {exc}") from None
