"""The bag player's parameters, ROS-free (nodes/bag_player_node.py plays; ``./nl bag play``'s options are
these fields)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_path, check_range

__all__ = ["BagPlayerConfig", "parse_remaps"]


def parse_remaps(spec: str | Iterable[str]) -> dict[str, str]:
    """'/a:=/b,/c:=/d' (or a list of 'from:=to') -> {'/a': '/b', '/c': '/d'}."""
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    out = {}
    for item in items:
        if ":=" not in item:
            raise ValueError(f"remap {item!r} must look like /from:=/to")
        src, dst = (x.strip() for x in item.split(":=", 1))
        if not src or not dst:
            raise ValueError(f"remap {item!r} must look like /from:=/to")
        out[src if src.startswith("/") else "/" + src] = dst if dst.startswith("/") else "/" + dst
    return out


@dataclass
class BagPlayerConfig(ConfigSection):
    """What is played, how fast, and to whom."""

    bag: str = ""  # bag directory (or its .mcap file)
    rate: float = 1.0  # 1 = recorded pace, r = r times faster, 0 = as fast as possible
    topics: str = "all"  # "all" or comma-separated recorded topic names
    remap: str = ""  # "/from:=/to,/a:=/b"
    depth: int = 1000  # keep-last depth where the recording did not know the publishers' history
    wait_for_subscribers: int = 0  # start when every publisher has this many matched subscriptions
    wait_timeout_s: float = 10.0  # ... or after this long anyway
    exit_when_done: bool = True  # exit once every message was played

    def validate(self) -> None:
        check_path("bag", self.bag, "a bag directory")
        check_range("rate", self.rate, 0, hint="0 = as fast as possible")
        check_range("depth", self.depth, 1)
        check_range("wait_for_subscribers", self.wait_for_subscribers, 0)
        check_range("wait_timeout_s", self.wait_timeout_s, 0)
        try:
            parse_remaps(self.remap)
        except ValueError as exc:
            raise ConfigError(f"parameter 'remap': {exc}") from None
