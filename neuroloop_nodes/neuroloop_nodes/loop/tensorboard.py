"""TensorBoard scalars of a run, written into its run directory: ``tensorboard --logdir runs``.

A session callback (the in-process trainer's and the learner node's), so both write the same
scalars against env steps (the paper's x-axis, injected steps included):

  eval/success_rate, eval/mean_return            at every evaluation
  train/critic_loss, train/actor_loss, train/q_mean   the last gradient step's, at most every
                                                 ``every_steps`` env steps and at evaluations
  neural/mean_bonus                              mean bonus applied so far (signal-carrying entries)
  neural/label_balanced_accuracy                 of the labels applied so far, against the steps' true
                                                 labels where known (agent/applied.py SignalTally)
  neural/online_mean_bonus, neural/online_bonus_sd   the bonus applied to online steps so far, after the
                                                 label control and centring (applied.json's)
  neural/online_label_agreement                  the online labels applied against the truth: Pearson r
                                                 for continuous error, balanced accuracy for classes
  speed/env_steps_per_s                          env steps per second of session time since the last write

torch.utils.tensorboard's SummaryWriter writes the event files (from a thread of its own); the
``tensorboard`` package only needs to be installed for it, and to view them.
"""

from __future__ import annotations

import math
from pathlib import Path

from torch.utils.tensorboard import SummaryWriter

from neuroloop_nodes.loop.session import Callback, Session

__all__ = ["TensorBoardLog"]


class TensorBoardLog(Callback):
    def __init__(self, log_dir: str | Path, every_steps: int = 2000) -> None:
        self.writer = SummaryWriter(log_dir=str(log_dir), flush_secs=30)
        self.every_steps = int(every_steps)
        self._next = 0
        self._last = None  # (env steps, session seconds) of the last speed sample

    def _scalar(self, tag: str, value, step: int) -> None:
        if value is not None and math.isfinite(float(value)):
            self.writer.add_scalar(tag, float(value), step)

    def _train(self, session: Session, force: bool = False) -> None:
        L = session.learner
        step = int(L.env_steps)
        if not force and step < self._next:
            return
        self._next = step + self.every_steps
        for k in ("critic_loss", "actor_loss", "q_mean"):
            self._scalar(f"train/{k}", L.last_metrics.get(k), step)
        self._scalar("neural/mean_bonus", L.signal.mean_bonus, step)
        self._scalar("neural/label_balanced_accuracy", L.signal.balanced_accuracy, step)
        applied = getattr(L, "applied", None)  # the online steps' (agent/applied.py AppliedTally)
        if applied is not None and applied.n:
            self._scalar("neural/online_mean_bonus", applied.mean, step)
            self._scalar("neural/online_bonus_sd", applied.sd, step)
            self._scalar("neural/online_label_agreement", applied.agreement, step)
        now = session.elapsed_s
        if self._last is not None and now > self._last[1] and step > self._last[0]:
            self._scalar("speed/env_steps_per_s", (step - self._last[0]) / (now - self._last[1]), step)
        self._last = (step, now)

    def on_evaluation(self, session: Session, row: dict) -> None:
        step = int(row["env_steps"])
        self._scalar("eval/success_rate", row["success_rate"], step)
        self._scalar("eval/mean_return", row["mean_return"], step)
        self._train(session, force=True)
        self.writer.flush()

    def on_injection(self, session: Session, transitions: int) -> None:
        self._train(session, force=True)

    def on_update(self, session: Session, gradient_steps: int) -> None:
        self._train(session)

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
