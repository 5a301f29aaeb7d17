"""Learner node: the learner core (DDPG + HER + PER + neural augmentation) behind topics.

Inputs: online Episodes from the sim, demonstration Episodes (each step names
the window whose feedback belongs to it) and the FnirsWindows themselves
(to know which feedback to wait for), and NeuralFeedback from the decoder.
Outputs: PolicyWeights after every update cycle, LearnerStatus, evaluation
rows, checkpoints, and a summary with a learning-curve plot at the end.

Feedback matching (defined here, counted in LearnerStatus):
- a demonstration is injected with, per step, the feedback of the window its
  ``window_indices`` names; it waits for that feedback until every named
  window has been decoded, or ``feedback_timeout_s`` after the last of its
  windows was seen; steps whose window got no feedback carry none (class -1)
  and each such window counts in ``feedback_missing``;
- with ``online_feedback`` an online episode waits ``online_feedback_wait_s``
  for the simulated participant's windows; a step takes the feedback of the
  latest window at or before it (none before the first).
Finetune threshold 0.0 injects before any online learning; a higher one
injects once an evaluation reaches it.
"""

from __future__ import annotations

import csv
import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow, LearnerStatus, NeuralFeedback, PolicyWeights
from neuroloop_msgs.srv import Evaluate
from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.nodes.common import declare_config, drain, run_node
from neuroloop_nodes.nodes.convert import MessageError, actor_state_to_msg, msg_to_episode
from neuroloop_nodes.nodes.qos import (LATCHED, SERVICE_EVALUATE, TOPIC_DEMONSTRATIONS, TOPIC_EPISODES,
                                       TOPIC_FEEDBACK, TOPIC_STATUS, TOPIC_WEIGHTS, TOPIC_WINDOWS, TRAINING_DATA)
from neuroloop_nodes.types import Feedback, Granularity

GRANULARITY_CODE = {"binary": 0, "ternary": 1, "continuous": 2}


