"""Grouped cross-validation and metrics for the decoders.

Overlapping windows of one participant (or one episode) are nearly copies of
each other, so a random split leaks. We split by group: leave one
participant out ("lopo": ``LeaveOneGroupOut`` over participant ids) or by
episode ("episode": ``GroupKFold`` over session+episode). Metrics are
computed on the pooled out-of-fold predictions and per fold.
Classifiers: macro F1 (the headline number, for binary and ternary alike),
F1 of class 1 for binary, balanced accuracy, accuracy. Regressor: R2, MAE.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.metrics import balanced_accuracy_score, f1_score, mean_absolute_error, r2_score
from sklearn.model_selection import GroupKFold, LeaveOneGroupOut
from tqdm.auto import tqdm

from neuroloop_nodes.data.features import DEFAULT_NORMALISER, DEFAULT_SPEC, NormaliserSpec, WindowSet, make_windows, normalise_session
from neuroloop_nodes.data.loader import Dataset
from neuroloop_nodes.decoders.registry import create
from neuroloop_nodes.defaults import DECODER, WINDOW_STRIDE_SAMPLES
from neuroloop_nodes.types import Granularity


def dataset_windows(dataset: Dataset, stride: int = WINDOW_STRIDE_SAMPLES, labelled_only: bool = True,
                    normaliser: NormaliserSpec = DEFAULT_NORMALISER) -> WindowSet:
    """All windows of a loaded dataset (never crossing a session), with labels of their last sample.

    Features are normalised per session by ``normaliser`` (label-free, causal; default on) over
    ALL of the session's windows in time order, before unlabelled ones are dropped, as live.
    """
    parts = []
    for s in dataset.sessions:
        ws = make_windows(s.times, s.values, stride=stride, sample_labels=s.sample_labels,
                          sample_episode=s.sample_episode, participant=s.participant, condition=s.condition,
                          session=s.key)
        if len(ws):
            ws.features = normalise_session(ws.features, ws.end_time, normaliser)
        if labelled_only and len(ws):
            ws = ws.subset(np.isfinite(ws.labels["binary"]))
        parts.append(ws)
    ws = WindowSet.concat(parts)
    if len(ws) and Granularity.CONTINUOUS.value in ws.labels:
        # min-max normalise the continuous labels over the dataset (docs/design.md)
        c = ws.labels["continuous"]
        lo, hi = np.nanmin(c), np.nanmax(c)
        ws.labels["continuous"] = (c - lo) / (hi - lo if hi > lo else 1.0)
    return ws


def metrics(granularity: Granularity, y_true: np.ndarray, y_pred: np.ndarray) -> dict:
    g = Granularity(granularity)
    if g is Granularity.CONTINUOUS:
        return {"r2": float(r2_score(y_true, y_pred)), "mae": float(mean_absolute_error(y_true, y_pred)),
                "n": int(len(y_true))}
    y_true, y_pred = np.asarray(y_true, np.int64), np.asarray(y_pred, np.int64)
    labels = list(range(g.n_classes))
    out = {"f1_macro": float(f1_score(y_true, y_pred, labels=labels, average="macro", zero_division=0)),
           "balanced_accuracy": float(balanced_accuracy_score(y_true, y_pred)),
           "accuracy": float(np.mean(y_true == y_pred)), "n": int(len(y_true)),
           "chance_f1_macro": _chance_f1(y_true, g.n_classes)}
    if g is Granularity.BINARY:
        out["f1_class1"] = float(f1_score(y_true, y_pred, pos_label=1, zero_division=0))
    return out


def _chance_f1(y: np.ndarray, k: int) -> float:
    """Expected macro F1 of a uniform random guesser, for reference."""
    f = []
    for c in range(k):
        p = np.mean(y == c)
        f.append(0.0 if p == 0 else 2 * p * (1 / k) / (p + 1 / k))
    return float(np.mean(f))


@dataclass
class CVResult:
    granularity: Granularity
    scheme: str
    pooled: dict
    folds: list[dict] = field(default_factory=list)
    oof_pred: np.ndarray | None = None

    def fold_mean(self, key: str) -> float:
        v = [f[key] for f in self.folds if key in f]
        return float(np.mean(v)) if v else float("nan")


def cross_validate(ws: WindowSet, granularity: Granularity | str, scheme: str = "lopo", decoder: str = DECODER,
                   n_splits: int = 5, progress: bool = False, **decoder_kwargs) -> CVResult:
    """Grouped CV of a registered decoder on labelled windows."""

    g = Granularity(granularity)
    y = ws.labels[g.value]
    ok = np.isfinite(y)
    ws, y = ws.subset(ok), y[ok]
    if scheme == "lopo":
        groups = ws.participant.astype(str)
        splitter = LeaveOneGroupOut()
    elif scheme == "loso":  # leave one session (recording) out
        groups = ws.session.astype(str)
        splitter = LeaveOneGroupOut()
    elif scheme == "episode":
        groups = np.char.add(ws.session.astype(str), np.char.add("#", ws.episode.astype(str)))
        splitter = GroupKFold(n_splits=min(n_splits, len(np.unique(groups))))
    else:
        raise ValueError(f"scheme must be 'lopo', 'loso' or 'episode', got {scheme!r}")
    if ws.spec != DEFAULT_SPEC:  # another montage's windows (a lab's recordings): its channels
        decoder_kwargs.setdefault("feature_spec", ws.spec)
    if len(np.unique(groups)) < 2:
        raise ValueError(f"{scheme} cross-validation needs at least 2 groups, got {len(np.unique(groups))}")
    oof = np.full(len(y), np.nan)
    folds = []
    splits = list(splitter.split(ws.features, y, groups))
    for tr, te in tqdm(splits, desc=f"{g.value} {scheme} CV", disable=not progress, leave=False):
        dec = create(decoder, granularity=g, **decoder_kwargs)
        dec.fit(ws.features[tr], y[tr], groups=groups[tr])
        cls, _, _, err = dec.decode_batch(ws.features[te])
        pred = err if g is Granularity.CONTINUOUS else cls
        oof[te] = pred
        m = metrics(g, y[te], pred) if (g is Granularity.CONTINUOUS and len(te) > 1) or g is not Granularity.CONTINUOUS else {}
        m["group"] = str(np.unique(groups[te])[0]) if scheme in ("lopo", "loso") else f"fold{len(folds)}"
        folds.append(m)
    return CVResult(g, scheme, metrics(g, y, oof), folds, oof)
