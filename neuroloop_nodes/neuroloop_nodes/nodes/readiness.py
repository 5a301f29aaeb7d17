"""When the fNIRS replay may start: the graph's consumers are up and matched (nodes/fnirs_replay_node.py)."""

from __future__ import annotations

from rclpy.node import Node

__all__ = ["consumers_matched"]


def consumers_matched(node: Node, wait_for_nodes: str, windows_topic: str, demos_topic: str, feedback_topic: str,
                      n_demos: int) -> bool:
    """Every node named in ``wait_for_nodes`` (comma-separated) is up, and the consumers subscribe.

    A node counts as up once it has created its subscriptions (our nodes do that last in their
    constructors, after the slow imports and model loading), so the stream does not compete with
    their start-up. A bare subscription count is not enough: the recorder subscribes to everything
    and would start the stream before the decoder is up.
    """
    names = [n.strip() for n in wait_for_nodes.split(",") if n.strip()]
    present = dict(node.get_node_names_and_namespaces())
    for n in names:
        if n not in present or not node.get_subscriber_names_and_types_by_node(n, present[n]):
            return False

    def subscribed(topic: str, who: str) -> bool:
        return any(i.node_name == who for i in node.get_subscriptions_info_by_topic(topic))

    if "decoder" in names and not subscribed(windows_topic, "decoder"):
        return False
    if "learner" in names and n_demos and not subscribed(demos_topic, "learner"):
        return False
    # The learner must also see the windows and the decoder's feedback from the first one: a feedback
    # published before the two matched waits in the decoder's history until they do (bench_loop
    # measured every window of a 3-s replay arriving 3.7-4.6 s late without this check).
    if "learner" in names and not (subscribed(windows_topic, "learner") and subscribed(feedback_topic, "learner")):
        return False
    if "decoder" in names and "learner" in names and not any(
            i.node_name == "decoder" for i in node.get_publishers_info_by_topic(feedback_topic)):
        return False
    return True
