"""In-process trainer: a driver of the training Session with rollouts in its own envs.

The loop and its rules (evaluation cadence, finetune injection, backlog,
checkpoints) are the Session's (``Session.step``, ``neuroloop_nodes/loop/session.py``);
the Trainer is its driver that collects:

    each round (Session.step):
        evaluate in the evaluation env when one is due
        inject the demonstrations when the session says so
        roll out one exploratory episode, hand it to the session (it trains
            what the update schedule makes due; with feedback on, the
            episodes whose participant's windows are decoded)
        (schedule.overlap: collect a whole cycle of episodes with the frozen
            policy while the due cycles train in a worker thread, then hand them over;
            schedule.collectors > 1: several envs collect that cycle in parallel threads)
        checkpoint when due

Outputs in ``out_dir``: ``config.yaml`` (the resolved config),
``results.csv`` (one row per evaluation, columns in ``RESULT_COLUMNS``,
rewritten whole from the checkpointed history so a resumed run never
duplicates rows) and ``checkpoint.pt`` (learner + session state, written
atomically). SIGINT (Ctrl-C) finishes the current episode, writes the
checkpoint and results and returns "interrupted"; ``resume()`` continues
bit-identically (same torch_threads, replay saved).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.demos import configured_demonstrations
from neuroloop_nodes.agent.learner import EnvSpec, Learner
from neuroloop_nodes.loop.feedback import ClosedLoopConfig, closed_loop_feedback
from neuroloop_nodes.loop.session import RESULT_COLUMNS, Callback, Driver, Session
from neuroloop_nodes.loop.tensorboard import TensorBoardLog
from neuroloop_nodes.sim.fetch import make_env

__all__ = ["Trainer", "RESULT_COLUMNS"]


class _Report(Callback):
    """One line per evaluation on stderr (when there is no progress bar)."""

    def on_evaluation(self, session: Session, row: dict) -> None:
        print(f"[{session.run_name}] env_steps={row['env_steps']} episodes={row['episodes']} "
              f"updates={row['updates']} success={row['success_rate']:.2f} "
              f"return={row['mean_return']:.1f} wall={row['wall_s']:.0f}s", file=sys.stderr, flush=True)


class Trainer(Driver):
    """The Session's driver that collects its own episodes: rollouts in its envs, their feedback from
    ``online`` (the in-process participant) when ``cfg.feedback`` is on; evaluations in its own env."""

    def __init__(self, cfg: LearnerConfig, out_dir: str | Path, demos=None, progress: bool = True,
                 run_name: str | None = None, tensorboard: bool = True,
                 participant: ClosedLoopConfig | None = None, online=None) -> None:
        """``participant``: who watches the robot when ``cfg.feedback`` is on (loop/feedback.py);
        ``online``: another feedback source in its place (``take(episode)``, ``summary()``)."""
        self.cfg = cfg
        # the online feedback source, first (a missing --dataset or --decoder is refused before any env is
        # made): take(episode) -> [(episode, feedback)] now ready
        if online is None and cfg.feedback.on:
            online = closed_loop_feedback(cfg, participant or ClosedLoopConfig())
        self.online = online
        self.env = make_env(cfg.env_id, cfg.max_episode_steps)
        self.eval_env = make_env(cfg.env_id, cfg.max_episode_steps)
        self.learner = Learner(cfg, EnvSpec.from_env(self.env))
        self.session = Session(cfg, self.learner, out_dir, run_name=run_name,
                               callbacks=[] if progress else [_Report()])
        self.out = self.session.out
        self.tensorboard = None
        if tensorboard:  # event files in the run directory: tensorboard --logdir runs

            self.tensorboard = TensorBoardLog(self.out)
            self.session.callbacks.append(self.tensorboard)
        self._demos = demos
        self.progress = progress
        self.env_seeded = False
        self._stop = False
        self._pool = None
        # schedule.collectors: env k > 0 is seeded with seed + k; exploration noise per collector and cycle
        # is drawn from the learner's rng (checkpointed), so parallel collection stays deterministic.
        self.envs = [self.env] + [make_env(cfg.env_id, cfg.max_episode_steps)
                                  for _ in range(cfg.schedule.collectors - 1)]
        for k, env in enumerate(self.envs[1:], 1):
            env.reset(seed=cfg.seed + k)  # seeds its np_random; later episodes continue that stream
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        if cfg.schedule.collectors > cores:
            warnings.warn(f"parameter 'schedule.collectors' is {cfg.schedule.collectors} but this process may use "
                          f"{cores} core(s): the collectors share them, so expect no speed-up beyond {cores}",
                          RuntimeWarning, stacklevel=2)
        self._collect_pool = None

    # The session's state, as the trainer's (experiments and tests read these).
    run_name = property(lambda self: self.session.run_name)
    rows = property(lambda self: self.session.rows)
    injected = property(lambda self: self.session.injected)
    wall_s = property(lambda self: self.session.wall_s)
    checkpoint_path = property(lambda self: self.session.checkpoint_path)
    results_path = property(lambda self: self.session.results_path)

    def resume(self, path: str | Path | None = None) -> None:
        """Load learner and session state from a checkpoint (default: out_dir/checkpoint.pt)."""
        x = self.session.resume(path)
        self.env_seeded = bool(x.get("env_seeded", False))
        if "env_rng" in x:
            self.env.set_rng_state(x["env_rng"])
        states = x.get("collector_env_rngs", [])
        if self.env_seeded and len(states) != len(self.envs) - 1:
            raise ValueError(f"{self.checkpoint_path}: the checkpoint has {len(states)} extra collector envs, "
                             f"parameter 'schedule.collectors' is {len(self.envs)}; resume with the same value")
        for env, state in zip(self.envs[1:], states):
            env.set_rng_state(state)

    def write_results(self) -> Path:
        return self.session.write_results()

    def feedback_summary(self, status: str) -> dict:
        """The closed loop's counts (closed_loop.json): what the participant's windows were and did."""
        return {"status": status, "online_feedback": self.cfg.feedback.mode, "env_steps": self.learner.env_steps,
                **(self.online.summary() if self.online is not None else {})}

    # -- steps of the loop ------------------------------------------------------------------------------
    def evaluate(self, session: Session | None = None) -> dict:
        """Evaluate now in the evaluation env and record the row."""
        return self.session.evaluate(self.eval_env)

    # the Driver's hooks (Session.step): the rest are the defaults
    def demonstrations(self, session: Session | None = None):
        if self._demos is None:
            self._demos = configured_demonstrations(self.cfg.demos, self.cfg.env_id, self.cfg.max_episode_steps,
                                              self.cfg.seed)
        return self._demos

    stop_requested = property(lambda self: self._stop)

    def save_checkpoint(self, session: Session | None = None) -> Path:
        return self.session.save_checkpoint(env_seeded=self.env_seeded, env_rng=self.env.rng_state(),
                                            collector_env_rngs=[e.rng_state() for e in self.envs[1:]])

    def collect(self, session: Session | None = None) -> None:
        if self.cfg.schedule.overlap:
            self._pipelined_cycle()
        else:
            self.collect_rollouts()

    def _rollout(self, policy):
        seed = None if self.env_seeded else self.cfg.seed
        self.env_seeded = True
        return self.env.rollout(policy, seed=seed, episode_id=self.learner.episodes)

    def _collector_policies(self) -> list:
        """One frozen exploring policy per collector env, each with its own noise stream drawn from the
        learner's rng; taken before the cycle starts training."""
        streams = self.learner.rng.integers(0, 2**63, size=len(self.envs))
        return [self.learner.agent.frozen_policy(np.random.default_rng(s)) for s in streams]

    def _collect_parallel(self, n: int, policies: list) -> list:
        """n episodes from the collector envs in parallel threads: episode i comes from env i % K with
        policy i % K; returned in index order."""

        K, L = len(self.envs), self.learner
        if self._collect_pool is None:
            self._collect_pool = ThreadPoolExecutor(K, thread_name_prefix="collector")
        first = not self.env_seeded
        self.env_seeded = True
        e0 = L.episodes

        def work(k: int) -> list:
            env, policy = self.envs[k], policies[k]
            out = []
            for j, i in enumerate(range(k, n, K)):
                seed = self.cfg.seed if first and k == 0 and j == 0 else None
                out.append((i, env.rollout(policy, seed=seed, episode_id=e0 + i)))
            return out

        done = [f.result() for f in [self._collect_pool.submit(work, k) for k in range(K)]]
        return [ep for _, ep in sorted((x for part in done for x in part), key=lambda x: x[0])]

    def collect_rollouts(self) -> None:
        """One exploratory episode, handed to the session (which trains what is due)."""
        ep = self._rollout(self.learner.policy(explore=True))
        if self.online is None:
            self.session.add_online(ep)
            return
        for ready, feedback in self.online.take(ep):
            self.session.add_online(ready, feedback)

    def _pipelined_cycle(self) -> None:
        """schedule.overlap: train the due cycles in a worker thread while the
        next cycle's episodes are collected with the policy frozen now; the
        episodes join the buffer after both finish (a deterministic sync)."""
        c, L = self.cfg, self.learner
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="learner")
        due = L.due_cycles()
        if len(self.envs) > 1:
            policies = self._collector_policies()
        else:
            policy = L.snapshot_policy(explore=True)
        future = self._pool.submit(L.run_cycles, due) if due else None
        T = c.max_episode_steps
        n = L.schedule.episodes_per_cycle(T)
        n = max(1, min(n, -(-(c.total_steps - L.env_steps) // T)))
        if len(self.envs) > 1:
            episodes = self._collect_parallel(n, policies)
        else:
            episodes = [self._rollout(policy) for _ in range(n)]
        if future is not None:
            future.result()
        for ep in episodes:
            self.session.add_online(ep, train=False)
        # Cycles that fall due with the last episodes stay pending (they run first
        # on resume), so a run split by a checkpoint equals an uninterrupted one.

    def _on_sigint(self, signum, frame) -> None:
        if self._stop:  # second Ctrl-C: give up at once
            raise KeyboardInterrupt
        self._stop = True

    def request_stop(self) -> None:
        self._stop = True

    # -- the loop ---------------------------------------------------------------------------------------
    def run(self) -> str:
        """Train until cfg.total_steps env steps; returns "done" or "interrupted"."""

        c, L, S = self.cfg, self.learner, self.session
        S.start()
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, self._on_sigint) if main else None
        bar = tqdm(total=c.total_steps, initial=min(L.env_steps, c.total_steps), unit="step",
                   disable=not self.progress, dynamic_ncols=True, smoothing=0.05)
        shown = min(L.env_steps, c.total_steps)
        status, ok = "done", False
        try:
            while (step := S.step(self)) is None:
                bar.update(min(L.env_steps, c.total_steps) - shown)
                shown = min(L.env_steps, c.total_steps)
                last = S.rows[-1]["success_rate"] if S.rows else float("nan")
                bar.set_postfix(ep=L.episodes, success=f"{last:.2f}", upd=L.updates,
                                sps=f"{L.online_steps / max(S.elapsed_s, 1e-9):.0f}", refresh=False)
            status = "interrupted" if step == "stopped" else "done"
            ok = True
        finally:
            bar.close()
            for pool in (self._pool, self._collect_pool):
                if pool is not None:
                    pool.shutdown(wait=True)
            self._pool = self._collect_pool = None
            if main:
                signal.signal(signal.SIGINT, old)
            if ok:  # an exception may leave a half-done step: keep the last good checkpoint
                self.save_checkpoint()
                self.write_results()
            if self.tensorboard is not None:
                self.tensorboard.writer.flush()
        return status
