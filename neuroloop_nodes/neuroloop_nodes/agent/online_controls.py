"""The label controls' pool for online feedback, where episodes arrive one at a time: every decoded
step seen so far, the online steps' apart (the definitions: agent/augmentation.py's module docstring;
the controls themselves are augmentation.prepare_demonstrations, for demonstrations and online
episodes alike), and the tally of what the learner applied to online steps. Their state travels in
the learner's checkpoints."""

from __future__ import annotations

from collections import deque

import numpy as np

from neuroloop_nodes.agent.augmentation import (QUANTITIES, PreparedDemo, centre_bonus, count_class_hits,
                                                prepare_demonstrations)
from neuroloop_nodes.types import Episode, Feedback, Granularity

__all__ = ["OnlineControls", "AppliedTally"]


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
        if getattr(cfg, "online_centring", "all_steps") == "all_steps":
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


class AppliedTally:
    """What the learner applied to online steps (``applied.json``, the sweep tables' online columns):
    the mean and SD of the bonus over the online signal-carrying entries, and how well the labels
    applied follow the steps' true labels (Pearson r of the applied error estimate against the true
    error for continuous labels, balanced accuracy for classes). ``constant`` and ``constant_matched``
    apply no labels: no agreement. ``episode_mean`` applies its episode's mean decoded error."""

    HIST_EDGES = (-2.0, 2.0, 80)  # the applied bonus's histogram (the report page): 80 bins, the ends clipped in

    def __init__(self) -> None:
        self.episodes = 0  # online episodes that came with feedback
        self.hist = np.zeros(self.HIST_EDGES[2], np.int64)
        self.positive = 0  # entries with a bonus > 0
        self.n, self.sum, self.sumsq = 0, 0.0, 0.0
        self.xy = np.zeros(6, np.float64)  # n, sum x, sum y, sum xx, sum yy, sum xy (x applied, y true error)
        self.hits, self.totals = np.zeros(3, np.int64), np.zeros(3, np.int64)

    def observe(self, p: PreparedDemo, labels: str) -> None:
        self.episodes += 1
        b = p.bonus.astype(np.float64)[p.mask]
        self.n += int(b.size)
        self.sum += float(b.sum())
        self.sumsq += float((b * b).sum())
        self.positive += int((b > 0).sum())
        lo, hi, k = self.HIST_EDGES
        self.hist += np.bincount(np.clip(((b - lo) / (hi - lo) * k).astype(np.int64), 0, k - 1), minlength=k)
        fb, ep = p.feedback, p.episode
        if fb is None or labels in ("constant", "constant_matched"):
            return
        g = Granularity(fb.granularity)
        if g.value not in ep.labels:
            return
        truth = np.asarray(ep.labels[g.value])
        if g is Granularity.CONTINUOUS:
            if fb.error_estimate is None:
                return
            x = np.asarray(fb.error_estimate, np.float64)
            ok = np.isfinite(x) & np.isfinite(truth)
            if labels == "episode_mean" and ok.any():
                x = np.full_like(x, x[ok].mean())
            x, y = x[ok], truth[ok].astype(np.float64)
            self.xy += (x.size, x.sum(), y.sum(), (x * x).sum(), (y * y).sum(), (x * y).sum())
            return
        pc = np.asarray(fb.predicted_class)
        sig = (pc >= 0) & (truth >= 0)
        if labels == "episode_mean" and sig.any():
            pc = np.full_like(pc, np.bincount(pc[sig], minlength=3).argmax())
        count_class_hits(truth[sig], pc[sig], self.hits, self.totals)

    @property
    def mean(self) -> float:
        return self.sum / self.n if self.n else 0.0

    @property
    def sd(self) -> float:
        return float(np.sqrt(max(self.sumsq / self.n - self.mean ** 2, 0.0))) if self.n else 0.0

    @property
    def agreement(self) -> float:
        seen = self.totals > 0
        if seen.any():
            return float(np.mean(self.hits[seen] / self.totals[seen]))
        n, sx, sy, sxx, syy, sxy = self.xy
        if n < 3:
            return float("nan")
        vx, vy = sxx - sx * sx / n, syy - sy * sy / n
        return float((sxy - sx * sy / n) / np.sqrt(vx * vy)) if vx > 1e-12 and vy > 1e-12 else float("nan")

    def summary(self) -> dict:
        a = self.agreement
        return {"feedback_episodes": self.episodes, "online_bonus_entries": self.n, "online_mean_bonus": self.mean, "online_bonus_sd": self.sd,
                "online_label_agreement": None if a != a else a,
                "online_bonus_positive_share": self.positive / self.n if self.n else None,
                "online_bonus_histogram": {"lo": self.HIST_EDGES[0], "hi": self.HIST_EDGES[1],
                                           "counts": self.hist.tolist()}}

    def state_dict(self) -> dict:
        return {"episodes": self.episodes, "hist": self.hist.copy(), "positive": self.positive, "n": self.n, "sum": self.sum, "sumsq": self.sumsq, "xy": self.xy.copy(),
                "hits": self.hits.copy(), "totals": self.totals.copy()}

    def load_state_dict(self, d: dict) -> None:
        self.episodes = int(d.get("episodes", 0))
        if "hist" in d:
            self.hist = np.asarray(d["hist"], np.int64).copy()
            self.positive = int(d["positive"])
        self.n, self.sum, self.sumsq = int(d["n"]), float(d["sum"]), float(d["sumsq"])
        self.xy = np.asarray(d["xy"], np.float64).copy()
        self.hits, self.totals = np.asarray(d["hits"], np.int64).copy(), np.asarray(d["totals"], np.int64).copy()
