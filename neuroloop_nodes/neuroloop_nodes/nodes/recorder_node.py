"""Records the graph's topics to MCAP in rosbag2 layout.

Every ``discovery_period_s`` the node looks at the graph, and subscribes to
each selected topic that has a publisher, with rclpy raw subscriptions (the
CDR bytes are written untouched) and a QoS adapted to the publishers' offered
QoS, as rosbag2 does: reliable only if every publisher is reliable,
transient-local only if every publisher is. The bag (``recording.bag``) is
written crash-safely: a small chunk size, chunks closed after
``flush_interval_s`` at the latest, metadata.yaml rewritten atomically; after
a ``kill -9`` at most the last chunk is lost and ``./nl bag recover`` makes the
file complete. SIGINT/SIGTERM finish the file (summary, footer) and exit 0.
"""

from __future__ import annotations

import shutil
import sys
import time

from rclpy.node import Node

from neuroloop_nodes.nodes.common import declare_config, message_class, run_node, to_rclpy
from neuroloop_nodes.nodes.qos import DECLARED
from neuroloop_nodes.recording.bag import BagDiskFull, BagError
from neuroloop_nodes.recording.msgdefs import DefinitionNotFound
from neuroloop_nodes.recording.qos_profiles import QosSpec, adapt_subscription, with_declared_history
from neuroloop_nodes.recording.recorder_config import RecorderNodeConfig, TopicSelection, open_writer


