"""The recorder node's parameters and where its bag goes, ROS-free (nodes/recorder_node.py records)."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.recording.bag import COMPRESSIONS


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
    compression: str = "zstd"  # zstd | lz4 | none (per chunk)
    flush_interval_s: float = 0.5  # close a chunk at the latest after this: bounds a crash's loss
    metadata_interval_s: float = 1.0  # metadata.yaml rewrites at most this often (and at every flush)
    fsync: bool = False  # fsync after each chunk (power-loss safety; kill -9 does not need it)
    progress_period_s: float = 5.0  # 0 = no progress log
    keep_empty: bool = False  # keep a bag that recorded no message (else it is removed on exit)
    disk_reserve_bytes: int = 16 * 1024 * 1024  # held back to close the bag cleanly if the disk fills (0 = none)

    def validate(self) -> None:
        if not self.output_dir:
            raise ConfigError("parameter 'output_dir' must not be empty")
        for name in ("regex", "exclude"):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ConfigError(f"parameter '{name}' is not a valid regular expression: {exc}") from None
        if self.compression not in COMPRESSIONS:
            raise ConfigError(f"parameter 'compression' must be one of {', '.join(COMPRESSIONS)}, got {self.compression!r}")
        if self.chunk_size < 1024:
            raise ConfigError(f"parameter 'chunk_size' must be >= 1024, got {self.chunk_size}")
        if self.depth < 1:
            raise ConfigError(f"parameter 'depth' must be >= 1, got {self.depth}")
        for name in ("discovery_period_s", "flush_interval_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"parameter '{name}' must be > 0, got {getattr(self, name)}")
        if self.disk_reserve_bytes < 0:
            raise ConfigError(f"parameter 'disk_reserve_bytes' must be >= 0, got {self.disk_reserve_bytes}")
        for name in ("metadata_interval_s", "progress_period_s"):
            if getattr(self, name) < 0:
                raise ConfigError(f"parameter '{name}' must be >= 0, got {getattr(self, name)}")


def output_path(output_dir: str, overwrite: bool) -> Path:
    path = Path(output_dir)
    if path.exists() and any(path.iterdir()) and not overwrite:
        path = path.with_name(f"{path.name}_{time.strftime('%Y%m%d_%H%M%S')}")
        n = 1
        base = path
        while path.exists():
            path, n = base.with_name(f"{base.name}_{n}"), n + 1
    return path
