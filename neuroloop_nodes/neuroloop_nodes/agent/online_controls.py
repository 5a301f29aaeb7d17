"""The label controls' pool for online feedback, where episodes arrive one at a time: every decoded
step seen so far, the online steps' apart (the definitions: agent/augmentation.py's module docstring;
the controls themselves are augmentation.prepare_demonstrations, for demonstrations and online
episodes alike), and the tally of what the learner applied to online steps. Their state travels in
the learner's checkpoints."""

from __future__ import annotations

from collections import deque

import numpy as np

from neuroloop_nodes.agent.augmentation import QUANTITIES, PreparedDemo, centre_bonus, prepare_demonstrations
from neuroloop_nodes.types import Episode, Feedback, Granularity

__all__ = ["OnlineControls"]


class _Steps:
    """Decoded (class, confidence, error) per signal-carrying step, grown by doubling."""

    def __init__(self) -> None:
        self.cls = np.zeros(0, np.int64)
        self.conf = np.zeros(0, np.float32)
        self.err = np.zeros(0, np.float32)
        self.n = 0

    def append(self, cls: np.ndarray, conf: np.ndarray, err: np.ndarray) -> None:
        k = len(cls)
        if self.n + k > len(self.cls):
            cap = max(1024, 2 * (self.n + k))
            for name, dt in (("cls", np.int64), ("conf", np.float32), ("err", np.float32)):
                new = np.zeros(cap, dt)
                new[: self.n] = getattr(self, name)[: self.n]
                setattr(self, name, new)
        self.cls[self.n:self.n + k], self.conf[self.n:self.n + k], self.err[self.n:self.n + k] = cls, conf, err
        self.n += k

    def state_dict(self) -> dict:
        return {"cls": self.cls[: self.n].copy(), "conf": self.conf[: self.n].copy(), "err": self.err[: self.n].copy()}

    def load(self, d: dict) -> None:
        self.__init__()
        self.append(np.asarray(d["cls"], np.int64), np.asarray(d["conf"], np.float32), np.asarray(d["err"], np.float32))