EXIT_DISK_FULL = 4  # the disk filled: the bag is closed and complete up to then (as the CLI's write failures)
DRAIN_MAX = 256  # messages taken per callback beyond the one the executor hands over


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        self.config = declare_config(self, RecorderNodeConfig)
        c = self.config
        self.selected = TopicSelection(c)
        self.writer = open_writer(c)
        self.subs = {}
        self.skipped: set[str] = set()
        self.offered: dict[str, list[QosSpec]] = {}

        self.declared = {k: QosSpec.from_rclpy(v) for k, v in DECLARED.items()}
        self.write_error = ""
        self.started = time.monotonic()
        self.last_progress = (self.started, 0)
        self.discover_timer = self.create_timer(c.discovery_period_s, self.discover_callback)
        self.flush_timer = self.create_timer(max(0.02, c.flush_interval_s / 4), self.flush_callback)
        if c.progress_period_s > 0:
            self.progress_timer = self.create_timer(c.progress_period_s, self.progress_callback)
        self.get_logger().info(f"recording to {self.writer.path}")
        self.discover_callback()
        self.get_logger().info(f"ready: {c.to_dict()}")

    def discover_callback(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.skipped or not self.selected(name):
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue  # QoS unknown until a publisher appears
            offered = []
            declared = self.declared.get(name.lstrip("/"))
            for p in pubs:
                q = with_declared_history(QosSpec.from_rclpy(p.qos_profile), declared)
                if q not in offered:
                    offered.append(q)
            if name in self.subs:
                self.note_new_publishers(name, offered)
                continue
            self.subscribe(name, types, offered, str(pubs[0].topic_type_hash))

    def subscribe(self, name: str, types: list[str], offered: list[QosSpec], type_hash: str) -> None:
        if len(types) != 1:
            self.get_logger().warning(f"not recording {name}: it has several types {types}")
            self.skipped.add(name)
            return
        type_name = types[0]
        try:
            cls = message_class(type_name)
            self.writer.add_topic(name, type_name, offered, type_hash if type_hash.startswith("RIHS01_") else "")
        except (ImportError, AttributeError, ValueError, DefinitionNotFound) as exc:
            self.get_logger().warning(f"not recording {name} ({type_name}): {exc}")
            self.skipped.add(name)
            return
        qos = adapt_subscription(offered, self.config.depth)
        self.offered[name] = offered

        def callback(data: bytes, info: dict, topic: str = name) -> None:
            self.message_callback(topic, data, info)
            self.drain(topic)

        self.subs[name] = self.create_subscription(cls, name, callback, to_rclpy(qos), raw=True)
        self.get_logger().info(f"subscribed to {name} [{type_name}] {qos.reliability}/{qos.durability} "
                               f"({len(offered)} offered QoS)")

    def note_new_publishers(self, name: str, offered: list[QosSpec]) -> None:
        known = self.offered[name]
        for q in offered:
            if q not in known:
                known.append(q)
                self.writer.add_offered_qos(name, q)
                sub_reliable = all(k.reliability == "reliable" for k in known[:-1])
                if sub_reliable and q.reliability == "best_effort":
                    self.get_logger().warning(f"a best-effort publisher joined {name}; the reliable "
                                              "recording subscription does not match it")

    def message_callback(self, topic: str, data: bytes, info: dict) -> None:
        now = time.time_ns()
        log_time = info.get("received_timestamp") or now
        publish_time = info.get("source_timestamp") or log_time
        if self.writer.closed:  # stopped on a full disk; what still arrives is not recorded
            return
        try:
            self.writer.write(topic, data, log_time, publish_time, info.get("publication_sequence_number") or 0)
        except BagDiskFull as exc:
            self.disk_full(exc)
        except (OSError, BagError) as exc:
            if not self.write_error:
                self.write_error = str(exc)
                self.get_logger().error(f"cannot write to the bag: {exc}")

    def drain(self, topic: str) -> int:
        """Takes what else is queued on this subscription (up to DRAIN_MAX) in the same callback.

        The executor runs one callback per wait, and rebuilding the wait set
        costs more than recording a message: draining here lifts what one
        process records from ~5 k to well over 10 k msg/s before the DDS
        reader queue (keep-last ``depth``) overflows.
        """
        sub = self.subs.get(topic)
        take = getattr(getattr(sub, "handle", None), "take_message", None)
        if take is None:
            return 0
        for n in range(DRAIN_MAX):
            with sub.handle:
                taken = take(sub.msg_type, True)
            if taken is None:
                return n
            self.message_callback(topic, taken[0], taken[1])
        return DRAIN_MAX

    def flush_callback(self) -> None:
        if self.writer.closed:
            return
        try:
            self.writer.tick()
        except BagDiskFull as exc:
            self.disk_full(exc)

    def disk_full(self, exc: BagDiskFull) -> None:
        """Say why and stop: the bag is already closed, complete up to the last message that fitted."""
        self.get_logger().error(f"{exc}; stopping (exit code {EXIT_DISK_FULL})")
        raise SystemExit(EXIT_DISK_FULL)

    def progress_callback(self) -> None:
        now, n = time.monotonic(), self.writer.message_count
        t0, n0 = self.last_progress
        if n == n0 and n0 != 0:
            return  # nothing new: stay quiet
        self.last_progress = (now, n)
        rate = (n - n0) / max(now - t0, 1e-9)
        self.get_logger().info(
            f"recorded {n} messages on {len(self.subs)} topics ({rate:.0f} msg/s, "
            f"{self.writer.bytes_written / 1e6:.2f} MB, {self.writer.chunks_written} chunks, "
            f"{self.writer.committed_count} on disk)")

    def close(self) -> None:
        # What DDS delivered before the signal is still queued: record it too.
        for topic in self.subs:
            while not self.writer.closed and self.drain(topic) == DRAIN_MAX:
                pass
        if self.writer.closed:  # stopped on a full disk: closed already, kept whatever it holds
            return
        info = self.writer.close()
        if info.message_count == 0 and not self.config.keep_empty:
            shutil.rmtree(self.writer.path, ignore_errors=True)
            self.get_logger().info(f"no messages recorded: removed the empty bag {self.writer.path}")
            return
        counts = ", ".join(f"{t.name}: {t.message_count}" for t in info.topics) or "no topics"
        self.get_logger().info(f"bag finished: {self.writer.path} ({info.message_count} messages; {counts})")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(RecorderNode, args))


if __name__ == "__main__":
    main()
