"""What a run applied: the injection's summary (``injection_summary``), the learner's running tally
of every bonus and the labels' accuracy (``SignalTally``, TensorBoard) and of the online steps'
(``AppliedTally``, ``applied.json``), kept apart from how a bonus is made (``agent/augmentation.py``,
``agent/online_controls.py``)."""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.agent.augmentation import QUANTITIES, PreparedDemo
from neuroloop_nodes.defaults import LABELS
from neuroloop_nodes.types import Granularity

__all__ = ["AppliedTally", "SignalTally", "count_class_hits", "injection_summary"]


def injection_summary(prepared: list[PreparedDemo], cfg) -> dict:
    """What a run injected: per-step balanced accuracy of the labels it injected
    (after the label control) against the demonstrations' true labels, and the mean
    bonus it applied per quantity used (over the signal-carrying steps).

    ``constant`` gives every step the same signal, which tells no class from another:
    balanced accuracy 0.5 by definition. NaN where there is no signal or no truth.
    """
    out = {"condition": cfg.condition, "labels": cfg.labels, "steps": int(sum(p.episode.n_steps for p in prepared))}
    cols = [q for q, u in zip(QUANTITIES, (cfg.uses_reward, cfg.uses_priority, cfg.uses_q_column)) if u]
    for j, q in enumerate(QUANTITIES):
        if q in cols:
            num = sum(float((p.bonus[:, j].astype(np.float64) * p.mask[:, j]).sum()) for p in prepared)
            den = sum(int(p.mask[:, j].sum()) for p in prepared)
            out[f"mean_bonus_{'bc' if (q == 'q' and cfg.condition == 'bc') else q}"] = num / den if den else float("nan")
    means = [v for k, v in out.items() if k.startswith("mean_bonus_")]
    out["mean_bonus"] = float(np.mean(means)) if means else 0.0
    out["label_balanced_accuracy"] = float("nan")
    if not cols:
        return out
    tally = SignalTally()  # the same counting as the learner's running tally
    for p in prepared:
        tally.observe(p)
    if tally.totals.sum():
        # constant: one signal for every step tells no class from another
        out["label_balanced_accuracy"] = 0.5 if cfg.labels == "constant" else tally.balanced_accuracy
    return out


def count_class_hits(y_true: np.ndarray, y_pred: np.ndarray, hits: np.ndarray, totals: np.ndarray) -> None:
    """Add per true class k (0-2) the steps of class k (``totals``) and those decoded as k (``hits``):
    balanced accuracy is then the mean of hits / totals over the classes seen."""
    for k in range(3):
        sel = y_true == k
        totals[k] += int(sel.sum())
        hits[k] += int((y_pred[sel] == k).sum())


class SignalTally:
    """What the learner has applied so far (TensorBoard's neural scalars): the mean bonus over the
    signal-carrying entries, and the balanced accuracy of the labels applied against the steps'
    true labels, where an episode carries them (demonstrations; a simulated participant's online
    episodes). The constant control applies no labels and adds no counts. Travels in checkpoints."""

    def __init__(self) -> None:
        self.bonus_sum, self.bonus_n = 0.0, 0
        self.hits, self.totals = np.zeros(3, np.int64), np.zeros(3, np.int64)

    def observe(self, p: PreparedDemo, labels: str = LABELS) -> None:
        self.bonus_sum += float((p.bonus.astype(np.float64) * p.mask).sum())
        self.bonus_n += int(p.mask.sum())
        fb, ep = p.feedback, p.episode
        if fb is None or labels == "constant":
            return
        g = Granularity(fb.granularity)
        if g is Granularity.CONTINUOUS or g.value not in ep.labels:
            return
        pc = np.asarray(fb.predicted_class)
        sig = pc >= 0
        count_class_hits(np.asarray(ep.labels[g.value])[sig], pc[sig], self.hits, self.totals)

    @property
    def mean_bonus(self) -> float:
        return self.bonus_sum / self.bonus_n if self.bonus_n else 0.0

    @property
    def balanced_accuracy(self) -> float:
        seen = self.totals > 0
        return float(np.mean(self.hits[seen] / self.totals[seen])) if seen.any() else float("nan")

    def state_dict(self) -> dict:
        return {"bonus_sum": self.bonus_sum, "bonus_n": self.bonus_n, "hits": self.hits.copy(), "totals": self.totals.copy()}

    def load_state_dict(self, d: dict) -> None:
        self.bonus_sum, self.bonus_n = float(d["bonus_sum"]), int(d["bonus_n"])
        self.hits, self.totals = np.asarray(d["hits"], np.int64).copy(), np.asarray(d["totals"], np.int64).copy()


class AppliedTally:
    """What the learner applied to online steps (``applied.json``, the sweep tables' online columns):
    the mean and SD of the bonus b over the online signal-carrying entries (b itself: beta does not
    scale b but the whole target or priority, (y + b) * beta, agent/augmentation.py), and how well the labels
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
