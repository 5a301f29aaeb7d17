#!/usr/bin/env python3
"""Issue 41 item 2 (stronger models where they pay): leave-one-participant-out binary macro-F1 of the
crossfit shrinkage LDA against gradient boosting and against LDA on each window beside the 3 before it
in its episode (causal lags, as decoders/sequence.py reads online windows), on one dataset's passive
sessions. Prints pooled and worst-participant macro-F1 and each model's fitting time.

    .venv/bin/python docs/results/decoders/loso_models.py DATASET [--models lda,lda_lag3,hgb]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.metrics import f1_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders.evaluation import dataset_windows

MODELS = {
    "lda": lambda: make_pipeline(StandardScaler(), LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")),
    "hgb": lambda: HistGradientBoostingClassifier(max_iter=200, learning_rate=0.05, class_weight="balanced",
                                                  random_state=0),
}


def with_lags(x: np.ndarray, episode_key: np.ndarray, lags: int) -> np.ndarray:
    """Each row beside the rows `lags` windows before it in its episode (the earliest one repeated
    where the episode has fewer): only what a live decoder has seen."""
    cols, prev = [x], x
    for lag in range(1, lags + 1):
        z = prev.copy()
        j = np.arange(len(x)) - lag
        ok = (j >= 0) & (episode_key[np.maximum(j, 0)] == episode_key)
        z[ok] = x[j[ok]]
        cols.append(z)
        prev = z
    return np.hstack(cols)


def lopo(make, x, y, groups):
    pred, worst = np.zeros_like(y), 1.0
    for p in np.unique(groups):
        te = groups == p
        pred[te] = make().fit(x[~te], y[~te]).predict(x[te])
        worst = min(worst, f1_score(y[te], pred[te], average="macro"))
    return f1_score(y, pred, average="macro"), worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--models", default="lda,lda_lag3,hgb")
    a = ap.parse_args()
    ws = dataset_windows(load_dataset(a.dataset, task="passive"), stride=5)
    y, groups = ws.labels["binary"].astype(int), np.asarray(ws.participant)
    key = np.array([f"{s}|{e}" for s, e in zip(ws.session, ws.episode)])
    print(f"{len(y)} windows, {len(np.unique(groups))} participants, class counts {np.bincount(y).tolist()}")
    for name in a.models.split(","):
        base, _, lag = name.partition("_lag")
        x = with_lags(ws.features, key, int(lag)) if lag else ws.features
        t = time.process_time()
        pooled, worst = lopo(MODELS[base], x, y, groups)
        print(f"{name}: pooled macro-F1 {pooled:.3f}, worst participant {worst:.3f}, "
              f"{time.process_time() - t:.0f} CPU-s for {len(np.unique(groups))} fits", flush=True)


if __name__ == "__main__":
    main()
