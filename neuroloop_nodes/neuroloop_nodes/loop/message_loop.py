"""The learner node's logic without ROS: the Session's driver fed by arriving messages.

The learner node (``nodes/learner_node.py``) converts messages and calls
``on_*``; a timer calls :meth:`LiveLoop.tick`, one round of the one loop
(``Session.step``, as the trainer's), which decides when to evaluate,
inject, checkpoint and stop; the FeedbackMatcher decides which feedback
belongs to which step. What is left here are the Driver's hooks for a live loop:

- online learning starts (the first policy is published) only after the
  demonstrations are injected when the finetune threshold is 0.0, at once
  otherwise;
- before online learning the learner evaluates in its own env (the sim has
  no policy yet); afterwards through ``request_evaluation`` (the sim's
  service: learning waits for the answer), in its own env (``in_process``:
  learning waits too) or, ``background``, a frozen copy of the policy in a
  thread with its own env while learning goes on (the row carries the counts
  of the step it froze; the sim never pauses its exploration for it);
- evaluation and injection before online learning run in a worker thread,
  so windows and feedback keep arriving meanwhile (nothing else touches
  the learner then; a window waited 2.7 s at the median behind the step-0
  evaluation before);
- online episodes re-delivered after a restart (transient-local history) are
  dropped by id; counters of rejected messages, windows and feedback;
- demonstrations received but not yet injected are saved with each
  checkpoint and restored on resume (re-delivered copies are dropped by id).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from neuroloop_nodes.agent.policy_evaluation import EvaluationCancelled, evaluate
from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.learner import EnvSpec, Learner
from neuroloop_nodes.loop.matcher import FeedbackMatcher
from neuroloop_nodes.types import DecodeResult
from neuroloop_nodes.loop.summary import FeedbackLog
from neuroloop_nodes.loop.session import Callback, Driver, Session
from neuroloop_nodes.loop.tensorboard import TensorBoardLog
from neuroloop_nodes.sim.fetch import make_env
from neuroloop_nodes.types import Episode, Granularity

__all__ = ["LiveLoop"]


class LiveLoop(Callback, Driver):
    """``publish_weights()``, ``request_evaluation() -> bool`` (True: asked; the answer comes
    through :meth:`evaluation_answer`) and ``log(level, text)`` are the node's hooks."""

    def __init__(self, config, cfg: LearnerConfig, publish_weights: Callable[[], None] = lambda: None,
                 request_evaluation: Callable[[], bool] | None = None,
                 log: Callable[[str, str], None] = lambda level, text: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``config``: the node's settings (run directory, evaluation, waits; read, never called);
        ``cfg``: the learner core's, the node's view of the one run configuration."""
        c = self.config = config
        self.cfg = cfg
        self.publish_weights, self.request_evaluation, self.log, self.clock = \
            publish_weights, request_evaluation, log, clock
        self.env = make_env(self.cfg.env_id, self.cfg.max_episode_steps)  # compute_reward for HER (+ own evaluations)
        self.learner = Learner(self.cfg, EnvSpec.from_env(self.env))
        self.session = Session(self.cfg, self.learner, c.run_dir, results_file="eval.csv", checkpoint_every_steps=0,
                               checkpoint_period_s=c.checkpoint_period_s, callbacks=[self], clock=clock)
        self.counters = dict(messages_rejected=0, windows_seen=0, feedback_received=0, episodes_redelivered=0)
        # One stream per sim (episode id mod n_sims): [newest id taken, newest sim stamp (ns)]. Re-delivery
        # is judged within a stream; across sims ids and stamps interleave in any order.
        self.n_sims = int(c.n_sims)
        self.last_online: dict[int, list[int]] = {}
        # What a checkpoint may call "already taken": only episodes handed to the session. Ones still
        # waiting in the matcher for their feedback are not in the checkpoint; after a restart their
        # re-delivered copies must be taken again (a soak found one lost when the last received id was saved).
        self._held: dict[int, tuple[int, int]] = {}  # id(episode) -> (episode id, stamp) while in the matcher
        self.taken: dict[int, list[int]] = {}
        extra = {}
        if c.resume and self.session.checkpoint_path.exists():
            try:
                extra = self.session.resume()
            except (ValueError, OSError) as exc:  # a hostile, damaged or foreign checkpoint: one sentence
                raise ConfigError(f"parameter 'resume' is true but the checkpoint cannot be used: {exc}. Move it "
                                  "away (or start with resume:=false); nothing in the run directory was changed") from None
            self.counters.update({k: v for k, v in extra.get("counters", {}).items() if k in self.counters})
            streams = extra.get("online_streams") or {0: [extra.get("last_online_id", -1),
                                                          extra.get("last_online_stamp", -1)]}
            self.taken = {int(k): [int(v[0]), int(v[1])] for k, v in streams.items()}
            self.last_online = {k: list(v) for k, v in self.taken.items()}
            log("info", f"resumed from {self.session.checkpoint_path}: {self.learner.env_steps} env steps, "
                        f"policy v{self.learner.version}")
        # after the resume: a refused one leaves no empty event file in the run directory
        self.tensorboard = None
        if c.tensorboard:
            self.tensorboard = TensorBoardLog(c.run_dir)  # event files in the run directory
            self.session.callbacks.append(self.tensorboard)
        self.feedback_log = FeedbackLog(Path(c.run_dir)) if c.log_feedback else None
        self.matcher = FeedbackMatcher(Granularity(c.granularity), c.feedback_timeout_s, self.cfg.feedback,
                                       on_applied=self.feedback_log and self.feedback_log.applied)
        self.matcher.restore_counts(extra.get("counters", {}))
        if extra.get("demonstrations") and not self.session.injected:
            n = self.matcher.restore_demo_state(extra["demonstrations"], clock())
            log("info", f"resumed {n} demonstrations received before the restart, not yet injected")
        self.phase = "waiting" if not self.session.injected and c.finetune_threshold == 0.0 else "online"
        self.online_started = False
        self.inject_thread: threading.Thread | None = None
        self.eval_thread: threading.Thread | None = None
        self._eval_error: BaseException | None = None
        self._eval_done: tuple | None = None  # a background evaluation's (result, counts, policy version)
        self.eval_env = None  # background evaluations' own env (made at the first)
        self._cancel_eval = threading.Event()
        self.evaluating = False  # a request_evaluation is out
        self.t_start = self._now = clock()
        self.steps_at_start = self.learner.env_steps
        self.session.start()

    def start(self) -> None:
        if self.phase == "online":
            self.start_online()

    # -- inputs -------------------------------------------------------------------------------------
    def reject(self, what: str, why: str) -> None:
        self.counters["messages_rejected"] += 1
        self.log("warning", f"rejected {what}: {why} [{self.counters['messages_rejected']} rejected so far]")

    def on_online_episode(self, ep: Episode, stamp_ns: int | None = None) -> None:
        """``stamp_ns``: when the sim published it (its header stamp). A restarted sim numbers its
        episodes from 0 again: an episode stamped after the newest one taken is new whatever its id;
        one with an id already taken and an older stamp is a re-delivered copy."""
        if ep.source != "online":
            return self.reject(f"episode {ep.episode_id}", f"field 'source' is {ep.source} on the online topic")
        last = self.last_online.setdefault(int(ep.episode_id) % self.n_sims, [-1, -1])
        newer = stamp_ns is not None and stamp_ns > last[1]
        if not newer and last[0] - 1000 * self.n_sims < ep.episode_id <= last[0]:
            self.counters["episodes_redelivered"] += 1
            return  # already learned from (re-delivered by the transient-local history after a restart)
        last[0] = int(ep.episode_id)
        if stamp_ns is not None:
            last[1] = max(last[1], int(stamp_ns))
        self._held[id(ep)] = (int(ep.episode_id), -1 if stamp_ns is None else int(stamp_ns))
        self.matcher.add_online(ep, self.clock())

    def on_demonstration(self, ep: Episode, window_indices, sequence_length: int) -> None:
        if len(window_indices) != ep.n_steps:
            return self.reject(f"demonstration {ep.episode_id}", f"field 'window_indices' has {len(window_indices)} "
                                                                 f"entries, expected n_steps = {ep.n_steps}")
        if not self.session.injected:
            self.matcher.add_demonstration(ep, window_indices, self.clock(), sequence_length)

    def on_window(self, window_index: int, online_episode: int | None, step: int, truth) -> None:
        self.counters["windows_seen"] += 1
        self.matcher.add_window(window_index, self.clock(), online_episode, step, truth)

    def on_feedback(self, window_index: int, decoded: DecodeResult) -> None:
        self.counters["feedback_received"] += 1
        if self.feedback_log:
            self.feedback_log.received(window_index, time.time_ns())
        self.matcher.add_feedback(window_index, decoded)

    # -- the loop -----------------------------------------------------------------------------------
    def tick(self) -> bool:
        """One round (:meth:`Session.step`); returns True when the run is finished (checkpoint and summary written)."""
        self._now = self.clock()
        self.matcher.poll_demonstrations(self._now)
        if self.session.step(self) == "finished":
            self.finish()
            return True
        return False

    # -- the Driver's hooks (Session.step calls them in its order) ---------------------------------
    @property
    def evaluation_pending(self) -> bool:
        return self.evaluating or self.eval_thread is not None

    @property
    def busy(self) -> bool:
        """Before online learning the round waits for an evaluation's thread; the injection's, always."""
        return (self.eval_thread is not None and not self.online_started) or self.inject_thread is not None

    def poll(self, session: Session) -> None:
        if self.eval_thread is not None and not self.eval_thread.is_alive():
            self._end_evaluation_thread()  # records a background row; raises the thread's error here
        if self.inject_thread is not None and not self.inject_thread.is_alive():
            self.inject_thread = None
            self.start_online()

    def evaluate(self, session: Session) -> None:
        if not self.online_started:
            return self._evaluate_in_background()
        session.train_within(None)  # the policy evaluated has had every cycle due by this step
        if self.config.evaluation == "background":
            self._evaluate_frozen()
        elif self.config.evaluation == "in_process" or self.request_evaluation is None:
            session.evaluate(self.env, policy_version=int(self.learner.version))
        else:
            self.evaluating = self.request_evaluation()

    def demonstrations(self, session: Session) -> list | None:
        waited_out = self._now - self.t_start > self.config.demo_wait_s
        if not self.matcher.demonstrations_ready(waited_out, self._no_demo_stream):
            return None
        return self.matcher.take_demonstrations()

    def learn(self, session: Session) -> None:
        budget = self.config.tick_budget_s
        self._learn_within(time.monotonic() + budget if budget > 0 else None, self._now)

    def _learn_within(self, deadline: float | None, now: float) -> None:
        """Until the tick's budget is spent: the cycles owed a gradient step at a time, then the next
        episode (the backlog's first, else a ready one) and its cycles. An episode joins only when the
        cycles due are trained, so the sim's flow control still counts learned data, and the node reads
        its topics between gradient steps (a whole cycle of 10 had held feedback up to 0.4 s)."""
        S, L = self.session, self.learner
        updates, took = L.updates, False
        while True:
            S.train_within(deadline)
            if L.owes_cycles or (deadline is not None and time.monotonic() > deadline
                                 and (took or L.updates != updates)):  # past the budget, with something done
                return
            took = True
            if S.backlog_ready:
                S.drain_backlog(limit=1)
                continue
            ready = self.matcher.ready_online(now, limit=1)
            if not ready:
                return
            ep, fb = ready[0]
            S.add_online(ep, fb, train=False)
            mark = self._held.pop(id(ep), None)
            if mark is not None:  # the newest episode the session holds (learned or in its backlog)
                t = self.taken.setdefault(mark[0] % self.n_sims, [-1, -1])
                t[0], t[1] = mark[0], max(t[1], mark[1])

    def _evaluate_in_background(self) -> None:
        """The evaluations before online learning run in the learner's own env for 10-20 s; in a thread,
        so the node's executor keeps taking windows and feedback meanwhile (nothing else touches the
        learner then: no online episodes yet, and tick() waits for the thread before injecting)."""
        def work() -> None:
            res = self.learner.evaluate(self.env, should_stop=self._cancel_eval.is_set)
            self.session.record_evaluation(res.success_rate, res.mean_return, res.n_episodes,
                                           policy_version=int(self.learner.version))

        self._start_evaluation_thread(work)

    def _start_evaluation_thread(self, work: Callable[[], None]) -> None:
        def run() -> None:
            try:
                work()
            except EvaluationCancelled:
                pass  # close(): the node is stopping; nothing recorded for this step
            except BaseException as exc:  # noqa: BLE001 - raised again by tick() in the node's thread
                self._eval_error = exc

        self.eval_thread = threading.Thread(target=run, name="evaluate", daemon=True)
        self.eval_thread.start()

    def _evaluate_frozen(self) -> None:
        """``evaluation: background``: the policy and the step counts frozen now, evaluated in a thread
        in an env of its own; the node's thread records the row when it is done (:meth:`tick`)."""
        cfg = self.cfg
        at = self.session.begin_evaluation()
        policy, version = self.learner.snapshot_policy(explore=False), int(self.learner.version)
        if self.eval_env is None:
            self.eval_env = make_env(cfg.env_id, cfg.max_episode_steps)

        def work() -> None:
            res = evaluate(policy, self.eval_env, cfg.eval.n_episodes, cfg.eval.seed, self._cancel_eval.is_set)
            self._eval_done = (res, at, version)

        self._start_evaluation_thread(work)

    def _end_evaluation_thread(self) -> None:
        self.eval_thread = None
        if self._eval_error is not None:
            err, self._eval_error = self._eval_error, None
            raise err
        if self._eval_done is not None:
            (res, at, version), self._eval_done = self._eval_done, None
            self.session.record_evaluation(res.success_rate, res.mean_return, res.n_episodes, at=at,
                                           policy_version=version)

    def _no_demo_stream(self, text: str) -> None:
        """A warning when demonstrations were expected (demo_wait_s > 0); with demo_wait_s 0 (a live
        stream brings none, config/lsl.yaml) it is the plan, so only said."""
        self.log("warning" if self.config.demo_wait_s > 0 else "info", text)

    def evaluation_answer(self, accepted: bool, success_rate: float = 0.0, mean_return: float = 0.0,
                          n_episodes: int = 0) -> None:
        """The answer to ``request_evaluation`` (not accepted: e.g. the sim lacks this version yet; asked again)."""
        self.evaluating = False
        if accepted:
            self.session.record_evaluation(success_rate, mean_return, n_episodes,
                                           policy_version=int(self.learner.version))

    def inject(self, session: Session, demos: list) -> None:
        def run() -> None:
            n = self.session.inject(demos)
            self.log("info", f"injected {len(demos)} demonstrations ({n} transitions) with "
                             f"{self.cfg.augmentation.condition} augmentation at {self.learner.env_steps} env steps")

        self.phase = "injecting"
        if self.online_started:  # the sim acts meanwhile: inject between its episodes
            run()
            self.phase = "online"
        else:
            self.inject_thread = threading.Thread(target=run, name="inject", daemon=True)
            self.inject_thread.start()

    def start_online(self) -> None:
        self.online_started = True
        self.phase = "online"
        self.publish_weights()

    def on_update(self, session, gradient_steps: int) -> None:  # Session callback
        self.publish_weights()

    def on_evaluation(self, session, row: dict) -> None:  # Session callback
        self.log("info", f"eval at {row['env_steps']} env steps: success {row['success_rate']:.2f}, "
                         f"return {row['mean_return']:.1f}")

    # -- state, files, the end ----------------------------------------------------------------------
    def status(self) -> dict:
        """The LearnerStatus fields (phase as a name)."""
        L, S = self.learner, self.session
        last = S.rows[-1] if S.rows else {"success_rate": float("nan"), "mean_return": float("nan"), "env_steps": 0}
        dt = self.clock() - self.t_start
        return dict(
            phase=self.phase, augmentation=self.cfg.augmentation.condition, granularity=self.config.granularity,
            interaction_task=self.config.interaction_task, finetune_threshold=float(self.config.finetune_threshold),
            env_steps=L.online_steps, injected_steps=L.injected_steps, episodes=L.episodes, updates=L.updates,
            policy_version=int(L.version), messages_rejected=self.counters["messages_rejected"], **self.matcher.counts,
            last_eval_success=float(last["success_rate"]), last_eval_return=float(last["mean_return"]),
            last_eval_env_steps=int(last["env_steps"]),
            env_steps_per_second=float((L.env_steps - self.steps_at_start) / dt) if dt > 0 else 0.0)

    def save_checkpoint(self, session: Session | None = None) -> None:
        # Demonstrations received but not injected yet travel in the checkpoint: a learner killed
        # before injecting resumes with them (their windows' feedback may be gone from the
        # decoder's history by then). The injection thread owns them while it runs.
        demos = self.matcher.demo_state() if not self.session.injected and self.inject_thread is None else None
        self.session.save_checkpoint(counters={**self.counters, **self.matcher.counts},
                                     last_online_id=self.taken.get(0, [-1, -1])[0],
                                     last_online_stamp=self.taken.get(0, [-1, -1])[1],
                                     online_streams={k: list(v) for k, v in self.taken.items()},
                                     demonstrations=demos)

    def finish(self) -> None:
        self.phase = "done"
        self.save_checkpoint()
        shown_only = self.cfg.augmentation.condition in ("baseline", "none")  # ./nl up's default
        on = self.cfg.feedback.on
        online = ("matched to the online episodes and shown, not applied (condition "
                  f"{self.cfg.augmentation.condition})" if on and shown_only else
                  f"applied to the online episodes (feedback.mode {self.cfg.feedback.mode})" if on else
                  "off (online episodes are not held for feedback; windows about them, from a live source, are "
                  "decoded and scored, not applied)")
        agent = self.learner.agent  # what the gradient steps ran in, not what was configured ("auto")
        path = self.session.write_summary({"online_feedback": online, **self.counters, **self.matcher.counts,
                                           "ddpg precision": f"{agent.precision} ({agent.precision_reason})"},
                                          self.matcher.decoded_with_truth())
        self.log("info", f"done: {self.learner.env_steps} env steps; summary {path}")

    def close(self) -> None:
        if self.eval_thread is not None and self.eval_thread.is_alive():  # stop it between two episodes
            self._cancel_eval.set()
            self.eval_thread.join(timeout=30)
        if self.phase != "done" and self.inject_thread is None:  # Ctrl-C / SIGTERM: leave a usable checkpoint
            self.save_checkpoint()
            self.session.write_results()
        if self.feedback_log:
            self.feedback_log.close()
        if self.tensorboard is not None:
            self.tensorboard.close()
        if self.eval_thread is None or not self.eval_thread.is_alive():  # else the process exit ends both
            self.env.close()
            if self.eval_env is not None:
                self.eval_env.close()
