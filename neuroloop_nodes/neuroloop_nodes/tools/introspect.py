"""`./nl topic list | echo TOPIC | hz TOPIC` and `./nl node list`: what `ros2 topic` / `ros2 node` do first.

There is no ``ros2`` command on PyPI; these join the graph for a moment as a
node named ``nl_introspect`` (loopback discovery only, like every NeuroLoop
process) and ask it. Discovery takes up to a few seconds (README), so the
lists wait until the graph has been stable for ``--settle-s`` seconds (3.2;
at most ``--spin-time``, 8). ``echo`` prints each message as YAML, with
long arrays shortened (``--full-arrays`` prints them whole); ``hz`` prints
the receive rate over a sliding window, as ``ros2 topic hz`` does.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from array import array
from neuroloop_nodes.loopback import use_loopback_dds

import numpy as np

__all__ = ["add_commands", "readable", "rate_stats"]

HIDDEN_TOPICS = ("/rosout", "/parameter_events")


def _node(name: str = "nl_introspect"):
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    use_loopback_dds()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy.create_node(name, start_parameter_services=False)


def _settle(node, snapshot, spin_time: float, settle: float):
    """Spin until snapshot() has not changed for `settle` s (at most spin_time s); returns the last value."""
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy

    t0 = time.monotonic()
    last, since = snapshot(), time.monotonic()
    while time.monotonic() - t0 < spin_time:
        rclpy.spin_once(node, timeout_sec=0.05)
        now = snapshot()
        if now != last:
            last, since = now, time.monotonic()
        elif last and time.monotonic() - since >= settle:
            break
    return last


def _close(node) -> None:
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()


def cmd_topic_list(ns: argparse.Namespace) -> int:
    node = _node()
    try:
        topics = _settle(node, lambda: sorted(node.get_topic_names_and_types()), ns.spin_time, ns.settle_s)
    finally:
        _close(node)
    for name, types in topics:
        if not ns.all and name in HIDDEN_TOPICS:
            continue
        print(f"{name} [{', '.join(types)}]" if ns.show_types else name)
    return 0


def cmd_node_list(ns: argparse.Namespace) -> int:
    node = _node()
    try:
        names = _settle(node, lambda: sorted(node.get_node_names_and_namespaces()), ns.spin_time, ns.settle_s)
    finally:
        _close(node)
    for name, namespace in names:
        if name == "nl_introspect":
            continue
        print(f"{namespace.rstrip('/')}/{name}")
    return 0


def _topic_type(node, topic: str, spin_time: float) -> str:
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy

    t0 = time.monotonic()
    while time.monotonic() - t0 < spin_time:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        rclpy.spin_once(node, timeout_sec=0.05)
    raise SystemExit(f"error: no publisher of {topic} found within {spin_time:.0f} s (./nl topic list shows the graph)")


def _qos_for(node, topic: str):
    """Reliable if every publisher offers it (else best effort); volatile: a live view, not the history."""
    # ROS only when this runs: the module imports without a ROS environment
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    pubs = node.get_publishers_info_by_topic(topic)
    reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _short(values: list, full: bool, limit: int = 8) -> str | list:
    if full or len(values) <= limit:
        return values
    shown = ", ".join(f"{v:.6g}" if isinstance(v, float) else repr(v) for v in values[:limit])
    return f"[{shown}, ...] ({len(values)} values)"


def readable(msg, full_arrays: bool = False, indent: int = 0) -> str:
    """A message as YAML-like text (nested messages indented, long arrays shortened)."""
    pad = "  " * indent
    lines = []
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, "get_fields_and_field_types"):
            lines.append(f"{pad}{name}:")
            lines.append(readable(v, full_arrays, indent + 1))
            continue
        if isinstance(v, (array, np.ndarray, list, tuple)):
            items = [x.item() if isinstance(x, np.generic) else x for x in v]
            if items and hasattr(items[0], "get_fields_and_field_types"):
                lines.append(f"{pad}{name}: ({len(items)} messages)")
                continue
            v = _short(items, full_arrays)
        elif isinstance(v, float):
            v = f"{v:.9g}" if math.isfinite(v) else str(v)
        elif isinstance(v, str):
            v = repr(v)
        lines.append(f"{pad}{name}: {v}")
    return "\n".join(lines)


def cmd_topic_echo(ns: argparse.Namespace) -> int:
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy

    # lazy: nodes.common loads rclpy; importing this module does not
    from neuroloop_nodes.nodes.common import message_class

    node = _node()
    count = 0
    limit = 1 if ns.once else ns.count
    try:
        type_name = _topic_type(node, ns.topic, ns.spin_time)
        cls = message_class(type_name)

        def show(msg) -> None:
            nonlocal count
            count += 1
            print(readable(msg, ns.full_arrays))
            print("---", flush=True)

        node.create_subscription(cls, ns.topic, show, _qos_for(node, ns.topic))
        t0 = time.monotonic()
        while (not limit or count < limit) and (not ns.duration or time.monotonic() - t0 < ns.duration):
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        _close(node)
    return 0 if count or not limit else 1


def rate_stats(times: list[float]) -> dict | None:
    """Rate over receive times (s): {rate, min, max, std, n}; None with fewer than two."""
    if len(times) < 2:
        return None
    d = np.diff(np.asarray(times, float))
    mean = float(d.mean())
    return {"rate": 1.0 / mean if mean > 0 else float("inf"), "min": float(d.min()), "max": float(d.max()),
            "std": float(d.std()), "n": len(d)}


def cmd_topic_hz(ns: argparse.Namespace) -> int:
    # ROS only when this runs: the module imports without a ROS environment
    import rclpy

    # lazy: nodes.common loads rclpy; importing this module does not
    from neuroloop_nodes.nodes.common import message_class

    node = _node()
    times: list[float] = []
    printed = 0
    try:
        cls = message_class(_topic_type(node, ns.topic, ns.spin_time))
        node.create_subscription(cls, ns.topic, lambda _raw: times.append(time.monotonic()), _qos_for(node, ns.topic),
                                 raw=True)
        t0 = next_print = time.monotonic() + 1.0
        while not ns.duration or time.monotonic() - t0 < ns.duration:
            rclpy.spin_once(node, timeout_sec=0.02)
            if time.monotonic() >= next_print:
                next_print += 1.0
                del times[:-ns.window - 1]
                st = rate_stats(times)
                if st is None:
                    print("no new messages", flush=True)
                    continue
                printed += 1
                print(f"average rate: {st['rate']:.3f}\n\tmin: {st['min']:.3f}s max: {st['max']:.3f}s "
                      f"std dev: {st['std']:.5f}s window: {st['n'] + 1}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        _close(node)
    return 0 if printed else 1


def add_commands(sub) -> None:
    def discovery(p) -> None:
        # matching takes 0.05 s, ~1.1 s or ~3.05 s here (README): wait out the slowest
        p.add_argument("--spin-time", type=float, default=8.0, help="seconds to wait for discovery at most")
        p.add_argument("--settle-s", type=float, default=3.2, help="the graph must be unchanged this long")

    t = sub.add_parser("topic", help="like `ros2 topic`: list, echo, hz on a running graph")
    ts = t.add_subparsers(dest="topic_command", required=True)
    tl = ts.add_parser("list", help="topics of the running graph")
    tl.add_argument("-t", "--show-types", action="store_true")
    tl.add_argument("-a", "--all", action="store_true", help="also /rosout and /parameter_events")
    discovery(tl)
    tl.set_defaults(func=cmd_topic_list)
    te = ts.add_parser("echo", help="print a topic's messages, decoded")
    te.add_argument("topic")
    te.add_argument("--once", action="store_true", help="print one message, then exit")
    te.add_argument("-n", "--count", type=int, default=0, help="exit after this many (0 = until Ctrl-C)")
    te.add_argument("--duration", type=float, default=0.0, help="exit after this many seconds (0 = no limit)")
    te.add_argument("--full-arrays", action="store_true", help="print long arrays whole")
    te.add_argument("--spin-time", type=float, default=10.0, help="seconds to wait for the topic to appear")
    te.set_defaults(func=cmd_topic_echo)
    th = ts.add_parser("hz", help="receive rate of a topic")
    th.add_argument("topic")
    th.add_argument("-w", "--window", type=int, default=10000, help="messages in the sliding window")
    th.add_argument("--duration", type=float, default=0.0, help="exit after this many seconds (0 = until Ctrl-C)")
    th.add_argument("--spin-time", type=float, default=10.0, help="seconds to wait for the topic to appear")
    th.set_defaults(func=cmd_topic_hz)
    n = sub.add_parser("node", help="like `ros2 node`: list the running nodes")
    nsub = n.add_subparsers(dest="node_command", required=True)
    nl_ = nsub.add_parser("list", help="nodes of the running graph")
    discovery(nl_)
    nl_.set_defaults(func=cmd_node_list)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use: ./nl topic ... / ./nl node ...")
