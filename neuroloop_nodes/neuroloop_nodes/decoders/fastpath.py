"""A fitted scikit-learn decoder model as a few numpy operations, for one-window decoding.

Why by hand: scikit-learn's ``predict_proba`` validates its input, dispatches
through the array API and (for calibrated models) re-derives logits on every
call; for one 48-feature window that overhead is 1-3 ms while the arithmetic
(three small matrix products) is a few microseconds. No library compiles a
fitted pipeline for single-row latency without a new heavy dependency
(ONNX runtime via skl2onnx would be one), so this covers the models our
decoders build and nothing else:

- ``Pipeline(StandardScaler, MLPClassifier | MLPRegressor |
  LinearDiscriminantAnalysis | Ridge/RidgeCV)``;
- that pipeline inside ``CalibratedClassifierCV(FrozenEstimator(...),
  method="temperature")`` with one calibrated classifier (what ``fit`` makes).

``compile_model`` checks the compiled function against the model's own
``predict_proba`` / ``predict`` on probe inputs and returns None (the caller
keeps scikit-learn) for anything else or any disagreement above 1e-9, so a
scikit-learn upgrade that changes a formula cannot silently change decodes.
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

_EPS_LOGIT = 1e-12  # sklearn.calibration._convert_to_logits' eps
TOLERANCE = 1e-9


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    np.exp(z, out=z)
    z /= z.sum(axis=1, keepdims=True)
    return z


def _binary(p: np.ndarray) -> np.ndarray:
    return np.stack([1.0 - p, p], axis=1)


def _proba_logits(v: np.ndarray) -> np.ndarray:
    """scikit-learn's rule: values that look like probabilities become log-probabilities."""
    if v.min() >= 0 and v.max() <= 1 and (np.abs(v.sum(axis=1) - 1.0) <= 1e-8 + 1e-5).all():  # np.isclose's rule
        return np.log(v + _EPS_LOGIT)
    return v


def _layers(model):
    """(layers [(W, b), ...] with relu between them, head) of Pipeline(StandardScaler, final), else None.

    The scaler is folded into the first layer (one operation fewer per call). Heads:
    'logistic' / 'softmax' (MLP classifier outputs), 'identity' (regressors), 'decision' (LDA).
    """
    # scikit-learn only when a model is fitted or evaluated
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    from sklearn.linear_model import Ridge, RidgeCV
    from sklearn.neural_network import MLPClassifier, MLPRegressor
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    if not isinstance(model, Pipeline) or len(model.steps) != 2 or not isinstance(model.steps[0][1], StandardScaler):
        return None
    sc, step = model.steps[0][1], model.steps[1][1]
    if isinstance(step, (MLPClassifier, MLPRegressor)):
        if step.activation != "relu":
            return None
        layers = [(np.array(w, float), np.array(b, float)) for w, b in zip(step.coefs_, step.intercepts_)]  # copies
        head = step.out_activation_
        if head not in (("identity",) if isinstance(step, MLPRegressor) else ("logistic", "softmax")):
            return None
    elif isinstance(step, LinearDiscriminantAnalysis):
        layers, head = [(np.asarray(step.coef_, float).T, np.asarray(step.intercept_, float))], "decision"
    elif isinstance(step, (Ridge, RidgeCV)) and np.ndim(step.coef_) == 1:
        coef, icpt = np.asarray(step.coef_, float), np.atleast_1d(np.asarray(step.intercept_, float))
        layers, head = [(coef[:, None], icpt)], "identity"
    else:
        return None
    W, b = layers[0]
    mean = np.asarray(sc.mean_, float) if sc.with_mean else np.zeros(W.shape[0])
    scale = np.asarray(sc.scale_, float) if sc.with_std else np.ones(W.shape[0])
    layers[0] = (W / scale[:, None], b - (mean / scale) @ W)
    return layers, head


