"""Interface probe: exchanges one known sample of every neuroloop_msgs type.

Run two of them (role talker and role listener) to check that the built
interfaces serialise and travel over DDS between processes. The listener
compares each received message field by field with the same samples and
writes a JSON report; tests and `./nl doctor` use it.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.configbase import ConfigSection, check_choice, check_range
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import msg_to_dict
from neuroloop_nodes.nodes.probe_samples import equal, samples

QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
TOPICS = {
    "FnirsWindow": FnirsWindow, "NeuralFeedback": NeuralFeedback, "Episode": Episode,
    "PolicyWeights": PolicyWeights, "LearnerStatus": LearnerStatus,
}


@dataclass
class ProbeConfig(ConfigSection):
    role: str = "listener"  # talker | listener
    report: str = ""  # listener: where to write the JSON report
    timeout_s: float = 30.0  # give up after this long
    namespace_prefix: str = "/neuroloop_probe"  # topics of the probe live under this prefix

    def validate(self) -> None:
        check_choice("role", self.role, ("talker", "listener"))
        check_range("timeout_s", self.timeout_s, 0, lo_open=True)


class InterfaceProbe(Node):
    def __init__(self) -> None:
        super().__init__("interface_probe")
        self.config = declare_config(self, ProbeConfig)
        self.expected = {k: msg_to_dict(v) for k, v in samples().items()}
        p = self.config.namespace_prefix
        self.start = time.monotonic()
        if self.config.role == "talker":
            self.pubs = {k: self.create_publisher(cls, f"{p}/{k}", QOS) for k, cls in TOPICS.items()}
            self.ack = None
            self.create_subscription(String, f"{p}/ack", self.ack_callback, QOS)
            self.client = self.create_client(Evaluate, f"{p}/evaluate")
            self.published = False
            self.future = None
            self.timer = self.create_timer(0.05, self.talker_tick)
        else:
            self.received: dict[str, dict] = {}
            self.subs = [
                self.create_subscription(cls, f"{p}/{k}", lambda m, k=k: self.received_callback(k, m), QOS)
                for k, cls in TOPICS.items()
            ]
            self.ack_pub = self.create_publisher(String, f"{p}/ack", QOS)
            self.srv = self.create_service(Evaluate, f"{p}/evaluate", self.evaluate_callback)
            self.service_request = None
            self.timer = self.create_timer(0.05, self.listener_tick)

    # talker ---------------------------------------------------------------
    def talker_tick(self) -> None:
        self.check_timeout()
        if not self.published:
            if all(pub.get_subscription_count() > 0 for pub in self.pubs.values()):
                for k, msg in samples().items():
                    self.pubs[k].publish(msg)
                self.published = True
                self.get_logger().info("published one sample of every message type")
            return
        if self.future is None and self.client.service_is_ready():
            req = Evaluate.Request(n_episodes=25, policy_version=12, seed=1000)
            self.future = self.client.call_async(req)
        if self.future is not None and self.future.done() and self.ack is not None:
            res = self.future.result()
            ok = res.accepted and res.success_rate == 0.5 and self.ack == "all-received"
            self.get_logger().info(f"service response accepted={res.accepted} ack={self.ack}")
            raise SystemExit(0 if ok else 1)

    def ack_callback(self, msg: String) -> None:
        self.ack = msg.data

    # listener -------------------------------------------------------------
    def received_callback(self, kind: str, msg) -> None:
        self.received[kind] = msg_to_dict(msg)

    def evaluate_callback(self, request, response):
        self.service_request = msg_to_dict(request)
        response.accepted, response.message = True, "probe"
        response.policy_version, response.n_episodes = request.policy_version, request.n_episodes
        response.success_rate, response.mean_return = 0.5, -12.5
        return response

    def listener_tick(self) -> None:
        self.check_timeout()
        if len(self.received) == len(TOPICS) and self.service_request is not None:
            report = {
                "received": self.received,
                "matches": {k: equal(self.expected[k], self.received[k]) for k in TOPICS},
                "service_request": self.service_request,
            }
            if self.config.report:
                Path(self.config.report).write_text(json.dumps(report, allow_nan=True))
            self.ack_pub.publish(String(data="all-received"))
            # Stay until the talker has the ack (it leaves the graph), so nothing is lost.
            deadline = time.monotonic() + 5.0
            while self.count_subscribers(f"{self.config.namespace_prefix}/ack") > 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            raise SystemExit(0 if all(report["matches"].values()) else 1)

    def check_timeout(self) -> None:
        if time.monotonic() - self.start > self.config.timeout_s:
            self.get_logger().error(f"timed out after {self.config.timeout_s} s")
            raise SystemExit(3)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(InterfaceProbe, args))
