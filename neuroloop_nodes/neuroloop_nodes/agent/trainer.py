"""In-process trainer: online rollouts, finetune injection, evaluation, checkpoints.

The loop (one online episode per iteration)::

    evaluate at env step 0, then every eval.every_steps env steps
    after an evaluation: if demonstrations are not yet injected and
        success >= demos.finetune_threshold, inject them (0.0 = before any
        online learning, since the step-0 evaluation always passes)
    roll out one exploratory episode, learner.add_episode, learner.maybe_update
        (schedule.overlap: collect a whole cycle of episodes with the frozen
        policy while the due cycles train in a worker thread, then add them)
    every checkpoint_every_steps: save a checkpoint

Outputs in ``out_dir``: ``config.yaml`` (the resolved config),
``results.csv`` (one row per evaluation, columns in ``RESULT_COLUMNS``,
rewritten whole from the checkpointed history so a resumed run never
duplicates rows) and ``checkpoint.pt`` (learner + trainer state, written
atomically). SIGINT (Ctrl-C) finishes the current episode, writes the
checkpoint and results and returns "interrupted"; ``resume()`` continues
bit-identically (same torch_threads, replay saved).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.demos import load_demonstrations
from neuroloop_nodes.agent.learner import EnvSpec, Learner
from neuroloop_nodes.sim.fetch import make_env

__all__ = ["Trainer", "RESULT_COLUMNS"]

RESULT_COLUMNS = [
    "run", "env_id", "condition", "labels", "granularity", "task", "noise_tau", "finetune_threshold",
    "schedule_unit", "schedule_every", "gradient_steps", "prioritized", "seed",
    "env_steps", "online_steps", "injected_steps", "episodes", "updates", "injected",
    "success_rate", "mean_return", "eval_episodes", "wall_s",
]


class Trainer:
    def __init__(self, cfg: LearnerConfig, out_dir: str | Path, demos=None, progress: bool = True,
                 run_name: str | None = None) -> None:
        self.cfg = cfg
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.run_name = run_name or self.out.name
        self.env = make_env(cfg.env_id, cfg.max_episode_steps)
        self.eval_env = make_env(cfg.env_id, cfg.max_episode_steps)
        self.learner = Learner(cfg, EnvSpec.from_env(self.env))
        self._demos = demos
        self.progress = progress
        self.rows: list[dict] = []
        self.injected = not cfg.augmentation.injects  # nothing to inject counts as done
        self.next_eval = 0
        self.next_checkpoint = cfg.checkpoint_every_steps
        self.env_seeded = False
        self.wall_s = 0.0
        self._stop = False
        self._pool = None

    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoint.pt"

    @property
    def results_path(self) -> Path:
        return self.out / "results.csv"

    # -- state ------------------------------------------------------------------------------
    def _extra(self) -> dict:
        return {"rows": self.rows, "injected": self.injected, "next_eval": self.next_eval,
                "next_checkpoint": self.next_checkpoint, "env_seeded": self.env_seeded,
                "env_rng": self.env.rng_state(), "wall_s": self.wall_s, "run": self.run_name}

    def save_checkpoint(self) -> Path:
        return self.learner.save(self.checkpoint_path, extra=self._extra())

    def resume(self, path: str | Path | None = None) -> None:
        """Load learner and trainer state from a checkpoint (default: out_dir/checkpoint.pt)."""
        path = Path(path) if path else self.checkpoint_path
        d = Learner.read_checkpoint(path)
        try:
            self.learner.load_state_dict(d)
        except ValueError as exc:
            raise type(exc)(f"{path}: {exc}") from exc
        x = d.get("extra") or {}
        self.rows = list(x.get("rows", []))
        self.injected = bool(x.get("injected", self.injected))
        self.next_eval = int(x.get("next_eval", 0))
        self.next_checkpoint = int(x.get("next_checkpoint", self.cfg.checkpoint_every_steps))
        self.env_seeded = bool(x.get("env_seeded", False))
        if "env_rng" in x:
            self.env.set_rng_state(x["env_rng"])
        self.wall_s = float(x.get("wall_s", 0.0))

    def write_results(self) -> Path:
        df = pd.DataFrame(self.rows, columns=RESULT_COLUMNS)
        tmp = self.results_path.with_suffix(".csv.tmp")
        df.to_csv(tmp, index=False)
        tmp.replace(self.results_path)
        return self.results_path

    # -- steps of the loop ------------------------------------------------------------------
    def demonstrations(self):
        if self._demos is None:
            self._demos = load_demonstrations(self.cfg.demos, self.cfg.env_id, self.cfg.max_episode_steps,
                                              self.cfg.seed)
        return self._demos

    def inject(self) -> int:
        n = self.learner.inject_demonstrations(self.demonstrations())
        self.injected = True
        return n

    def evaluate(self, t_start: float) -> dict:
        c, L = self.cfg, self.learner
        res = L.evaluate(self.eval_env)
        row = {
            "run": self.run_name, "env_id": c.env_id, "condition": c.augmentation.condition,
            "labels": c.augmentation.labels, "granularity": c.demos.granularity, "task": c.demos.task,
            "noise_tau": c.demos.noise_tau, "finetune_threshold": c.demos.finetune_threshold,
            "schedule_unit": c.schedule.unit, "schedule_every": c.schedule.every,
            "gradient_steps": c.schedule.gradient_steps, "prioritized": c.replay.prioritized, "seed": c.seed,
            "env_steps": L.env_steps, "online_steps": L.online_steps, "injected_steps": L.injected_steps,
            "episodes": L.episodes, "updates": L.updates, "injected": self.injected,
            **res.as_row(), "wall_s": round(self.wall_s + time.perf_counter() - t_start, 2),
        }
        self.rows.append(row)
        self.next_eval = (L.env_steps // c.eval.every_steps + 1) * c.eval.every_steps
        return row

    def _rollout(self, policy):
        seed = None if self.env_seeded else self.cfg.seed
        self.env_seeded = True
        return self.env.rollout(policy, seed=seed, episode_id=self.learner.episodes)

    def _pipelined_cycle(self) -> None:
        """schedule.overlap: train the due cycles in a worker thread while the
        next cycle's episodes are collected with the policy frozen now; the
        episodes join the buffer after both finish (a deterministic sync)."""
        c, L = self.cfg, self.learner
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(1, thread_name_prefix="learner")
        due = L.due_cycles()
        policy = L.snapshot_policy(explore=True)
        future = self._pool.submit(L.run_cycles, due) if due else None
        T = c.max_episode_steps
        n = c.schedule.every if c.schedule.unit == "episodes" else -(-c.schedule.every // T)
        n = max(1, min(n, -(-(c.total_steps - L.env_steps) // T)))
        episodes = [self._rollout(policy) for _ in range(n)]
        if future is not None:
            future.result()
        for ep in episodes:
            L.add_episode(ep)
        # Cycles that fall due with the last episodes stay pending (they run first
        # on resume), so a run split by a checkpoint equals an uninterrupted one.

    def _on_sigint(self, signum, frame) -> None:
        if self._stop:  # second Ctrl-C: give up at once
            raise KeyboardInterrupt
        self._stop = True

    def request_stop(self) -> None:
        self._stop = True

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> str:
        """Train until cfg.total_steps env steps; returns "done" or "interrupted"."""
        from tqdm import tqdm

        c, L = self.cfg, self.learner
        # written here, not in __init__, so a refused resume leaves the run's config.yaml alone
        (self.out / "config.yaml").write_text(yaml.safe_dump(c.to_dict(), sort_keys=False))
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, self._on_sigint) if main else None
        t_start = time.perf_counter()
        bar = tqdm(total=c.total_steps, initial=min(L.env_steps, c.total_steps), unit="step",
                   disable=not self.progress, dynamic_ncols=True, smoothing=0.05)
        last_success = self.rows[-1]["success_rate"] if self.rows else float("nan")
        status = "done"
        ok = False
        try:
            while True:
                if L.env_steps >= self.next_eval:
                    row = self.evaluate(t_start)
                    last_success = row["success_rate"]
                    if not self.progress:
                        print(f"[{self.run_name}] env_steps={row['env_steps']} episodes={row['episodes']} "
                              f"updates={row['updates']} success={row['success_rate']:.2f} "
                              f"return={row['mean_return']:.1f} wall={row['wall_s']:.0f}s", file=sys.stderr, flush=True)
                    self.write_results()
                # The last evaluation decides (also right after a resume).
                if not self.injected and self.rows and self.rows[-1]["success_rate"] >= c.demos.finetune_threshold:
                    before = L.env_steps
                    self.inject()
                    bar.update(min(L.env_steps, c.total_steps) - min(before, c.total_steps))
                    self.next_eval = (L.env_steps // c.eval.every_steps + 1) * c.eval.every_steps
                if L.env_steps >= c.total_steps:
                    break
                if self._stop:
                    status = "interrupted"
                    break
                if L.env_steps >= self.next_checkpoint:
                    self.wall_s += time.perf_counter() - t_start
                    t_start = time.perf_counter()
                    self.save_checkpoint()
                    self.next_checkpoint = (L.env_steps // c.checkpoint_every_steps + 1) * c.checkpoint_every_steps
                before = L.env_steps
                if c.schedule.overlap:
                    self._pipelined_cycle()
                else:
                    L.add_episode(self._rollout(L.policy(explore=True)))
                    L.maybe_update()
                bar.update(min(L.env_steps, c.total_steps) - min(before, c.total_steps))
                elapsed = self.wall_s + time.perf_counter() - t_start
                bar.set_postfix(ep=L.episodes, success=f"{last_success:.2f}", upd=L.updates,
                                sps=f"{L.online_steps / max(elapsed, 1e-9):.0f}", refresh=False)
            ok = True
        finally:
            bar.close()
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
            if main:
                signal.signal(signal.SIGINT, old)
            self.wall_s += time.perf_counter() - t_start
            if ok:  # an exception may leave a half-done step: keep the last good checkpoint
                self.save_checkpoint()
                self.write_results()
        return status
