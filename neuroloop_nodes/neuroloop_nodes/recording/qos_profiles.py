"""QoS profiles as rosbag2 stores them (metadata.yaml v9 and MCAP channel metadata).

ROS-free: a profile is a plain dataclass of strings and integers, in the
spelling of rosbag2's version-9 metadata (``history: keep_last``,
``reliability: reliable``, durations as ``{sec, nsec}``). ``from_rclpy`` and
``QosSpec.to_rclpy_kwargs`` translate to and from rclpy objects by duck typing,
so this module never imports rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import yaml

INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE, stored by rosbag2 as {sec: 9223372036, nsec: 854775807}

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")
# rosbag2 versions <= 8 stored the policies as rmw enum integers.
_V8 = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"},
}


def _duration(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _ns(d: Any) -> int:
    if isinstance(d, dict):
        return int(d.get("sec", 0)) * 1_000_000_000 + int(d.get("nsec", 0))
    return int(d)


@dataclass(frozen=True)
class QosSpec:
    """One QoS profile, rosbag2 v9 spelling. Durations in nanoseconds (0 = default)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (("history", HISTORY), ("reliability", RELIABILITY),
                              ("durability", DURABILITY), ("liveliness", LIVELINESS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"QoS {name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")

    def to_dict(self) -> dict[str, Any]:
        """The rosbag2 v9 mapping (key order as rosbag2 writes it)."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> QosSpec:
        """Reads v9 (strings) and v8 (integers) spellings."""
        def policy(name: str, default: str) -> str:
            v = d.get(name, default)
            if isinstance(v, int) and not isinstance(v, bool):
                return _V8[name].get(v, "unknown")
            return str(v).lower()
        return cls(
            history=policy("history", "keep_last"),
            depth=int(d.get("depth", 0)),
            reliability=policy("reliability", "reliable"),
            durability=policy("durability", "volatile"),
            deadline_ns=_ns(d.get("deadline", 0)),
            lifespan_ns=_ns(d.get("lifespan", 0)),
            liveliness=policy("liveliness", "automatic"),
            liveliness_lease_duration_ns=_ns(d.get("liveliness_lease_duration", 0)),
            avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)),
        )

    @classmethod
    def from_rclpy(cls, profile: Any) -> QosSpec:
        """From an rclpy QoSProfile (e.g. TopicEndpointInfo.qos_profile), by duck typing."""
        def ns(dur: Any) -> int:
            v = getattr(dur, "nanoseconds", dur)
            return min(int(v), INFINITE_NS)
        return cls(
            history=profile.history.name.lower(),
            depth=int(profile.depth),
            reliability=profile.reliability.name.lower(),
            durability=profile.durability.name.lower(),
            deadline_ns=ns(profile.deadline),
            lifespan_ns=ns(profile.lifespan),
            liveliness=profile.liveliness.name.lower(),
            liveliness_lease_duration_ns=ns(profile.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
        )



def with_declared_history(offered: QosSpec, declared: QosSpec | None) -> QosSpec:
    """The offered profile with the history and depth its publisher declared, where discovery lost them.

    DDS discovery does not carry history or depth: rclpy reports every
    remote publisher as ``history: unknown, depth: 0`` (rosbag2 records just
    that). For the graph's own topics the publishing code's profile is known
    (``nodes/qos.py``); when it agrees with what was discovered (reliability
    and durability) its history and depth are taken. Otherwise, or when
    discovery did report a history, the offer is returned unchanged.
    """
    if declared is None or offered.history != "unknown":
        return offered
    if (offered.reliability, offered.durability) != (declared.reliability, declared.durability):
        return offered

    return replace(offered, history=declared.history, depth=int(declared.depth))


def dump_profiles(profiles: list[QosSpec]) -> str:
    """The YAML text rosbag2 puts in an MCAP channel's ``offered_qos_profiles`` metadata."""
    if not profiles:
        return ""
    return yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False, default_flow_style=False).rstrip("\n")


def load_profiles(data: Any) -> list[QosSpec]:
    """From a YAML list, the YAML text of one, or '' / None."""
    if isinstance(data, str):
        data = yaml.safe_load(data) if data.strip() else []
    return [QosSpec.from_dict(d) for d in (data or [])]


def adapt_subscription(offered: list[QosSpec], depth: int) -> QosSpec:
    """A subscription QoS that matches every offered profile, as rosbag2 adapts it.

    Reliable only when every publisher is reliable, transient-local only when
    every publisher is; history keep-last ``depth`` (DDS does not tell us the
    publishers' history).
    """
    reliable = bool(offered) and all(p.reliability == "reliable" for p in offered)
    latched = bool(offered) and all(p.durability == "transient_local" for p in offered)
    return QosSpec(history="keep_last", depth=depth,
                   reliability="reliable" if reliable else "best_effort",
                   durability="transient_local" if latched else "volatile")


def adapt_offer(recorded: list[QosSpec], depth: int) -> QosSpec:
    """A publisher QoS for replay from the recorded offers (rosbag2 play's rule).

    Reliable unless any recorded publisher was best-effort; transient-local when
    all were; the recorded depth when the history was known, else ``depth``.
    """
    if not recorded:
        return QosSpec(history="keep_last", depth=depth)
    best_effort = any(p.reliability == "best_effort" for p in recorded)
    latched = all(p.durability == "transient_local" for p in recorded)
    known = [p.depth for p in recorded if p.history == "keep_last" and p.depth > 0]
    return QosSpec(history="keep_last", depth=max(known) if known else depth,
                   reliability="best_effort" if best_effort else "reliable",
                   durability="transient_local" if latched else "volatile")