def _affine(layers):
    def f(x):
        for W, b in layers[:-1]:
            x = x @ W
            x += b
            np.maximum(x, 0.0, out=x)
        W, b = layers[-1]
        return x @ W + b
    return f


def _classifier(model):
    """X -> probabilities (N, K) for a supported classifier pipeline, bare or temperature-calibrated."""
    # scikit-learn only when a model is fitted or evaluated
    from sklearn.calibration import CalibratedClassifierCV

    beta = None
    if isinstance(model, CalibratedClassifierCV):
        if model.method != "temperature" or len(model.calibrated_classifiers_) != 1 \
                or len(model.calibrated_classifiers_[0].calibrators) != 1:
            return None
        cc = model.calibrated_classifiers_[0]
        beta = float(cc.calibrators[0].beta_)
        model = getattr(cc.estimator, "estimator", cc.estimator)  # FrozenEstimator holds the fitted pipeline
    lh = _layers(model)
    if lh is None or lh[1] == "identity":
        return None
    f, head = _affine(lh[0]), lh[1]
    if beta is None:  # the bare model's predict_proba
        if head == "softmax":
            return lambda x: _softmax(f(x))
        if head == "logistic" or lh[0][-1][0].shape[1] == 1:  # LDA's binary proba: logistic of its decision
            return lambda x: _binary(expit(f(x).ravel()))
        return lambda x: _softmax(f(x))
    # Temperature scaling of scikit-learn's response: decision_function where the model has one
    # (LDA), else predict_proba, whose values it turns into logits log(p + eps).
    if head == "logistic":
        def proba(x):
            p = expit(f(x).ravel())
            return _binary(expit(beta * (np.log(p + _EPS_LOGIT) - np.log((1.0 - p) + _EPS_LOGIT))))
        return proba
    if head == "softmax":
        return lambda x: _softmax(beta * np.log(_softmax(f(x)) + _EPS_LOGIT))

    def proba_lda(x):
        d = f(x)
        if d.shape[1] == 1:
            return _binary(expit(2.0 * beta * d.ravel()))  # softmax of the logits (-d, d)
        return _softmax(beta * _proba_logits(d))
    return proba_lda


def _regressor(model):
    lh = _layers(model)
    if lh is None or lh[1] != "identity":
        return None
    f = _affine(lh[0])
    return lambda x: f(x).ravel()


def compile_model(model, n_features: int, is_classifier: bool, probe: np.ndarray | None = None):
    """A numpy function X (N, n_features) -> probabilities (N, K) or predictions (N,), or None.

    The function is checked against the model on ``probe`` (default: 256 seeded rows spread
    like the training features, well beyond them too) and refused above ``TOLERANCE``.
    """
    try:
        f = _classifier(model) if is_classifier else _regressor(model)
    except (AttributeError, ValueError, TypeError):  # a model of another shape: keep scikit-learn
        return None
    if f is None:
        return None
    if probe is None:
        probe = _default_probe(model, n_features)
    try:
        ours = f(np.array(probe, float))
        ref = model.predict_proba(probe) if is_classifier else model.predict(probe)
    except Exception:  # noqa: BLE001 - any failure means: keep scikit-learn
        return None
    if ours.shape != np.shape(ref) or not np.allclose(ours, ref, rtol=0.0, atol=TOLERANCE):
        return None
    return f


def _default_probe(model, n_features: int) -> np.ndarray:
    # scikit-learn only when a model is fitted or evaluated
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.preprocessing import StandardScaler

    est = model
    if isinstance(est, CalibratedClassifierCV) and est.calibrated_classifiers_:
        est = est.calibrated_classifiers_[0].estimator
        est = getattr(est, "estimator", est)
    z = np.random.default_rng(0).normal(scale=2.0, size=(256, n_features))
    for _, step in getattr(est, "steps", []):
        if isinstance(step, StandardScaler) and step.with_std:
            return z * step.scale_ + (step.mean_ if step.with_mean else 0.0)
    return z
