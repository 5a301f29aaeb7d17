"""What the scikit-learn decoders share (``mlp``, ``lda``): fitting, calibrated confidence, the fast
decode path and the artifact. A decoder names its pipeline in ``_estimator``; everything else is here.

Confidence: the classifier's probabilities are calibrated by temperature
scaling (scikit-learn's ``CalibratedClassifierCV(method="temperature")``) on
a held-out group of participants/episodes, so "confidence 0.8" means right
about 80 % of the time on unseen people; the argmax class is unchanged. For
the regressor, confidence is 1 - held-out mean absolute error (one number
per model; the learner derives its own from the error estimate).

Inputs: features of ``feature_spec``, normalised per session by
``normaliser`` (data/features.py; recorded in the artifact). A decoder with
a session normaliser decodes feature vectors its caller normalised with the
session's running statistics (crossfit, decoder node); a raw window alone
cannot be normalised, so ``decode(window)`` refuses it.

Classes are balanced by oversampling in ``fit`` (active sessions are mostly
"not optimal"); otherwise an MLP learns the majority class.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import warnings
from pathlib import Path

import numpy as np
import scipy
import sklearn
from sklearn.calibration import CalibratedClassifierCV
from sklearn.exceptions import ConvergenceWarning
from sklearn.frozen import FrozenEstimator
from sklearn.model_selection import GroupShuffleSplit

from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.data.features import DEFAULT_SPEC, NO_NORMALISER, FeatureSpec, NormaliserSpec, compute_features
from neuroloop_nodes.decoders.artifact import ArtifactError, dump_models, load_models, model_path
from neuroloop_nodes.decoders.fastpath import compile_model
from neuroloop_nodes.decoders.protocol import DecodeResult
from neuroloop_nodes.types import Granularity

ARTIFACT_VERSION = 2  # 2: the model in <base>.skops (decoders/artifact.py), not a joblib pickle


def _balance(X, y, groups, rng):
    classes, counts = np.unique(y, return_counts=True)
    if len(classes) < 2 or counts.min() == counts.max():
        return X, y, groups
    idx = np.concatenate([rng.choice(np.flatnonzero(y == c), counts.max(), replace=True) for c in classes])
    return X[idx], y[idx], (groups[idx] if groups is not None else None)


def _own_montage(meta: dict) -> FeatureSpec | None:
    """The artifact's own feature spec when only its channels differ from ours: a decoder trained on
    another montage (a lab's recordings) computes this build's features over its own channels."""
    try:
        spec = FeatureSpec.from_dict(meta["feature_spec"])
    except (KeyError, TypeError, ValueError):
        return None
    same = dataclasses.replace(spec, channels=DEFAULT_SPEC.channels) == DEFAULT_SPEC
    return spec if same and spec.channels and spec.spec_id == meta.get("feature_spec_id") else None


def read_checked_meta(path: str | Path, feature_spec: FeatureSpec | None = None) -> tuple[Path, Path, dict]:
    """(<base>.json, <base>.skops, metadata) of an artifact whose metadata exists and whose features
    are ``feature_spec``'s (default: ours); ArtifactError names the file and field otherwise."""
    path = Path(path).with_suffix("")
    meta_path = path.with_suffix(".json")
    if not meta_path.exists():
        raise ArtifactError(f"decoder artifact file missing: {meta_path}")
    meta = json.loads(meta_path.read_text())
    expect = feature_spec or _own_montage(meta) or DEFAULT_SPEC
    got = meta.get("feature_spec_id")
    if got != expect.spec_id:
        raise ArtifactError(
            f"{meta_path}: field 'feature_spec_id' is {got!r} but this build computes features "
            f"{expect.spec_id!r} ({expect.to_dict()}); retrain the decoder for this feature spec")
    return meta_path, model_path(path), meta


# The fitting settings every scikit-learn decoder's config has (LDAConfig, MLPConfig), written once.
BALANCE_CLASSES = True  # weight the classes equally in the fit
CALIBRATE = True  # calibrate the confidences on a held-out part of the training data
CALIBRATION_FRACTION = 0.2  # the held-out part, by group


def check_fitting(cfg) -> None:
    """The shared fitting settings' checks (a ConfigError naming the parameter)."""
    if not 0 < cfg.calibration_fraction < 0.5:
        raise ConfigError("parameter 'calibration_fraction' must be in (0, 0.5)")


class SklearnDecoder:
    """A scikit-learn decoder for one granularity; ``decode`` works one window at a time."""

    requires_artifact = True  # must be trained: the decoder node needs an artifact or a train_dataset

    def __init__(self, granularity: Granularity | str = Granularity.BINARY, config: ConfigSection | None = None,
                 feature_spec: FeatureSpec = DEFAULT_SPEC, normaliser: NormaliserSpec = NO_NORMALISER):
        self.granularity = Granularity(granularity)
        self.normaliser = normaliser
        self.config = config or self.config_class()
        self.feature_spec = feature_spec
        self.model = None
        self.regression_confidence = float("nan")
        self.metrics: dict = {}
        self.trained_on: list[str] = []
        self._fast = (None, None)  # (model it was compiled from, numpy forward or None)

    @property
    def input_spec_id(self) -> str:
        """What the model's input means: the feature spec, plus the normaliser if any."""
        fs = self.feature_spec.spec_id
        return fs if self.normaliser.method == "none" else f"{fs}+{self.normaliser.spec_id}"

    @property
    def n_classes(self) -> int:
        return self.granularity.n_classes

    # ------------------------------------------------------------------ training
    def _estimator(self):
        raise NotImplementedError(f"{type(self).__name__} names its scikit-learn pipeline in _estimator")

    def fit(self, features: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> "SklearnDecoder":
        """Train on features (N, 48) and labels (N,); groups (participant or episode) keep the
        calibration split free of overlapping windows of the training split."""
        X = np.asarray(features, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.feature_spec.n_features:
            raise ValueError(f"features must have shape (N, {self.feature_spec.n_features}), got {X.shape}")
        y = np.asarray(y)
        ok = np.isfinite(y.astype(np.float64))
        X, y = X[ok], y[ok]
        groups = None if groups is None else np.asarray(groups)[ok]
        rng = np.random.default_rng(self.config.seed)
        cal = None
        if groups is not None and len(np.unique(groups)) >= 3:
            split = GroupShuffleSplit(n_splits=1, test_size=self.config.calibration_fraction,
                                      random_state=self.config.seed)
            tr, cal = next(split.split(X, y, groups))
            if self.granularity is not Granularity.CONTINUOUS and len(np.unique(y[tr])) < len(np.unique(y)):
                tr, cal = np.arange(len(y)), None  # the held-out groups took a class away: no temperature scaling
        else:
            tr = np.arange(len(y))
        is_clf = self.granularity is not Granularity.CONTINUOUS
        if is_clf:
            y = y.astype(np.int64)
            bad = (y < 0) | (y >= self.n_classes)
            if bad.any():
                raise ValueError(f"{self.granularity.value} labels must be in 0..{self.n_classes - 1}, "
                                 f"got {sorted(set(y[bad].tolist()))}")
        else:
            y = y.astype(np.float64)
        Xtr, ytr = X[tr], y[tr]
        if is_clf and self.config.balance_classes:
            Xtr, ytr, _ = _balance(Xtr, ytr, None, rng)
        est = self._estimator()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            est.fit(Xtr, ytr)
        if is_clf and len(np.unique(ytr)) < self.n_classes:
            raise ValueError(f"training data holds classes {sorted(np.unique(ytr).tolist())} only; "
                             f"a {self.granularity.value} decoder needs all of 0..{self.n_classes - 1}")
        # temperature scaling needs every class in the held-out split; otherwise keep raw probabilities
        if is_clf and self.config.calibrate and cal is not None and len(np.unique(y[cal])) == self.n_classes:
            calib = CalibratedClassifierCV(FrozenEstimator(est), method="temperature")
            calib.fit(X[cal], y[cal])
            self.model = calib
        else:
            self.model = est
        if not is_clf:
            ref = cal if cal is not None else tr
            pred = np.clip(est.predict(X[ref]), 0, 1)
            self.regression_confidence = float(np.clip(1.0 - np.mean(np.abs(pred - y[ref])), 0.0, 1.0))
        return self

    # ------------------------------------------------------------------ decoding
    def _features(self, x: np.ndarray) -> np.ndarray:
        """(N, 48) from windows (N, samples, channels) or features (N, 48)."""
        x = np.asarray(x, dtype=np.float64)
        spec = self.feature_spec
        if x.ndim == 3:
            if self.normaliser.method != "none":
                raise ValueError(f"this decoder takes features normalised per session ({self.normaliser.to_dict()}); "
                                 "normalise with data.features.SessionNormaliser and pass features (N, "
                                 f"{spec.n_features}), not raw windows")
            return compute_features(x, spec)
        if x.ndim == 2 and x.shape[1] == spec.n_features:
            if not np.all(np.isfinite(x)):
                raise ValueError("feature vector contains NaN/inf")
            return x
        raise ValueError(f"expected windows (N, {spec.window_samples}, {len(spec.channels)}) or features "
                         f"(N, {spec.n_features}), got shape {x.shape}")

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_fast"] = (None, None)  # closures do not pickle; recompiled on first use
        return state

    @property
    def forward(self):
        """The model as numpy operations (decoders/fastpath.py), checked against it once; None: use
        scikit-learn. Compiled lazily so that a model assigned after fit or load is the one used."""
        if getattr(self, "_fast", (None, None))[0] is not self.model:
            f = compile_model(self.model, self.feature_spec.n_features, self.granularity is not Granularity.CONTINUOUS)
            self._fast = (self.model, f)
        return self._fast[1]

    def decode_batch(self, x: np.ndarray):
        """Windows (N, 21, 8) or features (N, 48) -> (classes, confidence, probabilities, error_estimate)."""
        if self.model is None:
            raise RuntimeError("decoder is not trained; call fit() or load an artifact")
        X = self._features(x)
        n = X.shape[0]
        fast = self.forward
        if self.granularity is Granularity.CONTINUOUS:
            err = np.clip(fast(X) if fast else self.model.predict(X), 0.0, 1.0)
            return (np.full(n, -1, np.int64), np.full(n, self.regression_confidence, np.float32),
                    np.zeros((n, 0), np.float32), err.astype(np.float32))
        proba = fast(X) if fast else self.model.predict_proba(X)
        full = np.zeros((n, self.n_classes))
        full[:, np.asarray(self.model.classes_, dtype=np.int64)] = proba
        cls = full.argmax(axis=1).astype(np.int64)
        return cls, full.max(axis=1).astype(np.float32), full.astype(np.float32), np.full(n, np.nan, np.float32)

    def decode(self, x: np.ndarray) -> DecodeResult:
        """One window (21, 8) of raw samples, or one feature vector (48,)."""
        x = np.asarray(x)
        if x.ndim not in (1, 2):
            raise ValueError(f"decode takes one window (samples, channels) or one feature vector, got shape {x.shape}")
        c, conf, p, e = self.decode_batch(x[None])
        return DecodeResult(int(c[0]), float(conf[0]), float(e[0]), p[0])

    # ------------------------------------------------------------------ artifacts
    def describe(self) -> dict:
        """What the model is, as JSON (the artifact's .json, and a bundle member's entry)."""

        return {
            "artifact_version": ARTIFACT_VERSION,
            "decoder": self.name,
            "granularity": self.granularity.value,
            "config": self.config.to_dict(),
            "feature_spec": self.feature_spec.to_dict(),
            "feature_spec_id": self.feature_spec.spec_id,
            "normaliser": self.normaliser.to_dict(),
            "input_spec_id": self.input_spec_id,
            "metrics": self.metrics,
            "trained_on": self.trained_on,
            "versions": {"python": platform.python_version(), "numpy": np.__version__,
                         "scikit-learn": sklearn.__version__, "scipy": scipy.__version__},
        }

    def model_parts(self) -> dict:
        """The fitted parts, for skops: the estimator and a float."""
        return {"model": self.model, "regression_confidence": float(self.regression_confidence)}

    @classmethod
    def from_parts(cls, meta: dict, parts: dict, where: str = "") -> "SklearnDecoder":
        """The decoder that ``describe()`` and ``model_parts()`` describe."""
        try:
            norm = NormaliserSpec.from_dict(meta.get("normaliser"))
        except ValueError as exc:
            raise ArtifactError(f"{where}: field 'normaliser': {exc}") from None
        dec = cls(meta["granularity"], cls.config_class.from_dict(meta["config"]), FeatureSpec.from_dict(meta["feature_spec"]),
                  norm)
        dec.model, dec.regression_confidence = parts["model"], float(parts["regression_confidence"])
        dec.metrics, dec.trained_on = meta.get("metrics", {}), meta.get("trained_on", [])
        return dec

    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """Write <path>.skops (the model, decoders/artifact.py) and <path>.json (config, feature spec,
        metrics, versions); returns the model file."""
        if self.model is None:
            raise RuntimeError("cannot save an untrained decoder")
        path = Path(path).with_suffix("")
        path.parent.mkdir(parents=True, exist_ok=True)
        dump_models(self.model_parts(), model_path(path))
        meta = self.describe()
        meta.update(extra or {})
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=str))
        return model_path(path)

    @classmethod
    def load(cls, path: str | Path, feature_spec: FeatureSpec | None = None) -> "SklearnDecoder":
        """Load an artifact; refuse it if its feature spec differs from ``feature_spec`` (default: ours)."""
        meta_path, mpath, meta = read_checked_meta(path, feature_spec)
        if meta.get("versions", {}).get("scikit-learn") != sklearn.__version__:
            warnings.warn(f"{meta_path}: trained with scikit-learn {meta.get('versions', {}).get('scikit-learn')}, "
                          f"running {sklearn.__version__}", stacklevel=2)
        return cls.from_parts(meta, load_models(mpath), str(meta_path))
