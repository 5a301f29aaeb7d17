"""Interface probe: exchanges one known sample of every neuroloop_msgs type.

Run two of them (role talker and role listener) to check that the built
interfaces serialise and travel over DDS between processes. The listener
compares each received message field by field with the same samples and
writes a JSON report; tests and `./nl doctor` use it.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.convert import episode_to_msg, f32, msg_to_dict
from neuroloop_nodes.types import Episode as CoreEpisode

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
        if self.role not in ("talker", "listener"):
            raise ConfigError(f"parameter 'role' must be 'talker' or 'listener', got {self.role!r}")
        if self.timeout_s <= 0:
            raise ConfigError(f"parameter 'timeout_s' must be > 0, got {self.timeout_s}")


def samples() -> dict[str, object]:
    """One message of every type with distinctive, non-default field values."""
    rng = np.random.default_rng(7)
    w = FnirsWindow()
    w.header.stamp.sec, w.header.stamp.nanosec = 1726337742, 454374912
    w.recording_stamp.sec, w.recording_stamp.nanosec = 1726337742, 454374912
    w.header.frame_id = "fnirs"
    w.participant, w.interaction_task = "002", FnirsWindow.TASK_ACTIVE
    w.window_index, w.episode_id, w.step_index = 41, 3, 17
    w.channel_names = ["L_O_DSI", "L_D_DSI", "L_O_DSphi", "L_D_DSphi", "R_O_DSI", "R_D_DSI", "R_O_DSphi", "R_D_DSphi"]
    w.n_samples = 21
    w.samples = f32(rng.normal(size=(21, 8)))
    w.sample_times = f32(np.linspace(-4.0, 0.0, 21))
    w.features = f32(rng.normal(size=48))
    w.feature_spec_id = "stats6-w21-c8"
    w.labels_known, w.binary_label, w.ternary_label, w.continuous_label = True, 1, 2, 0.625
    w.synthetic = True

    fb = NeuralFeedback()
    fb.header.stamp = w.header.stamp
    fb.window_index, fb.participant, fb.episode_id, fb.step_index = 41, "002", 3, 17
    fb.granularity, fb.predicted_class, fb.confidence = NeuralFeedback.GRANULARITY_TERNARY, 2, 0.75
    fb.class_probabilities = f32([0.125, 0.125, 0.75])
    fb.error_estimate = float("nan")
    fb.decoder_id, fb.decode_latency_ms, fb.noise_applied = "mlp:abc123", 0.5, True

    t = 5
    ep = CoreEpisode(
        obs=rng.normal(size=(t + 1, 25)).astype(np.float32),
        achieved_goal=rng.normal(size=(t + 1, 3)).astype(np.float32),
        desired_goal=np.array([1.25, 0.75, 0.5], np.float32),
        actions=rng.uniform(-1, 1, size=(t, 4)).astype(np.float32),
        rewards=np.array([-1, -1, -1, 0, 0], np.float32),
        successes=np.array([0, 0, 0, 1, 1], bool),
        episode_id=9, source="demonstration", participant="007",
        step_times=np.arange(t) * 0.04 + 100.0,
    )
    em = episode_to_msg(ep, Episode, policy_version=12)

    pw = PolicyWeights()
    pw.version, pw.env_steps = 12, 123456789012
    pw.architecture = json.dumps({"hidden": [256, 256, 256], "activation": "relu"})
    pw.parameter_names = ["l0.weight", "l0.bias"]
    pw.parameter_sizes = [6, 2]
    pw.parameter_shapes = "[[2, 3], [2]]"
    pw.parameters = f32(np.arange(8) * 0.5)
    pw.obs_mean, pw.obs_std = f32(np.zeros(25)), f32(np.ones(25))
    pw.goal_mean, pw.goal_std = f32([1.0, 0.5, 0.25]), f32([2.0, 2.0, 2.0])
    pw.clip_range = 5.0

    st = LearnerStatus()
    st.phase, st.augmentation, st.granularity = LearnerStatus.PHASE_INJECTING, "q_augmentation", "continuous"
    st.interaction_task, st.finetune_threshold = "passive", 0.25
    st.env_steps, st.injected_steps, st.episodes, st.updates, st.policy_version = 5000, 1200, 100, 50, 12
    st.last_eval_success, st.last_eval_return, st.last_eval_env_steps = 0.5, -25.5, 4000
    st.feedback_applied, st.feedback_missing, st.messages_rejected = 1100, 100, 3
    st.env_steps_per_second = 950.0
    return {"FnirsWindow": w, "NeuralFeedback": fb, "Episode": em, "PolicyWeights": pw, "LearnerStatus": st}


def _equal(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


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
                "matches": {k: _equal(self.expected[k], self.received[k]) for k in TOPICS},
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
