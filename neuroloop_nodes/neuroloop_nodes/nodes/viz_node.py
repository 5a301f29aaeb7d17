"""Viz node: the loop live in Foxglove, over the foxglove-sdk WebSocket server (127.0.0.1 only by default).

Connect Foxglove to ``ws://127.0.0.1:8765`` and open ``foxglove/neuroloop_layout.json``.
Channels served:

- the loop's topics as they are (``/fnirs/windows``, ``/neural_feedback``,
  ``/episodes``, ``/demonstrations``, ``/learner_status``, ``/joint_states``):
  the CDR bytes with their ros2msg definitions, decoded by Foxglove itself;
  ``/policy_weights`` (large) only with ``forward_weights: true``;
- ``/viz/fnirs`` (JSON): per window, each channel's last sample, so a Plot
  panel draws the fNIRS channels as series (``/viz/fnirs.L_O_DSI``, ...);
- ``/viz/decoding`` (JSON): per decoded window, the decoded class and
  confidence against the true label (``agree`` 1/0), by window source;
- ``/viz/learner`` (JSON): env steps, last evaluation success, feedback
  applied, from ``/learner_status``;
- ``/viz/scene`` (foxglove.SceneUpdate): the robot in 3D. The arm's links
  follow ``/joint_states`` live (a MuJoCo model of the same env is posed with
  the received joint positions, each geom drawn as the box bounding it, in
  frame ``world``); the object and the goal follow the sim's ``/scene_poses``
  live (bags recorded before that topic existed: the last online episode's
  final step).

All message times are the messages' header stamps (the loop clock). The server
binds ``host`` (127.0.0.1); any other address is refused (exit code 2) unless
``allow_remote: true``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_range
from neuroloop_nodes.loopback import is_loopback
from neuroloop_nodes.nodes.common import declare_config, message_class, run_node
from neuroloop_nodes.nodes.qos import (LATCHED, TOPIC_DEMONSTRATIONS, TOPIC_EPISODES, TOPIC_FEEDBACK, TOPIC_JOINTS,
                                       TOPIC_SCENE_POSES, TOPIC_STATUS, TOPIC_WEIGHTS, TOPIC_WINDOWS, VISUALISATION)
from neuroloop_nodes.recording.msgdefs import MessageDefinitions
from neuroloop_nodes.sim.scene import Scene
from neuroloop_nodes.defaults import ENV_ID

TOPICS = {  # topic -> type; the loop's topics the viz node serves
    "/" + TOPIC_WINDOWS: "neuroloop_msgs/msg/FnirsWindow",
    "/" + TOPIC_FEEDBACK: "neuroloop_msgs/msg/NeuralFeedback",
    "/" + TOPIC_EPISODES: "neuroloop_msgs/msg/Episode",
    "/" + TOPIC_DEMONSTRATIONS: "neuroloop_msgs/msg/Episode",
    "/" + TOPIC_STATUS: "neuroloop_msgs/msg/LearnerStatus",
    "/" + TOPIC_JOINTS: "sensor_msgs/msg/JointState",
    "/" + TOPIC_SCENE_POSES: "geometry_msgs/msg/PoseArray",
}
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
QOS = {"/" + TOPIC_STATUS: LATCHED, "/" + TOPIC_JOINTS: VISUALISATION, "/" + TOPIC_SCENE_POSES: VISUALISATION,
       "/" + TOPIC_WEIGHTS: LATCHED}


@dataclass
class VizNodeConfig(ConfigSection):
    host: str = "127.0.0.1"  # address the WebSocket server binds; loopback only unless allow_remote
    port: int = 8765  # TCP port (0 = any free port, logged at start)
    allow_remote: bool = False  # permit a non-loopback host (exposes the loop to the network)
    env_id: str = ENV_ID  # the robot model drawn in 3D (loop-wide)
    scene_period_s: float = 0.1  # at most one scene update per this many seconds
    forward_weights: bool = False  # also serve /policy_weights (about 0.5 MB per message)

    def validate(self) -> None:
        if not is_loopback(self.host) and not self.allow_remote:
            raise ConfigError(f"parameter 'host' is {self.host!r}, not a loopback address: the viz server binds "
                              f"127.0.0.1 unless allow_remote is true")
        check_range("port", self.port, 0, 65535)
        check_range("scene_period_s", self.scene_period_s, 0)


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


class VizNode(Node):
    def __init__(self) -> None:
        super().__init__("viz")
        self.config = c = declare_config(self, VizNodeConfig)
        # the Foxglove SDK only for the live view
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.scene = Scene(c.env_id)
        topics = dict(TOPICS)
        if c.forward_weights:
            topics["/" + TOPIC_WEIGHTS] = "neuroloop_msgs/msg/PolicyWeights"
        defs = MessageDefinitions()
        self.server = foxglove.start_server(name="neuroloop", host=c.host, port=c.port)
        if not is_loopback(c.host):  # allow_remote (validate refuses it otherwise): say what is exposed
            self.get_logger().warning(f"allow_remote: the Foxglove WebSocket server listens on {c.host}:{self.server.port}, "
                                      "beyond loopback: anyone who can reach that address sees the loop live "
                                      "(robot, fNIRS, decoding, learner)")
        self.raw_channels = {t: foxglove.Channel(t, message_encoding="cdr", schema=foxglove.Schema(
            name=typ, encoding="ros2msg", data=defs.definition(typ).text.encode())) for t, typ in topics.items()}
        self.fnirs_channel = foxglove.Channel("/viz/fnirs", schema={"type": "object", "title": "fNIRS window, last sample"})
        self.decoding_channel = foxglove.Channel("/viz/decoding", schema={"type": "object", "title": "decoded vs true"})
        self.learner_channel = foxglove.Channel("/viz/learner", schema={"type": "object", "title": "learner status"})
        self.scene_channel = SceneUpdateChannel("/viz/scene")
        self.classes = {t: message_class(typ) for t, typ in topics.items()}
        self.truth: dict[int, tuple[int, float]] = {}  # window_index -> (source, label), recent windows
        self.granularity_label = {0: "binary_label", 1: "ternary_label", 2: "continuous_label"}
        self.last_scene = 0.0
        self.live_poses = False  # /scene_poses seen: the object and goal come from it, not from episodes
        self.counts = dict.fromkeys(topics, 0)
        for topic in topics:
            self.create_subscription(self.classes[topic], topic, lambda data, t=topic: self.message_callback(t, data),
                                     QOS.get(topic, RELIABLE), raw=True)
        self.get_logger().info(f"ready: Foxglove WebSocket server on ws://{c.host}:{self.server.port} "
                               f"({len(self.raw_channels)} loop topics + /viz/fnirs, /viz/decoding, /viz/learner, /viz/scene)")

    def message_callback(self, topic: str, data: bytes) -> None:
        msg = deserialize_message(data, self.classes[topic])
        t = _stamp_ns(msg) if hasattr(msg, "header") else time.time_ns()
        t = t or time.time_ns()
        self.raw_channels[topic].log(data, log_time=t)
        self.counts[topic] += 1
        if topic == "/" + TOPIC_WINDOWS:
            self._window(msg, t)
        elif topic == "/" + TOPIC_FEEDBACK:
            self._feedback(msg, t)
        elif topic == "/" + TOPIC_STATUS:
            self.learner_channel.log({
                "env_steps": int(msg.env_steps) + int(msg.injected_steps), "online_env_steps": int(msg.env_steps),
                "last_eval_success": None if np.isnan(msg.last_eval_success) else float(msg.last_eval_success),
                "last_eval_env_steps": int(msg.last_eval_env_steps), "feedback_applied": int(msg.feedback_applied),
                "feedback_missing": int(msg.feedback_missing), "env_steps_per_second": float(msg.env_steps_per_second),
                "phase": int(msg.phase), "policy_version": int(msg.policy_version)}, log_time=t)
        elif topic == "/" + TOPIC_JOINTS:
            self.scene.set_joints(msg.name, msg.position)
            self._scene(t)
        elif topic == "/" + TOPIC_SCENE_POSES and msg.poses:
            self.live_poses = True
            *obj, goal = msg.poses  # [object, goal] ([goal] for envs without an object)
            if obj:
                p, q = obj[0].position, obj[0].orientation
                self.scene.set_object([p.x, p.y, p.z], quat=[q.w, q.x, q.y, q.z])
            self.scene.goal = np.array([goal.position.x, goal.position.y, goal.position.z])
        elif topic == "/" + TOPIC_EPISODES and msg.n_steps and not self.live_poses:
            obs = np.frombuffer(msg.observations, np.float32).reshape(int(msg.n_steps) + 1, int(msg.obs_dim))
            self.scene.set_object(obs[-1, 3:6], obs[-1, 11:14])  # Fetch obs: object position, rotation (euler)
            self.scene.goal = np.frombuffer(msg.desired_goal, np.float32).copy()
            self._scene(t, force=True)

    def _window(self, w, t: int) -> None:
        n_ch = len(w.channel_names)
        samples = np.frombuffer(w.samples, np.float32)
        if n_ch and samples.size == int(w.n_samples) * n_ch and samples.size:
            last = samples.reshape(int(w.n_samples), n_ch)[-1]
            rec = w.recording_stamp.sec + w.recording_stamp.nanosec * 1e-9
            self.fnirs_channel.log({"window_index": int(w.window_index), "source": int(w.source),
                                    "recording_time": rec, **{str(k): float(v) for k, v in zip(w.channel_names, last)}},
                                   log_time=t)
        if w.labels_known:
            self.truth[int(w.window_index)] = (int(w.source), w)
            if len(self.truth) > 5000:
                self.truth.pop(next(iter(self.truth)))

    def _feedback(self, fb, t: int) -> None:
        src, w = self.truth.pop(int(fb.window_index), (None, None))
        out = {"window_index": int(fb.window_index), "decoded_class": int(fb.predicted_class),
               "confidence": float(fb.confidence), "decode_latency_ms": float(fb.decode_latency_ms)}
        if not np.isnan(fb.error_estimate):
            out["error_estimate"] = float(fb.error_estimate)
        if w is not None:
            truth = getattr(w, self.granularity_label.get(int(fb.granularity), "binary_label"))
            out.update(source=src, true_label=float(truth),
                       agree=int(fb.predicted_class == int(truth)) if fb.predicted_class >= 0 else None)
        self.decoding_channel.log(out, log_time=t)

    def _scene(self, t: int, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self.last_scene >= self.config.scene_period_s:
            self.last_scene = now
            self.scene_channel.log(self.scene.update(t), log_time=t)

    def close(self) -> None:
        self.server.stop()
        self.scene.env.close()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(VizNode, args))


if __name__ == "__main__":
    main()
