"""Learner node: the training loop (loop/message_loop.py over loop/session.py) behind topics.

Inputs: online Episodes from the sim, demonstration Episodes (each step names
the window whose feedback belongs to it), the FnirsWindows (to know which
feedback to wait for) and NeuralFeedback from the decoder. Outputs:
PolicyWeights after every update cycle, LearnerStatus, and the run's files
(eval.csv, checkpoint.pt, summary.md, learning_curve.png, feedback logs).

When to evaluate, inject, checkpoint and stop is the Session's; which
feedback belongs to which transition is the FeedbackMatcher's (both in
docs/design.md). This node declares the parameters, converts messages, asks
the sim's ``evaluate`` service and publishes.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.nodes.common import declare_config, drain, run_node
from neuroloop_nodes.nodes.convert import MessageError, actor_state_to_msg, msg_to_decoded, msg_to_episode
from neuroloop_nodes.nodes.learner_params import CORE_DOCS, EXCLUDED, LearnerNodeConfig
from neuroloop_nodes.nodes.qos import (LATCHED, SERVICE_EVALUATE, TOPIC_DEMONSTRATIONS, TOPIC_EPISODES,
                                       TOPIC_FEEDBACK, TOPIC_STATUS, TOPIC_WEIGHTS, TOPIC_WINDOWS, TRAINING_DATA)

PHASES = {"waiting": LearnerStatus.PHASE_WAITING, "injecting": LearnerStatus.PHASE_INJECTING,
          "online": LearnerStatus.PHASE_ONLINE, "done": LearnerStatus.PHASE_DONE}


class LearnerNode(Node):
    def __init__(self) -> None:
        super().__init__("learner")
        self.config = c = declare_config(self, LearnerNodeConfig, exclude=EXCLUDED, docs=CORE_DOCS)
        # lazy: loop.message_loop loads torch; importing this module does not
        from neuroloop_nodes.loop.message_loop import LiveLoop

        self.weights_pub = self.create_publisher(PolicyWeights, TOPIC_WEIGHTS, LATCHED)
        self.status_pub = self.create_publisher(LearnerStatus, TOPIC_STATUS, LATCHED)
        self.eval_client = self.create_client(Evaluate, SERVICE_EVALUATE)
        self.eval_future = None
        self.loop = LiveLoop(c, c.learner_config(), self.publish_weights, self.request_evaluation, self._log)
        self.create_subscription(Episode, TOPIC_EPISODES, self.episode_callback, TRAINING_DATA)
        self.create_subscription(Episode, TOPIC_DEMONSTRATIONS, self.demo_callback, TRAINING_DATA)
        self.windows_sub = self.create_subscription(FnirsWindow, TOPIC_WINDOWS, self.window_callback, TRAINING_DATA)
        self.feedback_sub = self.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self.feedback_callback, TRAINING_DATA)
        self.create_timer(0.02, self.tick_callback)
        self.create_timer(c.status_period_s, self.status_callback)
        self.loop.start()
        cfg = self.loop.cfg
        self.get_logger().info(
            f"ready: {cfg.augmentation.condition} / {c.granularity} / labels {cfg.augmentation.labels}, "
            f"finetune threshold {c.finetune_threshold}, {cfg.total_steps} env steps, run dir {c.run_dir}")

    def _log(self, level: str, text: str) -> None:
        if level == "warning":  # one call site per severity (rclpy ties a severity to its call site)
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    # -- inputs ---------------------------------------------------------------------------------------
    def episode_callback(self, msg: Episode) -> None:
        try:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.loop.on_online_episode(msg_to_episode(msg), stamp_ns=stamp or None)
        except MessageError as exc:
            self.loop.reject("online episode", str(exc))

    def demo_callback(self, msg: Episode) -> None:
        try:
            ep = msg_to_episode(msg)
        except MessageError as exc:
            return self.loop.reject(f"demonstration {msg.episode_id}", str(exc))
        self.loop.on_demonstration(ep, msg.window_indices, int(msg.sequence_length))

    def window_callback(self, first: FnirsWindow) -> None:
        label = f"{self.config.granularity}_label"
        for msg in [first] + drain(self.windows_sub):  # a burst in one callback, not one spin each
            tagged = msg.source in (FnirsWindow.SOURCE_PARTICIPANT, FnirsWindow.SOURCE_LIVE) and msg.episode_id >= 0
            online = int(msg.episode_id) if tagged else None
            truth = (int(msg.source), getattr(msg, label)) if msg.labels_known else None
            self.loop.on_window(int(msg.window_index), online, int(msg.step_index), truth)

    def feedback_callback(self, first: NeuralFeedback) -> None:
        for msg in [first] + drain(self.feedback_sub):
            try:
                self.loop.on_feedback(int(msg.window_index), msg_to_decoded(msg, self.loop.matcher.granularity))
            except MessageError as exc:
                self.loop.reject(f"feedback for window {msg.window_index}", str(exc))

    # -- the loop ----------------------------------------------------------------------------------------
    def tick_callback(self) -> None:
        if self.eval_future is not None and self.eval_future.done():
            res, self.eval_future = self.eval_future.result(), None
            if res is not None and res.accepted:
                self.loop.evaluation_answer(True, res.success_rate, res.mean_return, res.n_episodes)
            else:
                self.loop.evaluation_answer(False)
        if self.loop.tick():
            self.status_callback()
            raise SystemExit(0)

    def request_evaluation(self) -> bool:
        if not self.eval_client.service_is_ready():
            return False  # the sim is not up (yet); the next tick asks again
        self.publish_weights()
        cfg = self.loop.cfg
        self.eval_future = self.eval_client.call_async(Evaluate.Request(
            n_episodes=cfg.eval.n_episodes, policy_version=int(self.loop.learner.version), seed=cfg.eval.seed))
        return True

    def publish_weights(self) -> None:
        msg = actor_state_to_msg(self.loop.learner.actor_state(), PolicyWeights, stamp=self.get_clock().now().to_msg())
        self.weights_pub.publish(msg)

    def status_callback(self) -> None:
        fields = self.loop.status()
        st = LearnerStatus(**{**fields, "phase": PHASES[fields["phase"]]})
        st.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(st)

    def close(self) -> None:
        try:
            self.loop.close()
        except Exception as exc:  # noqa: BLE001
            print(f"[learner] could not save the checkpoint on shutdown: {exc}", file=sys.stderr)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(LearnerNode, args))


if __name__ == "__main__":
    main()
