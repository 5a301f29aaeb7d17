"""Sequence decoding (registered as "sequence"): a window's estimate uses the windows before it.

Why (issue 41): the response to one robot step spreads over several windows, and consecutive
windows of an episode overlap in what they saw; a window decoded alone throws that away. This
decoder reads each window's features beside those of the ``lags`` windows before it in the same
episode (a window with fewer predecessors repeats its own), so it is causal: it waits for no later
window and adds no delay to the credit rule. The model is a ridge regression on the standardised
stacked features (alpha chosen by RidgeCV's leave-one-out on the fitting windows), one per
participant, fitted on that participant's calibration session (``./nl decoders calibrate --lags
3``, sources/calibration.py), and one on everyone for anyone else. Continuous error only.

Measured (benchmarks/bench_online_decoding.py, docs/results/decoders/online.csv, the same held-out
sessions): pooled online window r at the loop's 5-s delay 0.455 against 0.436 for the same
calibration session decoded window by window, and 0.375 for the recorded-session bundle.

Live, ``decode_stream`` keeps the last ``lags`` feature vectors of each (participant, episode)
seen; the decoder node and the in-process loop call it in arrival order.
"""

from __future__ import annotations

import json
from collections import OrderedDict, deque
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.features import DEFAULT_SPEC, NO_NORMALISER, FeatureSpec
from neuroloop_nodes.decoders.artifact import ArtifactError, dump_models, load_models, model_path
from neuroloop_nodes.decoders.registry import register
from neuroloop_nodes.types import DecodeResult, Granularity

__all__ = ["SequenceDecoder", "stack_lags", "fit_ridge"]

MAX_STREAMS = 256  # (participant, episode) histories kept live; older ones are dropped


def stack_lags(x: np.ndarray, episode: np.ndarray, lags: int) -> np.ndarray:
    """Each row's features beside those of the ``lags`` rows before it with the same episode (rows in
    time order); a row with fewer predecessors repeats its own."""
    x = np.asarray(x, np.float64)
    episode = np.asarray(episode)
    cols = [x]
    for j in range(1, lags + 1):
        prev = np.roll(x, j, axis=0)
        same = np.roll(episode, j) == episode
        same[:j] = False
        prev[~same] = x[~same]
        cols.append(prev)
    return np.hstack(cols)


def fit_ridge(x: np.ndarray, y: np.ndarray):
    """Standardised ridge, alpha by leave-one-out over 13 values from 1e-2 to 1e4."""
    # scikit-learn only when a model is fitted
    from sklearn.linear_model import RidgeCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(-2, 4, 13))).fit(x, y)


def _as_linear(model):
    """(weights, intercept) of a StandardScaler + linear-regressor pipeline on raw inputs; None otherwise."""
    steps = getattr(model, "steps", None)
    if not steps or len(steps) != 2 or not hasattr(steps[0][1], "scale_") or not hasattr(steps[1][1], "coef_"):
        return None
    scaler, reg = steps[0][1], steps[1][1]
    scale = np.where(scaler.scale_ > 0, scaler.scale_, 1.0)
    w = np.asarray(reg.coef_, np.float64) / scale
    return w, float(reg.intercept_ - np.dot(w, scaler.mean_))


