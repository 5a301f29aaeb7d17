"""One training run of the learner core: the rules both loops follow, written once.

The in-process trainer (``loop/trainer.py``) and the learner node
(``nodes/learner_node.py``) are drivers: they collect episodes (rollouts in
an env, or messages from the sim) and evaluations (in an own env, or the
sim's service) and hand them to a :class:`Session`, which decides what
happens when. As in stable-baselines3, collecting and training are split:
the driver collects, ``Session.add_online`` stores and runs the update
cycles that are due, and :class:`Callback` hooks see every evaluation,
injection, update and checkpoint.

The loop is :meth:`Session.step`, one round in one order, for every driver::

    session = Session(cfg, learner, out_dir)
    session.resume()                                   # optional
    session.start()
    while (status := session.step(driver)) is None:    # driver: a Driver (below)
        pass

    one round: (driver busy?) evaluate if due -> inject when due and the
    demonstrations are there -> driver.learn (the backlog, and for the graph
    the episodes whose feedback arrived) -> finished? stopped? -> checkpoint
    if due -> driver.collect (the trainer's rollouts)

What varies is the :class:`Driver`: where episodes and their feedback come
from (the trainer's rollouts with an optional in-process feedback source;
the learner node's topics), where evaluations run (an own env, the sim's
service, a thread) and how long a round may learn.

The rules (see also docs/design.md):

- evaluations at env step 0 and then at every multiple of
  ``eval.every_steps`` env steps, injected steps included: after an
  evaluation or an injection the next one is due at
  ``(env_steps // every + 1) * every`` (:func:`next_multiple`);
- while an evaluation is due, online episodes wait in a backlog and join
  the learner after it, in arrival order, so evaluations happen at exactly
  those step counts even when a burst of episodes arrives; a driver that
  evaluates a frozen copy of the policy elsewhere (the learner node's
  ``evaluation: background``) calls :meth:`Session.begin_evaluation` instead
  and keeps learning: the row carries the counts of the step it froze;
- demonstrations are injected once, when the last evaluation's success rate
  reached ``demos.finetune_threshold`` (0.0: right after the step-0
  evaluation, before any online learning); after a resume the last
  evaluation in the checkpoint decides;
- the run is finished when ``total_steps`` env steps are reached and no
  evaluation is due (episodes that arrive after that are not learned from);
- checkpoints every ``checkpoint_every_steps`` env steps and/or every
  ``checkpoint_period_s`` seconds; the evaluation rows, the injection state
  and the backlog travel in the checkpoint, so a resumed run writes the same
  rows an uninterrupted one does.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import yaml

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.learner import Learner
from neuroloop_nodes.fileio import atomic_write_text
from neuroloop_nodes.loop.summary import write_summary

__all__ = ["Session", "Callback", "Driver", "RESULT_COLUMNS", "next_multiple"]

# One row per evaluation, in this order (results.csv / eval.csv).
RESULT_COLUMNS = [
    "run", "env_id", "condition", "labels", "granularity", "task", "noise_tau", "finetune_threshold",
    "schedule_unit", "schedule_every", "gradient_steps", "prioritized", "seed",
    "env_steps", "online_steps", "injected_steps", "episodes", "updates", "injected",
    "success_rate", "mean_return", "eval_episodes", "wall_s",
]


def next_multiple(env_steps: int, every: int) -> int:
    """The first multiple of ``every`` above ``env_steps``: when the next evaluation (or checkpoint) is due."""
    return (env_steps // every + 1) * every


class Callback:
    """Hooks into a Session (override what you need; return values are ignored)."""

    def on_evaluation(self, session: "Session", row: dict) -> None:
        pass

    def on_injection(self, session: "Session", transitions: int) -> None:
        pass

    def on_update(self, session: "Session", gradient_steps: int) -> None:
        pass

    def on_checkpoint(self, session: "Session", path: Path) -> None:
        pass


class Driver:
    """What one kind of run supplies to :meth:`Session.step` (override what differs)."""

    evaluation_pending = False  # an evaluation started elsewhere has not been recorded yet
    busy = False  # work the round must wait for runs (the graph's evaluation or injection in a thread)
    stop_requested = False  # Ctrl-C: the round ends the run after learning

    def poll(self, session: "Session") -> None:
        """Take in what finished in the background (an evaluation thread's row)."""

    def evaluate(self, session: "Session") -> None:
        """Run the due evaluation and record it (or start it: ``evaluation_pending`` until recorded)."""
        raise NotImplementedError

    def demonstrations(self, session: "Session") -> list | None:
        """The demonstrations to inject, or None while they are not all there."""
        raise NotImplementedError

    def inject(self, session: "Session", demos: list) -> None:
        session.inject(demos)

    def learn(self, session: "Session") -> None:
        """Learn from what waits (the backlog; the graph: the episodes whose feedback arrived)."""
        session.drain_backlog()

    def save_checkpoint(self, session: "Session") -> None:
        session.save_checkpoint()

    def collect(self, session: "Session") -> None:
        """Collect the next episodes and hand them to the session (the graph's arrive between rounds)."""


class Session:
    """The run's state and rules around one :class:`~neuroloop_nodes.agent.learner.Learner`.

    ``out_dir`` receives ``config.yaml`` (at :meth:`start`), ``results_file``
    (one row per evaluation, rewritten whole after each) and
    ``checkpoint.pt``. ``checkpoint_every_steps`` defaults to the config's
    (0 = never by steps); ``checkpoint_period_s`` 0 = never by time.
    ``clock`` (seconds) is injectable for tests.
    """

    def __init__(self, cfg: LearnerConfig, learner: Learner, out_dir: str | Path, *, run_name: str | None = None,
                 results_file: str = "results.csv", checkpoint_every_steps: int | None = None,
                 checkpoint_period_s: float = 0.0, callbacks: Iterable[Callback] = (),
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.cfg = cfg
        self.learner = learner
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.run_name = run_name or self.out.name
        self.results_path = self.out / results_file
        self.checkpoint_path = self.out / "checkpoint.pt"
        self.callbacks: list[Callback] = list(callbacks)
        self.clock = clock
        self.ckpt_every = cfg.checkpoint_every_steps if checkpoint_every_steps is None else checkpoint_every_steps
        self.ckpt_period_s = checkpoint_period_s
        self.rows: list[dict] = []
        self.injected = not cfg.augmentation.injects  # nothing to inject counts as done
        self.next_eval = 0
        self.next_checkpoint = self.ckpt_every or 0
        self.backlog: list[tuple] = []  # (episode, feedback, train) waiting for a due evaluation
        self.pending_eval: dict | None = None  # begin_evaluation's counts until record_evaluation(at=...)
        self.wall_s = 0.0  # run time before the current start(), summed over resumes
        self._t_start = clock()
        self._last_ckpt = clock()

    # -- the rules ----------------------------------------------------------------------------------
    @property
    def evaluation_due(self) -> bool:
        return self.learner.env_steps >= self.next_eval

    @property
    def injection_due(self) -> bool:
        return (not self.injected and bool(self.rows)
                and self.rows[-1]["success_rate"] >= self.cfg.demos.finetune_threshold)

    @property
    def finished(self) -> bool:
        if self.target_reached:
            return True
        return self.learner.env_steps >= self.cfg.total_steps and not self.evaluation_due

    @property
    def target_reached(self) -> bool:
        """eval.stop_at_success > 0 and the last evaluation reached it."""
        stop = self.cfg.eval.stop_at_success
        return stop > 0 and bool(self.rows) and self.rows[-1]["success_rate"] >= stop

    def checkpoint_due(self) -> bool:
        by_steps = bool(self.ckpt_every) and self.learner.env_steps >= self.next_checkpoint
        by_time = self.ckpt_period_s > 0 and self.clock() - self._last_ckpt > self.ckpt_period_s
        return by_steps or by_time

    # -- the run ------------------------------------------------------------------------------------
    def step(self, driver: Driver) -> str | None:
        """One round of the run: "finished", "stopped" or None (go on). The order is the module's."""
        driver.poll(self)
        if driver.busy:
            return None
        if self.evaluation_due and not driver.evaluation_pending:
            driver.evaluate(self)
            if driver.busy:
                return None
        if self.injection_due:
            demos = driver.demonstrations(self)
            if demos is not None:
                driver.inject(self, demos)
                if driver.busy:
                    return None
        driver.learn(self)
        if self.finished and not driver.evaluation_pending:
            return "finished"
        if driver.stop_requested:
            return "stopped"
        if self.checkpoint_due():
            driver.save_checkpoint(self)
        driver.collect(self)
        return None

    def start(self) -> None:
        """Mark the start of (this part of) the run and write config.yaml (not before: a refused
        resume leaves the run's config alone)."""
        (self.out / "config.yaml").write_text(yaml.safe_dump(self.cfg.to_dict(), sort_keys=False))
        self._t_start = self._last_ckpt = self.clock()

    @property
    def elapsed_s(self) -> float:
        return self.wall_s + self.clock() - self._t_start

    def _lap(self) -> None:
        now = self.clock()
        self.wall_s += now - self._t_start
        self._t_start = now

    def begin_evaluation(self) -> dict:
        """The due evaluation's step counts, frozen now for a driver that evaluates a copy of the policy
        elsewhere while it keeps learning (pass them to :meth:`record_evaluation` as ``at``); the next
        evaluation is scheduled from here, so online episodes do not wait in the backlog meanwhile."""
        self.pending_eval = self._counts()
        self.next_eval = next_multiple(self.learner.env_steps, self.cfg.eval.every_steps)
        return dict(self.pending_eval)

    def _counts(self) -> dict:
        """An evaluation row's step counts, now."""
        L = self.learner
        return dict(env_steps=L.env_steps, online_steps=L.online_steps, injected_steps=L.injected_steps,
                    episodes=L.episodes, updates=L.updates, injected=self.injected)

    def record_evaluation(self, success_rate: float, mean_return: float, n_episodes: int,
                          at: dict | None = None, **extra: Any) -> dict:
        """Append the row of the evaluation just run at the current step count (or at the counts
        ``at`` that :meth:`begin_evaluation` froze); schedules the next one."""
        c, L = self.cfg, self.learner
        counts = at if at is not None else self._counts()
        row = {
            "run": self.run_name, "env_id": c.env_id, "condition": c.augmentation.condition,
            "labels": c.augmentation.labels, "granularity": c.demos.granularity, "task": c.demos.task,
            "noise_tau": c.demos.noise_tau, "finetune_threshold": c.demos.finetune_threshold,
            "schedule_unit": c.schedule.unit, "schedule_every": c.schedule.every,
            "gradient_steps": c.schedule.gradient_steps, "prioritized": c.replay.prioritized, "seed": c.seed,
            **counts,
            "success_rate": float(success_rate), "mean_return": float(mean_return), "eval_episodes": int(n_episodes),
            "wall_s": round(self.elapsed_s, 2), **extra,
        }
        self.rows.append(row)
        if at is None:
            self.next_eval = next_multiple(L.env_steps, c.eval.every_steps)
        self.pending_eval = None
        self.write_results()
        applied = getattr(L, "applied_summary", None)  # a learner core's; test doubles may have none
        if applied is not None:  # what the online steps were given so far, every arm alike
            atomic_write_text(self.out / "applied.json",
                              json.dumps({"env_steps": L.env_steps, **applied()}, indent=1, sort_keys=True) + "\n")
        for cb in self.callbacks:
            cb.on_evaluation(self, row)
        return row

    def evaluate(self, env, **extra: Any) -> dict:
        """Evaluate in ``env`` (the learner's deterministic policy, the fixed seed set) and record it."""
        res = self.learner.evaluate(env)
        return self.record_evaluation(res.success_rate, res.mean_return, res.n_episodes, **extra)

    def inject(self, demos: list) -> int:
        """Inject the demonstrations (one call into the learner core); returns transitions added."""
        n = self.learner.inject_demonstrations(demos)
        self.injected = True
        injection = getattr(self.learner, "injection", None)  # a learner core's; test doubles may have none
        if injection:  # the labels' balanced accuracy and the mean bonus this run injected

            clean = {k: (None if isinstance(v, float) and v != v else v) for k, v in injection.items()}
            atomic_write_text(self.out / "injection.json", json.dumps(clean, indent=1, sort_keys=True) + "\n")
        self.next_eval = next_multiple(self.learner.env_steps, self.cfg.eval.every_steps)
        for cb in self.callbacks:
            cb.on_injection(self, n)
        return n

    def add_online(self, episode, feedback=None, train: bool = True) -> int:
        """Store one online episode and (``train``) run the update cycles due; while an
        evaluation is due (or episodes already wait, or the run has all its steps) it joins the
        backlog. Returns gradient steps."""
        if self.evaluation_due or self.backlog or self._full:
            self.backlog.append((episode, feedback, train))
            return 0
        return self._learn(episode, feedback, train)

    def drain_backlog(self, deadline: float | None = None, limit: int | None = None) -> int:
        """Learn from the waiting episodes until an evaluation falls due again (or, given a
        ``deadline`` on time.monotonic, until it passes; one episode at least; at most ``limit``);
        returns gradient steps."""
        n = taken = 0
        while self.backlog_ready and (limit is None or taken < limit):
            n += self._learn(*self.backlog.pop(0))
            taken += 1
            if deadline is not None and time.monotonic() > deadline:
                break
        return n

    @property
    def backlog_ready(self) -> bool:
        """Episodes wait and may join now (no evaluation due, steps left)."""
        return bool(self.backlog) and not self.evaluation_due and not self._full

    def train_within(self, deadline: float | None = None) -> int:
        """For a driver that adds episodes with ``train=False``: the update cycles due, a gradient step at
        a time until ``deadline`` (time.monotonic; :meth:`Learner.train_within`); returns cycles completed."""
        done = self.learner.train_within(deadline)
        if done:
            for cb in self.callbacks:
                cb.on_update(self, done * self.cfg.schedule.gradient_steps)
        return done

    @property
    def _full(self) -> bool:
        return self.learner.env_steps >= self.cfg.total_steps

    def _learn(self, episode, feedback, train: bool) -> int:
        self.learner.add_episode(episode, feedback)
        n = self.learner.maybe_update() if train else 0
        if n:
            for cb in self.callbacks:
                cb.on_update(self, n)
        return n

    # -- outputs ------------------------------------------------------------------------------------
    def write_results(self) -> Path:
        # pandas only where a table is read or written
        import pandas as pd

        extra = [k for r in self.rows for k in r if k not in RESULT_COLUMNS]
        cols = RESULT_COLUMNS + list(dict.fromkeys(extra))
        # whole file or nothing: a full disk never leaves a half-written row
        return atomic_write_text(self.results_path, pd.DataFrame(self.rows, columns=cols).to_csv(index=False))

    def write_summary(self, info: dict | None = None, decoded: list | None = None) -> Path:
        """summary.md + learning_curve.png (loop/summary.py)."""

        return write_summary(self.out, self.rows, {**(info or {}), "config": self.cfg.to_dict()},
                             decoded=decoded, granularity=self.cfg.demos.granularity)

    # -- checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        # an evaluation still running elsewhere is lost with the process: a resumed run evaluates at once
        next_eval = self.next_eval if self.pending_eval is None else self.pending_eval["env_steps"]
        return {"rows": self.rows, "injected": self.injected, "next_eval": next_eval,
                "next_checkpoint": self.next_checkpoint, "backlog": self.backlog, "wall_s": self.elapsed_s,
                "run": self.run_name}

    def load_state_dict(self, x: dict) -> None:
        every = self.cfg.eval.every_steps
        self.rows = list(x.get("rows", []))
        self.injected = bool(x.get("injected", self.injected))
        # checkpoints written before next_eval was saved: the next multiple, or 0 if none evaluated yet
        self.next_eval = int(x.get("next_eval", next_multiple(self.learner.env_steps, every) if self.rows else 0))
        if self.ckpt_every:
            self.next_checkpoint = int(x.get("next_checkpoint", self.ckpt_every))
        self.backlog = list(x.get("backlog", []))
        self.wall_s = float(x.get("wall_s", 0.0))
        self._t_start = self.clock()

    def save_checkpoint(self, **extra: Any) -> Path:
        """Learner + session state (+ the driver's ``extra``), written atomically."""
        self._lap()
        if self.ckpt_every and self.learner.env_steps >= self.next_checkpoint:
            self.next_checkpoint = next_multiple(self.learner.env_steps, self.ckpt_every)
        path = self.learner.save(self.checkpoint_path, extra={**extra, **self.state_dict()})
        self._last_ckpt = self.clock()
        for cb in self.callbacks:
            cb.on_checkpoint(self, path)
        return path

    def resume(self, path: str | Path | None = None) -> dict:
        """Load learner and session state; returns the checkpoint's extras (the driver's state too)."""
        path = Path(path) if path else self.checkpoint_path
        d = Learner.read_checkpoint(path)
        try:
            self.learner.load_state_dict(d)
        except ValueError as exc:
            raise type(exc)(f"{path}: {exc}") from exc
        extra = d.get("extra") or {}
        self.load_state_dict(extra)
        return extra
