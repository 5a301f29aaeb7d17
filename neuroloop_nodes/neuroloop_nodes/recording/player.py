"""Playback schedule of a bag, without ROS: which recorded message is due when.

A plain object the ``bag_player`` node drives from a timer (and tests drive
with a fake clock): at ``rate`` 1 messages come out at the recorded pace
(their receive times), at ``rate`` r at r times that speed, at ``rate`` 0 as
fast as the caller publishes. Topic filter and remaps apply here.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from neuroloop_nodes.recording.reader import BagMessage, BagReader
from neuroloop_nodes.recording.metadata import TopicInfo


@dataclass
class Outgoing:
    topic: str  # after remapping
    message: BagMessage


class Playback:
    """Yields due messages of a bag in recorded order.

    ``topics``: names to play (None = all). ``start(now)`` anchors the recorded
    first message to ``now`` (seconds, any monotonic clock); ``due(now)``
    returns the messages whose scheduled time has come (at most ``limit``).
    """

    def __init__(self, reader: BagReader, topics: Iterable[str] | None = None,
                 remaps: dict[str, str] | None = None, rate: float = 1.0) -> None:
        if rate < 0:
            raise ValueError(f"rate must be >= 0 (0 = as fast as possible), got {rate}")
        self.reader = reader
        all_topics = reader.topics
        wanted = list(all_topics) if topics is None else list(topics)
        missing = [t for t in wanted if t not in all_topics]
        if missing:
            raise ValueError(f"topic(s) {', '.join(missing)} not in the bag (it has {', '.join(all_topics) or 'none'})")
        self.topics: dict[str, TopicInfo] = {t: all_topics[t] for t in wanted}
        self.remaps = dict(remaps or {})
        self.rate = rate
        self.total = sum(t.message_count for t in self.topics.values())
        self.played = 0
        self._it: Iterator[BagMessage] = reader.messages(self.topics)
        self._next: BagMessage | None = next(self._it, None)
        self._t0_bag = self._next.log_time_ns if self._next else 0
        self._t0: float | None = None

    def out_topic(self, name: str) -> str:
        return self.remaps.get(name, name)

    @property
    def done(self) -> bool:
        return self._next is None

    def start(self, now: float) -> None:
        self._t0 = now

    def scheduled_time(self, m: BagMessage) -> float:
        assert self._t0 is not None, "call start() first"
        if self.rate == 0:
            return self._t0
        return self._t0 + (m.log_time_ns - self._t0_bag) / 1e9 / self.rate

    def next_time(self) -> float | None:
        return None if self._next is None else self.scheduled_time(self._next)

    def due(self, now: float, limit: int = 1000) -> list[Outgoing]:
        out: list[Outgoing] = []
        while self._next is not None and len(out) < limit and self.scheduled_time(self._next) <= now:
            out.append(Outgoing(self.out_topic(self._next.topic), self._next))
            self._next = next(self._it, None)
        self.played += len(out)
        return out
