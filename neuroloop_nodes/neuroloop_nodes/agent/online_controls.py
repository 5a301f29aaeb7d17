"""The label controls' pool for online feedback, where episodes arrive one at a time: every decoded
step seen so far (the definitions: agent/augmentation.py's module docstring; the controls themselves
are augmentation.prepare_demonstrations, for demonstrations and online episodes alike). Its state
travels in the learner's checkpoints."""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.agent.augmentation import QUANTITIES, PreparedDemo, centre_bonus, prepare_demonstrations
from neuroloop_nodes.types import Episode, Feedback, Granularity

__all__ = ["OnlineControls"]


class OnlineControls:
    """State of the label controls across online episodes (see the module docstring).

    ``observe(feedbacks, prepared)`` records decoded feedback (the injected
    demonstrations' and each online episode's, before any control);
    ``prepare(episode, feedback, cfg, rng)`` returns the online episode's
    PreparedDemo under ``cfg.labels``. Its state travels in checkpoints.
    """

    def __init__(self) -> None:
        self.cls = np.zeros(0, np.int64)
        self.conf = np.zeros(0, np.float32)
        self.err = np.zeros(0, np.float32)
        self.n = 0
        self.bonus_sum = np.zeros(len(QUANTITIES), np.float64)
        self.bonus_count = np.zeros(len(QUANTITIES), np.int64)

    def _append(self, cls: np.ndarray, conf: np.ndarray, err: np.ndarray) -> None:
        k = len(cls)
        if self.n + k > len(self.cls):
            cap = max(1024, 2 * (self.n + k))
            for name, dt in (("cls", np.int64), ("conf", np.float32), ("err", np.float32)):
                new = np.zeros(cap, dt)
                new[: self.n] = getattr(self, name)[: self.n]
                setattr(self, name, new)
        self.cls[self.n:self.n + k], self.conf[self.n:self.n + k], self.err[self.n:self.n + k] = cls, conf, err
        self.n += k

    def observe(self, feedbacks: list[Feedback | None], prepared: list[PreparedDemo]) -> None:
        for fb, p in zip(feedbacks, prepared):
            if fb is not None:
                g = Granularity(fb.granularity)
                err = (np.asarray(fb.error_estimate, np.float32) if fb.error_estimate is not None
                       else np.full(len(fb.confidence), np.nan, np.float32))
                sig = np.isfinite(err) if g is Granularity.CONTINUOUS else np.asarray(fb.predicted_class) >= 0
                self._append(np.asarray(fb.predicted_class, np.int64)[sig], np.asarray(fb.confidence, np.float32)[sig],
                             err[sig])
            raw = p.bonus.astype(np.float64) + (0.0 if p.centred_by is None else p.centred_by)
            self.bonus_sum += (raw * p.mask).sum(axis=0)
            self.bonus_count += p.mask.sum(axis=0)

    def prepare(self, episode: Episode, feedback: Feedback, cfg, rng: np.random.Generator) -> PreparedDemo:
        """The online episode's bonus and mask under the label control ``cfg.labels``
        (and ``cfg.centre``): augmentation.prepare_demonstrations with this pool."""
        if cfg.labels == "oracle":
            g = Granularity(feedback.granularity)
            if g.value not in episode.labels:
                raise ValueError(f"online episode {episode.episode_id}: labels 'oracle' with online feedback needs "
                                 f"the simulated participant's true labels (episode.labels['{g.value}'], set by the "
                                 "feedback matcher from the windows' labels); none arrived")
        (out,) = prepare_demonstrations([(episode, feedback)], cfg, rng, pool=self)
        return out

    # -- the pool prepare_demonstrations draws on -------------------------------------------
    observes = True  # this episode's decoded labels join the pool before its control is applied

    def _running_mean(self) -> np.ndarray:
        return np.where(self.bonus_count > 0, self.bonus_sum / np.maximum(self.bonus_count, 1), 0.0)

    def shuffled(self, feedbacks: list[Feedback], rng: np.random.Generator) -> list[Feedback]:
        out = []
        for feedback in feedbacks:
            g = Granularity(feedback.granularity)
            cont = g is Granularity.CONTINUOUS
            sig = np.isfinite(feedback.error_estimate) if cont else np.asarray(feedback.predicted_class) >= 0
            pick = rng.integers(0, self.n, int(sig.sum())) if self.n else np.zeros(0, np.int64)
            pc = np.asarray(feedback.predicted_class).copy()
            cf = np.asarray(feedback.confidence).copy()
            ee = None if feedback.error_estimate is None else np.asarray(feedback.error_estimate).copy()
            pc[sig], cf[sig] = self.cls[pick], self.conf[pick]
            if cont:
                ee[sig] = self.err[pick]
            out.append(Feedback(g, pc, cf, ee))
        return out

    def constant(self, bonuses: list[np.ndarray], masks: list[np.ndarray]) -> list[np.ndarray]:
        mean = self._running_mean()
        return [np.where(m, mean, 0.0).astype(np.float32) for m in masks]

    def centre(self, bonuses: list[np.ndarray], masks: list[np.ndarray], labels: str):
        # centred by the running mean of every decoded step seen so far (this episode's included):
        # the mean of this episode alone would remove its own label, i.e. its information
        mean = self._running_mean()
        if labels == "constant":  # the running mean minus itself: exactly 0, not a float32 residue
            return [np.zeros_like(b) for b in bonuses], mean
        return centre_bonus(bonuses, masks, mean)

    def state_dict(self) -> dict:
        return {"cls": self.cls[: self.n].copy(), "conf": self.conf[: self.n].copy(), "err": self.err[: self.n].copy(),
                "bonus_sum": self.bonus_sum.copy(), "bonus_count": self.bonus_count.copy()}

    def load_state_dict(self, d: dict) -> None:
        self.__init__()
        self._append(np.asarray(d["cls"], np.int64), np.asarray(d["conf"], np.float32), np.asarray(d["err"], np.float32))
        self.bonus_sum = np.asarray(d["bonus_sum"], np.float64).copy()
        self.bonus_count = np.asarray(d["bonus_count"], np.int64).copy()
