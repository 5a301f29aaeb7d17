"""Helper processes for the recording tests (run as scripts with the ROS environment).

  publish  --prefix /rec --count N [--rate HZ]   N messages of every neuroloop_msgs type + a
                                                  best-effort String; count 0 = until killed
  listen   --topics /a,/b --expect N --out F      raw subscription; writes the bytes received as JSON
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_nodes.nodes.probe_samples import samples

# Fixed here (not the project's qos.py, which may change): one profile of each kind.
TRAINING_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
VISUALISATION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)

TYPES = {"FnirsWindow": FnirsWindow, "NeuralFeedback": NeuralFeedback, "Episode": Episode,
         "PolicyWeights": PolicyWeights, "LearnerStatus": LearnerStatus, "chatter": String}
QOS = {"FnirsWindow": TRAINING_DATA, "NeuralFeedback": TRAINING_DATA, "Episode": TRAINING_DATA,
       "PolicyWeights": LATCHED, "LearnerStatus": LATCHED, "chatter": VISUALISATION}


def numbered(kind: str, i: int):
    """Sample i of a type: the interface probe's sample with a running index in a known field."""
    if kind == "chatter":
        return String(data=f"chatter {i}")
    m = samples()[kind]
    if kind == "FnirsWindow":
        m.window_index = i
    elif kind == "NeuralFeedback":
        m.window_index = i
    elif kind == "Episode":
        m.episode_id = i
    elif kind == "PolicyWeights":
        m.version = i
    elif kind == "LearnerStatus":
        m.updates = i
    return m


def publish(ns: argparse.Namespace) -> int:
    node = Node("rec_test_publisher")
    pubs = {k: node.create_publisher(TYPES[k], f"{ns.prefix}/{k}", QOS[k]) for k in TYPES}
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    msgs = {k: [numbered(k, i) for i in range(ns.count)] for k in TYPES} if ns.count else None
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no subscriber within 30 s", flush=True)
            return 3
        ex.spin_once(timeout_sec=0.05)
    print("matched", flush=True)
    period = 1.0 / ns.rate if ns.rate > 0 else 0.0
    i = 0
    t0 = time.monotonic()
    while ns.count == 0 or i < ns.count:
        for k, p in pubs.items():
            p.publish(msgs[k][i] if msgs else numbered(k, i))
        i += 1
        if ns.count == 0:
            print(f"sent {i}", flush=True)
        if period:
            delay = t0 + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period:  # stalled (a loaded machine): keep the pace from here, do not burst to catch up
                t0 = time.monotonic() - i * period
    for k, p in pubs.items():
        if QOS[k].reliability == ReliabilityPolicy.RELIABLE:
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    print(f"published {i} of each", flush=True)
    node.destroy_node()
    return 0


def listen(ns: argparse.Namespace) -> int:
    node = Node("rec_test_listener")
    got: dict[str, list[str]] = {}
    topics = [t for t in ns.topics.split(",") if t]
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if ns.latched else DurabilityPolicy.VOLATILE)
    types = dict(t.split("=", 1) for t in ns.types.split(","))
    import importlib
    subs = []
    for t in topics:
        pkg, kind, name = types[t].split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
        subs.append(node.create_subscription(cls, t, lambda data, t=t: got.setdefault(t, []).append(data.hex()),
                                             qos, raw=True))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("listening", flush=True)
    deadline = time.monotonic() + ns.timeout
    while sum(len(v) for v in got.values()) < ns.expect and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    with open(ns.out, "w") as fh:
        json.dump(got, fh)
    n = sum(len(v) for v in got.values())
    print(f"received {n}", flush=True)
    node.destroy_node()
    return 0 if n >= ns.expect else 1


def main() -> int:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("publish")
    p.add_argument("--prefix", default="/rec")
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--rate", type=float, default=0.0)
    p.set_defaults(func=publish)
    s = sub.add_parser("listen")
    s.add_argument("--topics", required=True)
    s.add_argument("--types", required=True, help="topic=pkg/msg/Type,...")
    s.add_argument("--expect", type=int, required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--latched", action="store_true")
    s.add_argument("--timeout", type=float, default=30.0)
    s.set_defaults(func=listen)
    ns = ap.parse_args()
    rclpy.init()
    try:
        return ns.func(ns)
    except KeyboardInterrupt:
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