@dataclass
class LearnerNodeConfig(LearnerConfig):
    """LearnerConfig (the core's, with the paper's defaults) plus what the node itself needs.

    In the node, demonstrations arrive on the topic; ``demos.granularity``
    is the granularity of the feedback expected and ``demos.finetune_threshold``
    when to inject. ``demos.source/dataset_dir/task/noise_tau`` belong to
    the replay and decoder nodes and are ignored here.
    """

    run_dir: str = "runs/loop"  # checkpoints, eval rows, summary
    resume: bool = True  # continue from run_dir/checkpoint.pt if it exists
    status_period_s: float = 1.0
    checkpoint_period_s: float = 60.0
    demo_wait_s: float = 120.0  # threshold 0: start online without demonstrations after this long
    feedback_timeout_s: float = 5.0
    online_feedback: bool = False
    online_feedback_wait_s: float = 1.0
    evaluation: str = "service"  # service (the sim evaluates) | in_process (own env)
    log_feedback: bool = False  # write every applied feedback to run_dir/feedback_applied.csv

    def validate(self) -> None:
        super().validate()
        for name in ("status_period_s", "checkpoint_period_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"parameter '{name}' must be > 0, got {getattr(self, name)}")
        for name in ("demo_wait_s", "feedback_timeout_s", "online_feedback_wait_s"):
            if getattr(self, name) < 0:
                raise ConfigError(f"parameter '{name}' must be >= 0, got {getattr(self, name)}")
        if self.evaluation not in ("service", "in_process"):
            raise ConfigError(f"parameter 'evaluation' must be service or in_process, got {self.evaluation!r}")
        if not self.run_dir:
            raise ConfigError("parameter 'run_dir' must not be empty")

    def learner_config(self) -> LearnerConfig:
        d = self.to_dict()
        return LearnerConfig.from_dict({k: d[k] for k in LearnerConfig.__dataclass_fields__})


class LearnerNode(Node):
    def __init__(self) -> None:
        super().__init__("learner")
        self.config = c = declare_config(self, LearnerNodeConfig)
        from neuroloop_nodes.agent.learner import EnvSpec, Learner
        from neuroloop_nodes.sim.fetch import make_env

        self.cfg = c.learner_config()
        self.granularity = Granularity(self.cfg.demos.granularity)
        self.env = make_env(self.cfg.env_id, self.cfg.max_episode_steps)  # compute_reward for HER (+ in-process eval)
        self.spec = EnvSpec.from_env(self.env)
        self.run_dir = Path(c.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.ckpt = self.run_dir / "checkpoint.pt"
        self.counters = dict(feedback_applied=0, feedback_missing=0, messages_rejected=0, windows_seen=0,
                             feedback_received=0)
        self.rows: list[dict] = []
        self.injected = not self.cfg.augmentation.injects
        self.last_online_id = -1
        if c.resume and self.ckpt.exists():
            self.learner = Learner.load(self.ckpt, self.cfg, self.spec)
            extra = Learner.read_checkpoint(self.ckpt).get("extra", {})
            self.rows = list(extra.get("rows", []))
            self.injected = bool(extra.get("injected", self.injected))
            self.counters.update(extra.get("counters", {}))
            self.last_online_id = int(extra.get("last_online_id", -1))
            self.get_logger().info(f"resumed from {self.ckpt}: {self.learner.env_steps} env steps, "
                                   f"policy v{self.learner.version}")
        else:
            self.learner = Learner(self.cfg, self.spec)
        self.next_eval = (self.learner.env_steps // self.cfg.eval.every_steps + (1 if self.rows else 0)) \
            * self.cfg.eval.every_steps
        self.demos: dict[int, dict] = {}  # episode id -> {msg-derived episode, idx, arrival}
        self.demo_expected: int | None = None
        self.ready_demos: list = []
        self.feedback: dict[int, tuple[int, float, float]] = {}  # window index -> (class, conf, error)
        self.window_seen: dict[int, float] = {}  # recording windows: index -> wall time seen
        self.online_windows: dict[int, list[tuple[int, int]]] = {}  # online episode -> [(step, window)]
        self.held_online: list = []  # (arrival, episode)
        self.backlog: list = []  # (episode, feedback) waiting for a due evaluation
        self.truth: dict[int, tuple[int, float]] = {}  # window index -> (source, true label), for the summary
        self.phase = LearnerStatus.PHASE_WAITING if (not self.injected and self.cfg.demos.finetune_threshold == 0.0) \
            else LearnerStatus.PHASE_ONLINE
        self.online_started = False
        self.inject_thread: threading.Thread | None = None
        self.eval_future = None
        self.t_start = time.monotonic()
        self.last_ckpt = time.monotonic()
        self.steps_at_start = self.learner.env_steps
        self.feedback_log = None
        if c.log_feedback:
            new = not (self.run_dir / "feedback_applied.csv").exists()
            self._flog = (self.run_dir / "feedback_applied.csv").open("a", newline="")
            self.feedback_log = csv.writer(self._flog)
            if new:
                self.feedback_log.writerow(["source", "episode_id", "step", "window_index", "predicted_class",
                                            "confidence", "error_estimate"])
            self._rlog_file = (self.run_dir / "feedback_received.csv").open("a", newline="")
            self.receive_log = csv.writer(self._rlog_file)  # window index, receive time (ns, system clock)

        self.weights_pub = self.create_publisher(PolicyWeights, TOPIC_WEIGHTS, LATCHED)
        self.status_pub = self.create_publisher(LearnerStatus, TOPIC_STATUS, LATCHED)
        self.create_subscription(Episode, TOPIC_EPISODES, self.episode_callback, TRAINING_DATA)
        self.create_subscription(Episode, TOPIC_DEMONSTRATIONS, self.demo_callback, TRAINING_DATA)
        self.windows_sub = self.create_subscription(FnirsWindow, TOPIC_WINDOWS, self.window_callback, TRAINING_DATA)
        self.feedback_sub = self.create_subscription(NeuralFeedback, TOPIC_FEEDBACK, self.feedback_callback, TRAINING_DATA)
        self.eval_client = self.create_client(Evaluate, SERVICE_EVALUATE)
        self.create_timer(0.02, self.tick_callback)
        self.create_timer(c.status_period_s, self.status_callback)
        if self.phase == LearnerStatus.PHASE_ONLINE:
            self.start_online()
        self.get_logger().info(
            f"ready: {self.cfg.augmentation.condition} / {self.granularity.value} / labels {self.cfg.augmentation.labels}, "
            f"finetune threshold {self.cfg.demos.finetune_threshold}, {self.cfg.total_steps} env steps, run dir {self.run_dir}")

    # -- inputs ---------------------------------------------------------------------------------------
    def _reject(self, what: str, why: str) -> None:
        self.counters["messages_rejected"] += 1
        self.get_logger().warning(f"rejected {what}: {why} [{self.counters['messages_rejected']} rejected so far]")

    def episode_callback(self, msg: Episode) -> None:
        try:
            ep = msg_to_episode(msg)
        except MessageError as exc:
            return self._reject("online episode", str(exc))
        if ep.source != "online":
            return self._reject(f"episode {ep.episode_id}", f"field 'source' is {ep.source} on the online topic")
        if self.last_online_id - 1000 < ep.episode_id <= self.last_online_id:
            return  # already learned from (re-delivered by the transient-local history after a restart)
        self.last_online_id = ep.episode_id
        if self.config.online_feedback:
            self.held_online.append((time.monotonic(), ep))
        else:
            self._add_online(ep, None)

    def demo_callback(self, msg: Episode) -> None:
        try:
            ep = msg_to_episode(msg)
        except MessageError as exc:
            return self._reject("demonstration", str(exc))
        idx = np.asarray(msg.window_indices, dtype=np.int64)
        if idx.size != ep.n_steps:
            return self._reject(f"demonstration {ep.episode_id}",
                                f"field 'window_indices' has {idx.size} entries, expected n_steps = {ep.n_steps}")
        if self.injected:
            return
        self.demo_expected = int(msg.sequence_length) or None
        self.demos[ep.episode_id] = {"episode": ep, "idx": idx, "arrival": time.monotonic()}

    def window_callback(self, first: FnirsWindow) -> None:
        for msg in [first] + drain(self.windows_sub):  # a burst in one callback, not one spin each
            self._take_window(msg)

    def _take_window(self, msg: FnirsWindow) -> None:
        self.counters["windows_seen"] += 1
        if msg.labels_known:  # ground truth, kept only to report how good the decoded signal was
            g = self.granularity.value
            self.truth[int(msg.window_index)] = (int(msg.source), {"binary": msg.binary_label, "ternary": msg.ternary_label,
                                                                   "continuous": msg.continuous_label}[g])
        if msg.source == FnirsWindow.SOURCE_PARTICIPANT:
            self.online_windows.setdefault(int(msg.episode_id), []).append((int(msg.step_index), int(msg.window_index)))
        else:
            self.window_seen[int(msg.window_index)] = time.monotonic()

    def feedback_callback(self, first: NeuralFeedback) -> None:
        for msg in [first] + drain(self.feedback_sub):
            self._take_feedback(msg)

    def _take_feedback(self, msg: NeuralFeedback) -> None:
        g = GRANULARITY_CODE[self.granularity.value]
        if msg.granularity != g:
            return self._reject(f"feedback for window {msg.window_index}",
                                f"field 'granularity' is {msg.granularity}, this learner expects {g} ({self.granularity.value})")
        k = self.granularity.n_classes
        if k and not 0 <= msg.predicted_class < k:
            return self._reject(f"feedback for window {msg.window_index}",
                                f"field 'predicted_class' is {msg.predicted_class}, expected 0..{k - 1}")
        if not (math.isfinite(msg.confidence) and 0.0 <= msg.confidence <= 1.0):
            return self._reject(f"feedback for window {msg.window_index}",
                                f"field 'confidence' is {msg.confidence}, expected [0, 1]")
        if not k and not (math.isfinite(msg.error_estimate) and 0.0 <= msg.error_estimate <= 1.0):
            return self._reject(f"feedback for window {msg.window_index}",
                                f"field 'error_estimate' is {msg.error_estimate}, expected [0, 1]")
        self.counters["feedback_received"] += 1
        if self.feedback_log is not None:
            self.receive_log.writerow([int(msg.window_index), time.time_ns()])
        self.feedback[int(msg.window_index)] = (int(msg.predicted_class), float(msg.confidence), float(msg.error_estimate))

    # -- feedback -> per-step Feedback -------------------------------------------------------------------
    def _feedback_for(self, source: str, ep, window_of_step: np.ndarray) -> Feedback:
        T = ep.n_steps
        cls = np.full(T, -1, np.int64)
        conf = np.zeros(T, np.float32)
        err = np.full(T, np.nan, np.float32)
        for t, w in enumerate(window_of_step):
            if w >= 0 and w in self.feedback:
                c, p, e = self.feedback[w]
                cls[t], conf[t], err[t] = c, p, e
                if self.feedback_log is not None:
                    self.feedback_log.writerow([source, ep.episode_id, t, int(w), c, f"{p:.6g}", f"{e:.6g}"])
        has = (cls >= 0) | np.isfinite(err)
        self.counters["feedback_applied"] += int(has.sum())
        if self.granularity is Granularity.CONTINUOUS:
            return Feedback(self.granularity, np.full(T, -1, np.int64), conf, err)
        return Feedback(self.granularity, cls, conf, None)

    def _demo_ready(self, d: dict, now: float) -> bool:
        need = {int(w) for w in d["idx"] if w >= 0}
        if all(w in self.feedback for w in need):
            return True
        last = max([d["arrival"]] + [self.window_seen.get(w, 0.0) for w in need])
        return now - last > self.config.feedback_timeout_s

    def _finish_demo(self, eid: int) -> None:
        d = self.demos.pop(eid)
        need = {int(w) for w in d["idx"] if w >= 0}
        self.counters["feedback_missing"] += sum(1 for w in need if w not in self.feedback)
        self.ready_demos.append((d["episode"], self._feedback_for("demonstration", d["episode"], d["idx"])))

    def _online_ready(self, arrival: float, ep, now: float) -> bool:
        return now - arrival >= self.config.online_feedback_wait_s

    def _eval_due(self) -> bool:
        return self.online_started and self.learner.env_steps >= self.next_eval

    def _add_online(self, ep, feedback) -> None:
        """Learn from one online episode, unless an evaluation is due: then it waits in the
        backlog, so evaluations happen at exactly the step counts of the in-process trainer
        even when a burst of episodes arrives (e.g. the sim's history after a restart)."""
        if self._eval_due() or self.backlog:
            self.backlog.append((ep, feedback))
            return
        self.learner.add_episode(ep, feedback)
        if self.learner.maybe_update():
            self.publish_weights()

    # -- the loop ----------------------------------------------------------------------------------------
    def tick_callback(self) -> None:
        now = time.monotonic()
        for eid in [e for e, d in self.demos.items() if self._demo_ready(d, now)]:
            self._finish_demo(eid)
        if self.inject_thread is not None:
            if self.inject_thread.is_alive():
                return
            self.inject_thread = None
            self.start_online()
        if not self.injected:
            self._maybe_inject(now)
        while self.held_online and self._online_ready(*self.held_online[0], now):
            _, ep = self.held_online.pop(0)
            windows = sorted(self.online_windows.pop(ep.episode_id, []))
            wos = np.full(ep.n_steps, -1, np.int64)
            for step, w in windows:  # forward fill: a step takes the latest window at or before it
                if 0 <= step < ep.n_steps:
                    wos[step:] = w
            self.counters["feedback_missing"] += sum(1 for _, w in windows if w not in self.feedback)
            self._add_online(ep, self._feedback_for("online", ep, wos))
        if self._eval_due() and self.eval_future is None:
            self.request_evaluation()
        self._poll_evaluation()
        while self.backlog and not self._eval_due():
            ep, fb = self.backlog.pop(0)
            self.learner.add_episode(ep, fb)
            if self.learner.maybe_update():
                self.publish_weights()
        if now - self.last_ckpt > self.config.checkpoint_period_s:
            self.save_checkpoint()
        if self.learner.env_steps >= self.cfg.total_steps and self.eval_future is None and \
                self.rows and self.rows[-1]["env_steps"] >= self.cfg.total_steps:
            self.finish()

    def _maybe_inject(self, now: float) -> None:
        thr = self.cfg.demos.finetune_threshold
        complete = self.demo_expected is not None and not self.demos and len(self.ready_demos) >= self.demo_expected
        waited_out = now - self.t_start > self.config.demo_wait_s and not self.demos
        if thr == 0.0 and not self.online_started:
            if complete or waited_out:
                if not complete:
                    self.get_logger().warning(f"no complete demonstration stream after {self.config.demo_wait_s} s; "
                                              f"injecting the {len(self.ready_demos)} received")
                # In a worker thread, so the executor keeps taking feedback while the buffer fills
                # (nothing else touches the learner before online learning starts).
                self.inject_thread = threading.Thread(target=self.inject, name="inject", daemon=True)
                self.inject_thread.start()
        elif thr > 0.0 and self.rows and self.rows[-1]["success_rate"] >= thr and (complete or waited_out):
            self.inject()

    def inject(self) -> None:
        self.phase = LearnerStatus.PHASE_INJECTING
        demos = sorted(self.ready_demos, key=lambda p: p[0].episode_id)
        n = self.learner.inject_demonstrations(demos)
        self.ready_demos, self.injected = [], True
        self.get_logger().info(f"injected {len(demos)} demonstrations ({n} transitions) with "
                               f"{self.cfg.augmentation.condition} augmentation at {self.learner.env_steps} env steps")
        self.phase = LearnerStatus.PHASE_ONLINE

    def start_online(self) -> None:
        self.online_started = True
        self.phase = LearnerStatus.PHASE_ONLINE
        self.publish_weights()

    def publish_weights(self) -> None:
        msg = actor_state_to_msg(self.learner.actor_state(), PolicyWeights, stamp=self.get_clock().now().to_msg())
        self.weights_pub.publish(msg)

    # -- evaluation ------------------------------------------------------------------------------------------
    def request_evaluation(self) -> None:
        if self.config.evaluation == "in_process":
            res = self.learner.evaluate(self.env)
            return self._record_eval(res.success_rate, res.mean_return, self.cfg.eval.n_episodes)
        if not self.eval_client.service_is_ready():
            return  # the sim is not up (yet); the next tick asks again
        self.publish_weights()
        req = Evaluate.Request(n_episodes=self.cfg.eval.n_episodes, policy_version=int(self.learner.version),
                               seed=self.cfg.eval.seed)
        self.eval_future = self.eval_client.call_async(req)
        self.eval_at = self.learner.env_steps

    def _poll_evaluation(self) -> None:
        if self.eval_future is None or not self.eval_future.done():
            return
        res, self.eval_future = self.eval_future.result(), None
        if res is None or not res.accepted:
            return  # e.g. the sim has not received this version yet: ask again on the next tick
        self._record_eval(res.success_rate, res.mean_return, res.n_episodes)

    def _record_eval(self, success: float, ret: float, n: int) -> None:
        L = self.learner
        row = {"env_steps": L.env_steps, "online_steps": L.online_steps, "injected_steps": L.injected_steps,
               "episodes": L.episodes, "updates": L.updates, "policy_version": L.version,
               "success_rate": float(success), "mean_return": float(ret), "eval_episodes": int(n),
               "wall_s": round(time.monotonic() - self.t_start, 2), "injected": self.injected,
               "condition": self.cfg.augmentation.condition, "granularity": self.granularity.value}
        self.rows.append(row)
        self.next_eval = (L.env_steps // self.cfg.eval.every_steps + 1) * self.cfg.eval.every_steps
        self.get_logger().info(f"eval at {L.env_steps} env steps: success {success:.2f}, return {ret:.1f}")
        self.write_rows()

    def write_rows(self) -> None:
        import pandas as pd

        tmp = self.run_dir / "eval.csv.tmp"
        pd.DataFrame(self.rows).to_csv(tmp, index=False)
        tmp.replace(self.run_dir / "eval.csv")

    # -- status, checkpoints, the end -----------------------------------------------------------------------------
    def status_callback(self) -> None:
        L, c = self.learner, self.counters
        st = LearnerStatus()
        st.header.stamp = self.get_clock().now().to_msg()
        st.phase = self.phase
        st.augmentation, st.granularity = self.cfg.augmentation.condition, self.granularity.value
        st.interaction_task, st.finetune_threshold = self.cfg.demos.task, float(self.cfg.demos.finetune_threshold)
        st.env_steps, st.injected_steps, st.episodes, st.updates = L.online_steps, L.injected_steps, L.episodes, L.updates
        st.policy_version = int(L.version)
        last = self.rows[-1] if self.rows else None
        st.last_eval_success = float(last["success_rate"]) if last else float("nan")
        st.last_eval_return = float(last["mean_return"]) if last else float("nan")
        st.last_eval_env_steps = int(last["env_steps"]) if last else 0
        st.feedback_applied, st.feedback_missing = c["feedback_applied"], c["feedback_missing"]
        st.messages_rejected = c["messages_rejected"]
        dt = time.monotonic() - self.t_start
        st.env_steps_per_second = float((L.env_steps - self.steps_at_start) / dt) if dt > 0 else 0.0
        self.status_pub.publish(st)

    def save_checkpoint(self) -> None:
        self.learner.save(self.ckpt, extra={"rows": self.rows, "injected": self.injected, "counters": self.counters,
                                                 "last_online_id": self.last_online_id})
        self.last_ckpt = time.monotonic()

    def finish(self) -> None:
        self.phase = LearnerStatus.PHASE_DONE
        self.status_callback()
        self.save_checkpoint()
        self.write_rows()
        from neuroloop_nodes.loop.report import write_summary

        decoded = [(src, y, self.feedback[w]) for w, (src, y) in self.truth.items() if w in self.feedback]
        path = write_summary(self.run_dir, self.rows, {**self.counters, "config": self.cfg.to_dict()},
                             decoded=decoded, granularity=self.granularity.value)
        self.get_logger().info(f"done: {self.learner.env_steps} env steps; summary {path}")
        raise SystemExit(0)

    def close(self) -> None:
        if self.phase != LearnerStatus.PHASE_DONE:
            try:  # Ctrl-C / SIGTERM: leave a usable checkpoint behind
                self.save_checkpoint()
                self.write_rows()
            except Exception as exc:  # noqa: BLE001
                print(f"[learner] could not save the checkpoint on shutdown: {exc}", file=sys.stderr)
        if self.feedback_log is not None:
            self._flog.close()
            self._rlog_file.close()
        self.env.close()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(LearnerNode, args))


if __name__ == "__main__":
    main()