@register("sequence")
class SequenceDecoder:
    name = "sequence"
    requires_artifact = True  # fitted from calibration sessions (./nl decoders calibrate --lags K)
    regression_confidence = 0.5

    def __init__(self, granularity: Granularity | str = Granularity.CONTINUOUS, lags: int = 3,
                 members: dict | None = None, everyone=None, feature_spec: FeatureSpec = DEFAULT_SPEC,
                 fitting: str = "watch"):
        self.granularity = Granularity(granularity)
        if self.granularity is not Granularity.CONTINUOUS:
            raise ValueError(f"the sequence decoder decodes the continuous error only, not {self.granularity.value!r}")
        if lags < 0:
            raise ValueError(f"lags must be >= 0, got {lags}")
        self.lags, self.members, self.everyone = int(lags), dict(members or {}), everyone
        self.feature_spec, self.normaliser, self.fitting = feature_spec, NO_NORMALISER, fitting
        self.trained_on = sorted(self.members)
        self._history: OrderedDict = OrderedDict()
        # the fitted pipelines are linear: one dot product per window keeps the node's decode well under a
        # millisecond (scikit-learn's predict spends most of its ~0.8 ms checking its input)
        self._linear = {p: _as_linear(m) for p, m in self.members.items()}
        self._linear_everyone = _as_linear(everyone) if everyone is not None else None

    @property
    def input_spec_id(self) -> str:
        return self.feature_spec.spec_id

    def _predict(self, participants, stacked: np.ndarray) -> np.ndarray:
        if self.everyone is None:
            raise RuntimeError("decoder is not trained; fit it (./nl decoders calibrate --lags K) or load an artifact")
        out = np.empty(len(stacked))
        who = np.asarray([str(p) for p in participants])
        for pid in set(who.tolist()):
            rows = who == pid
            lin, model = self._linear.get(pid, self._linear_everyone), self.members.get(pid, self.everyone)
            out[rows] = stacked[rows] @ lin[0] + lin[1] if lin is not None else model.predict(stacked[rows])
        return np.clip(out, 0.0, 1.0)

    def _result(self, err: np.ndarray):
        n = len(err)
        return (np.full(n, -1, np.int64), np.full(n, self.regression_confidence, np.float32),
                np.zeros((n, 0), np.float32), err.astype(np.float32))

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, np.float64)
        x = x[None] if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[1] != self.feature_spec.n_features:
            raise ValueError(f"features must have shape (N, {self.feature_spec.n_features}), got {x.shape}")
        return x

    def decode_stream(self, x: np.ndarray, participants, episodes):
        """Windows in arrival order, each with its participant and episode: decoded with the windows of its
        episode seen before it (kept here), as ``decode_batch`` returns."""
        x = self._check(x)
        stacked = np.empty((len(x), x.shape[1] * (self.lags + 1)))
        for i, (row, p, e) in enumerate(zip(x, participants, episodes)):
            key = (str(p), int(e))
            h = self._history.pop(key, None)
            h = deque(maxlen=self.lags) if h is None else h
            prev = list(h)[::-1]  # the latest first, as stack_lags orders them
            stacked[i] = np.concatenate([row] + [prev[j] if j < len(prev) else row for j in range(self.lags)])
            if self.lags:
                h.append(row)
            self._history[key] = h
            while len(self._history) > MAX_STREAMS:
                self._history.popitem(last=False)
        return self._result(self._predict(participants, stacked))

    def decode_batch(self, x: np.ndarray):
        """Windows with no known episode: each decoded as an episode's first (its own features repeated)."""
        x = self._check(x)
        return self._result(self._predict(["?"] * len(x), stack_lags(x, np.arange(len(x)), self.lags)))

    def decode(self, x: np.ndarray) -> DecodeResult:
        c, conf, p, e = self.decode_batch(x)
        return DecodeResult(int(c[0]), float(conf[0]), float(e[0]), p[0])

    # ------------------------------------------------------------------ artifacts
    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        path = Path(path).with_suffix("")
        path.parent.mkdir(parents=True, exist_ok=True)
        dump_models({"members": self.members, "everyone": self.everyone}, model_path(path))
        meta = {"decoder": self.name, "granularity": self.granularity.value, "lags": self.lags,
                "fitting": self.fitting, "feature_spec": self.feature_spec.to_dict(),
                "feature_spec_id": self.feature_spec.spec_id, "input_spec_id": self.input_spec_id,
                "participants": sorted(self.members)}
        meta.update(extra or {})
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=str))
        return model_path(path)

    @classmethod
    def load(cls, path: str | Path, feature_spec=None) -> "SequenceDecoder":
        # lazy: decoders.sklearn_decoder loads sklearn and scipy; importing this module does not
        from neuroloop_nodes.decoders.sklearn_decoder import read_checked_meta

        meta_path, mpath, meta = read_checked_meta(path, feature_spec)
        lags = meta.get("lags")
        if not isinstance(lags, int) or lags < 0:
            raise ArtifactError(f"{meta_path}: field 'lags' must be a whole number >= 0, got {lags!r}")
        blob = load_models(mpath)
        if not isinstance(blob, dict) or "everyone" not in blob or not isinstance(blob.get("members"), dict):
            raise ArtifactError(f"{mpath}: expected the models 'members' and 'everyone' of a sequence decoder")
        return cls(meta.get("granularity", "continuous"), lags, blob["members"], blob["everyone"],
                   FeatureSpec.from_dict(meta["feature_spec"]), meta.get("fitting", "watch"))