def _masked_sum(bonuses: list[np.ndarray], masks: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    s, n = np.zeros(len(QUANTITIES), np.float64), np.zeros(len(QUANTITIES), np.int64)
    for b, m in zip(bonuses, masks):
        s += (b.astype(np.float64) * m).sum(axis=0)
        n += m.sum(axis=0)
    return s, n


def _mean(s: np.ndarray, n: np.ndarray) -> np.ndarray:
    return np.where(n > 0, s / np.maximum(n, 1), 0.0)


class _Window:
    """Per-quantity mean bonus over the last ``k`` online episodes (this one included). A window, not
    the cumulative mean: the robot's actions improve during a run, and a mean that lags them would
    leave the centred bonus a mean of its own."""

    def __init__(self, k: int) -> None:
        self.items: deque = deque(maxlen=k)

    def add(self, s: np.ndarray, n: np.ndarray) -> np.ndarray:
        self.items.append((np.asarray(s, np.float64).copy(), np.asarray(n, np.int64).copy()))
        return self.mean()

    def mean(self) -> np.ndarray:
        if not self.items:
            return np.zeros(len(QUANTITIES))
        return _mean(sum(s for s, _ in self.items), sum(n for _, n in self.items))

    def state(self) -> list:
        return [(s.copy(), n.copy()) for s, n in self.items]

    def load(self, items) -> None:
        self.items.clear()
        for s, n in items or []:
            self.items.append((np.asarray(s, np.float64).copy(), np.asarray(n, np.int64).copy()))


class OnlineControls:
    """State of the label controls across online episodes (see the module docstring).

    ``observe(feedbacks, prepared, online)`` records decoded feedback (the injected
    demonstrations', and each online episode's before any control, ``online=True``);
    ``prepare(episode, feedback, cfg, rng)`` returns the online episode's PreparedDemo
    under ``cfg.labels`` and ``cfg.online_centring``. ``window_episodes``: the online
    rule's window (``augmentation.online_window_episodes``). Its state travels in checkpoints.
    """

    def __init__(self, window_episodes: int = 100) -> None:
        self.window_episodes = int(window_episodes)
        self.all = _Steps()  # every decoded step: demonstrations and online
        self.online = _Steps()  # the online steps' alone (shuffled_online draws on the window's)
        self.online_sizes: deque = deque(maxlen=self.window_episodes)  # steps each online episode added
        self.bonus_sum = np.zeros(len(QUANTITIES), np.float64)  # raw decoded bonus, every step (committed)
        self.bonus_count = np.zeros(len(QUANTITIES), np.int64)
        self.decoded_window = _Window(self.window_episodes)  # raw decoded bonus, online
        self.own_window = _Window(self.window_episodes)  # raw bonus of the arm's own labels, online
        self.matched_window = _Window(self.window_episodes)  # decoded's centred bonus, online

    # the committed pool's arrays under their old names (checkpoints, tests)
    cls = property(lambda self: self.all.cls)
    conf = property(lambda self: self.all.conf)
    err = property(lambda self: self.all.err)
    n = property(lambda self: self.all.n)

    def observe(self, feedbacks: list[Feedback | None], prepared: list[PreparedDemo], online: bool = False) -> None:
        for fb, p in zip(feedbacks, prepared):
            if fb is not None:
                g = Granularity(fb.granularity)
                err = (np.asarray(fb.error_estimate, np.float32) if fb.error_estimate is not None
                       else np.full(len(fb.confidence), np.nan, np.float32))
                sig = np.isfinite(err) if g is Granularity.CONTINUOUS else np.asarray(fb.predicted_class) >= 0
                steps = (np.asarray(fb.predicted_class, np.int64)[sig], np.asarray(fb.confidence, np.float32)[sig],
                         err[sig])
                self.all.append(*steps)
                if online:
                    self.online.append(*steps)
                    self.online_sizes.append(int(sig.sum()))
            raw = p.bonus.astype(np.float64) + (0.0 if p.centred_by is None else p.centred_by)
            self.bonus_sum += (raw * p.mask).sum(axis=0)
            self.bonus_count += p.mask.sum(axis=0)
            if online:
                self.decoded_window.add((raw * p.mask).sum(axis=0), p.mask.sum(axis=0))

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
        return _mean(self.bonus_sum, self.bonus_count)

    def shuffled(self, feedbacks: list[Feedback], rng: np.random.Generator, online_only: bool = False) -> list[Feedback]:
        pool = self.online if online_only else self.all
        lo = pool.n - sum(self.online_sizes) if online_only else 0  # the window's online steps
        out = []
        for feedback in feedbacks:
            g = Granularity(feedback.granularity)
            cont = g is Granularity.CONTINUOUS
            sig = np.isfinite(feedback.error_estimate) if cont else np.asarray(feedback.predicted_class) >= 0
            if online_only:
                pick = rng.integers(lo, pool.n, int(sig.sum())) if pool.n > lo else np.zeros(0, np.int64)
            else:  # the committed draw, unchanged
                pick = rng.integers(0, pool.n, int(sig.sum())) if pool.n else np.zeros(0, np.int64)
            pc = np.asarray(feedback.predicted_class).copy()
            cf = np.asarray(feedback.confidence).copy()
            ee = None if feedback.error_estimate is None else np.asarray(feedback.error_estimate).copy()
            pc[sig], cf[sig] = pool.cls[pick], pool.conf[pick]
            if cont:
                ee[sig] = pool.err[pick]
            out.append(Feedback(g, pc, cf, ee))
        return out

    def constant(self, bonuses: list[np.ndarray], masks: list[np.ndarray]) -> list[np.ndarray]:
        mean = self._running_mean()
        return [np.where(m, mean, 0.0).astype(np.float32) for m in masks]

    def _centring_mean(self, bonuses: list[np.ndarray], masks: list[np.ndarray], cfg) -> np.ndarray:
        """The mean this episode's bonus is centred by (this episode included): the committed rule's
        cumulative mean over every decoded step, or the online rule's over the window's online steps'
        own labels (decoded ones for the controls built from them)."""
        if cfg.online_centring == "all_steps":
            return self._running_mean()
        if cfg.labels in ("decoded", "constant", "constant_matched", "episode_mean"):
            return self.decoded_window.mean()  # observed before the control: this episode is in
        return self.own_window.add(*_masked_sum(bonuses, masks))  # shuffled draws, oracle, inverted

    def centre(self, bonuses: list[np.ndarray], masks: list[np.ndarray], cfg):
        # centred by a mean that includes this episode: the mean of this episode alone would
        # remove its own label, i.e. its information
        mean = self._centring_mean(bonuses, masks, cfg)
        if cfg.labels == "constant":  # the running mean minus itself: exactly 0, not a float32 residue
            return [np.zeros_like(b) for b in bonuses], mean
        return centre_bonus(bonuses, masks, mean)

    def constant_matched(self, bonuses: list[np.ndarray], masks: list[np.ndarray], cfg):
        """(every signal-carrying step at the decoded arm's mean bonus over the window, the centring
        mean): the decoded bonuses centred as decoded feedback would be, averaged over the last
        ``window_episodes`` online episodes (this one included)."""
        mean = self._centring_mean(bonuses, masks, cfg) if cfg.centre else np.zeros(len(QUANTITIES))
        centred, _ = centre_bonus(bonuses, masks, mean)
        value = self.matched_window.add(*_masked_sum(centred, masks))
        return [np.where(m, value, 0.0).astype(np.float32) for m in masks], mean

    def state_dict(self) -> dict:
        return {**self.all.state_dict(), "bonus_sum": self.bonus_sum.copy(), "bonus_count": self.bonus_count.copy(),
                "window_episodes": self.window_episodes, "online": self.online.state_dict(),
                "online_sizes": list(self.online_sizes), "decoded_window": self.decoded_window.state(),
                "own_window": self.own_window.state(), "matched_window": self.matched_window.state()}

    def load_state_dict(self, d: dict) -> None:
        self.__init__(int(d.get("window_episodes", self.window_episodes)))
        self.all.load(d)
        self.bonus_sum = np.asarray(d["bonus_sum"], np.float64).copy()
        self.bonus_count = np.asarray(d["bonus_count"], np.int64).copy()
        if "online" in d:  # checkpoints before the online pool (issue 36) have none
            self.online.load(d["online"])
            self.online_sizes.extend(int(k) for k in d["online_sizes"])
            for k in ("decoded_window", "own_window", "matched_window"):
                getattr(self, k).load(d[k])
