"""rosbag2 ``metadata.yaml`` version 9: build, write atomically, read.

The layout is the one Jazzy's rosbag2 writes (and ``ros2 bag info/play``,
``rosbags`` and Foxglove read): ``rosbag2_bagfile_information`` with storage
``mcap``, one entry per topic with its offered QoS (a YAML list) and RIHS01
type hash, one file entry, ``ros_distro: jazzy``.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from neuroloop_nodes.recording.qos_profiles import QosSpec, load_profiles

VERSION = 9
METADATA_FILE = "metadata.yaml"
METADATA_MODE = 0o644  # as rosbag2 (and our .mcap writer) leave it


@dataclass
class TopicInfo:
    """One recorded topic: what rosbag2 calls topic metadata, plus its count."""

    name: str
    type: str  # pkg/msg/Type
    offered_qos_profiles: list[QosSpec] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": [q.to_dict() for q in self.offered_qos_profiles],
                "type_description_hash": self.type_description_hash,
            },
            "message_count": int(self.message_count),
        }


@dataclass
class BagInfo:
    """The content of metadata.yaml."""

    files: list[str]
    topics: list[TopicInfo]
    starting_time_ns: int = 0
    duration_ns: int = 0
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = "jazzy"
    version: int = VERSION

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    def topic(self, name: str) -> TopicInfo:
        for t in self.topics:
            if t.name == name:
                return t
        raise KeyError(f"no topic {name!r} in the bag (topics: {', '.join(t.name for t in self.topics)})")

    def to_dict(self) -> dict[str, Any]:
        info = {
            "version": self.version,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(self.duration_ns)},
            "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
            "message_count": self.message_count,
            "topics_with_message_count": [t.to_dict() for t in self.topics],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": list(self.files),
            "files": [
                {
                    "path": f,
                    "starting_time": {"nanoseconds_since_epoch": int(self.starting_time_ns)},
                    "duration": {"nanoseconds": int(self.duration_ns)},
                    "message_count": self.message_count,
                }
                for f in self.files
            ],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }
        return {"rosbag2_bagfile_information": info}

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=False)

    def serialized(self) -> str:
        """The inner mapping as YAML: what rosbag2 stores in the MCAP 'rosbag2' metadata record."""
        return yaml.safe_dump(self.to_dict()["rosbag2_bagfile_information"], sort_keys=False,
                              default_flow_style=False)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BagInfo:
        info = d.get("rosbag2_bagfile_information", d)
        topics = []
        for entry in info.get("topics_with_message_count") or []:
            m = entry["topic_metadata"]
            topics.append(TopicInfo(
                name=m["name"], type=m["type"],
                offered_qos_profiles=load_profiles(m.get("offered_qos_profiles")),
                type_description_hash=m.get("type_description_hash", ""),
                serialization_format=m.get("serialization_format", "cdr"),
                message_count=int(entry.get("message_count", 0)),
            ))
        return cls(
            files=list(info.get("relative_file_paths") or []),
            topics=topics,
            starting_time_ns=int((info.get("starting_time") or {}).get("nanoseconds_since_epoch", 0)),
            duration_ns=int((info.get("duration") or {}).get("nanoseconds", 0)),
            compression_format=info.get("compression_format") or "",
            compression_mode=info.get("compression_mode") or "",
            custom_data=dict(info.get("custom_data") or {}),
            ros_distro=info.get("ros_distro", ""),
            version=int(info.get("version", VERSION)),
        )


def write_metadata(bag_dir: Path | str, info: BagInfo, fsync: bool = False) -> Path:
    """Atomically (re)write <bag_dir>/metadata.yaml (mode 644): a reader never sees half a file."""
    bag_dir = Path(bag_dir)
    target = bag_dir / METADATA_FILE
    fd, tmp = tempfile.mkstemp(prefix=".metadata.", suffix=".yaml.tmp", dir=bag_dir)
    try:
        os.fchmod(fd, METADATA_MODE)  # mkstemp makes 0600; a bag is shared like the .mcap beside it
        with os.fdopen(fd, "w") as fh:
            fh.write(info.to_yaml())
            if fsync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def read_metadata(bag_dir: Path | str) -> BagInfo:
    path = Path(bag_dir) / METADATA_FILE
    return BagInfo.from_dict(yaml.safe_load(path.read_text()))
