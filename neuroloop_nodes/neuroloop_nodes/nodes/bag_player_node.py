"""Replays a recorded bag: the raw CDR bytes, republished with Publisher.publish(bytes).

At the recorded pace (``rate`` 1), scaled (``rate`` 2 = twice as fast) or as
fast as the subscribers take it (``rate`` 0: reliable topics are throttled
by waiting for acknowledgements, nothing is dropped). Each topic's publisher
gets the QoS the recording offered (reliable unless a recorded publisher was
best-effort, transient-local when all were), so late joiners of latched
topics still get them. Optional topic filter and remaps. Exits 0 when done
(``exit_when_done``), or on SIGINT/SIGTERM.
"""

from __future__ import annotations

import sys
import time

from rclpy.duration import Duration
from rclpy.node import Node

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.nodes.common import StopRequested, declare_config, message_class, run_node, to_rclpy
from neuroloop_nodes.recording.bag import BagError
from neuroloop_nodes.recording.reader import BagReader
from neuroloop_nodes.recording.player import Playback
from neuroloop_nodes.recording.player_config import BagPlayerConfig, parse_remaps
from neuroloop_nodes.recording.qos_profiles import adapt_offer


TICK_S = 0.002
BATCH = 200  # as-fast-as-possible: messages per tick; reliable publishers wait for acks after each


class BagPlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("bag_player")
        self.config = declare_config(self, BagPlayerConfig)
        c = self.config
        topics = None if c.topics.strip() == "all" else [
            t if t.startswith("/") else "/" + t for t in (s.strip() for s in c.topics.split(",")) if t]
        try:
            self.playback = Playback(BagReader(c.bag), topics, parse_remaps(c.remap), c.rate)
        except (BagError, OSError, ValueError) as exc:
            raise ConfigError(f"cannot play bag '{c.bag}': {exc}") from None
        self.pubs = {}
        self.reliable = set()
        for name, info in self.playback.topics.items():
            qos = adapt_offer(info.offered_qos_profiles, c.depth)
            try:
                cls = message_class(info.type)
            except (ImportError, AttributeError, ValueError) as exc:
                raise ConfigError(f"cannot play {name}: message type {info.type} is not importable ({exc}); "
                                  "build and source its package") from None
            out = self.playback.out_topic(name)
            self.pubs[out] = self.create_publisher(cls, out, to_rclpy(qos))
            if qos.reliability == "reliable":
                self.reliable.add(out)
        scan = self.playback.reader.scan()
        if not scan.complete:
            self.get_logger().warning(f"{c.bag} was not finished (writer crashed?); playing its "
                                      f"{scan.message_count} intact messages ({scan.error})")
        self.created = time.monotonic()
        self.started = False
        self.finished = False
        self.timer = self.create_timer(TICK_S, self.tick_callback)
        self.get_logger().info(f"ready: {len(self.pubs)} topics, {self.playback.total} messages, {c.to_dict()}")

    def subscribers_ready(self) -> bool:
        n = self.config.wait_for_subscribers
        return all(p.get_subscription_count() >= n for p in self.pubs.values())

    def tick_callback(self) -> None:
        now = time.monotonic()
        if not self.started:
            if not self.subscribers_ready() and now - self.created < self.config.wait_timeout_s:
                return
            if not self.subscribers_ready():
                self.get_logger().warning(f"starting without {self.config.wait_for_subscribers} "
                                          f"subscriber(s) on every topic after {self.config.wait_timeout_s} s")
            self.playback.start(now)
            self.started = True
        if self.finished:
            return
        fast = self.config.rate == 0
        batch = self.playback.due(now, limit=BATCH if fast else 10_000)
        for out in batch:
            self.pubs[out.topic].publish(out.message.data)
        if fast and batch:
            for name in {o.topic for o in batch} & self.reliable:
                self.pubs[name].wait_for_all_acked(Duration(seconds=2))
        if self.playback.done:
            self.finish()

    def finish(self) -> None:
        self.finished = True
        for name in self.reliable:
            self.pubs[name].wait_for_all_acked(Duration(seconds=5))
        self.get_logger().info(f"played {self.playback.played} messages in "
                               f"{time.monotonic() - self.created:.2f} s")
        if self.config.exit_when_done:
            StopRequested.event.set()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(BagPlayerNode, args))


if __name__ == "__main__":
    main()
