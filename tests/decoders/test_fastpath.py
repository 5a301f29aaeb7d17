"""The numpy forward pass (decoders/fastpath.py) gives scikit-learn's numbers, and is refused when it would not."""

import numpy as np
import pytest
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.decoders import fastpath, registry
from neuroloop_nodes.types import Granularity

N_FEATURES = DEFAULT_SPEC.n_features


def _data(granularity: str, n: int = 600, seed: int = 0):
    """Separable-ish features on very different scales (like DSphi vs DSI), labels, and 6 groups."""
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 3 if granularity == "ternary" else 2, n)
    if granularity == "continuous":
        y = rng.uniform(0, 1, n)
    X = rng.normal(size=(n, N_FEATURES)) + np.outer(y, rng.normal(size=N_FEATURES))
    X = X * rng.uniform(0.01, 100, N_FEATURES) + rng.normal(0, 50, N_FEATURES)
    return X, y, np.repeat(np.arange(6), n // 6)


@pytest.mark.parametrize("name", ["mlp", "lda"])
@pytest.mark.parametrize("granularity", ["binary", "ternary", "continuous"])
@pytest.mark.parametrize("calibrate", [True, False])
def test_fast_path_equals_scikit_learn(name, granularity, calibrate):
    X, y, g = _data(granularity)
    dec = registry.create(name, granularity=granularity)
    dec.config.calibrate = calibrate
    if name == "mlp":
        dec.config.max_iter = 30
    dec.fit(X, y, groups=g)
    fast = dec.forward
    assert fast is not None, f"{name}/{granularity} should compile"
    Xt, _, _ = _data(granularity, n=300, seed=1)
    Xt[:5] *= 50  # far outside the training range too
    if granularity == "continuous":
        np.testing.assert_allclose(fast(Xt), dec.model.predict(Xt), rtol=0, atol=1e-9)
    else:
        np.testing.assert_allclose(fast(Xt), dec.model.predict_proba(Xt), rtol=0, atol=1e-9)
    # what callers see: decode_batch with and without the fast path
    got = dec.decode_batch(Xt)
    dec._fast = (dec.model, None)  # force scikit-learn
    want = dec.decode_batch(Xt)
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


def test_unsupported_or_disagreeing_model_keeps_scikit_learn(monkeypatch):
    X, y, _ = _data("binary")
    tanh = make_pipeline(StandardScaler(), MLPClassifier((5,), activation="tanh", max_iter=20)).fit(X, y)
    assert fastpath.compile_model(tanh, N_FEATURES, is_classifier=True) is None
    relu = make_pipeline(StandardScaler(), MLPClassifier((5,), max_iter=20)).fit(X, y)
    assert fastpath.compile_model(relu, N_FEATURES, is_classifier=True) is not None
    assert fastpath.compile_model(relu, N_FEATURES, is_classifier=False) is None  # not a regressor
    monkeypatch.setattr(fastpath, "expit", lambda z: 1.0 / (1.0 + np.exp(-z)) + 1e-6)  # off by 1e-6
    assert fastpath.compile_model(relu, N_FEATURES, is_classifier=True) is None


def test_fast_path_follows_a_replaced_model_and_survives_pickling():
    import pickle

    X, y, g = _data("binary")
    dec = registry.create("lda", granularity=Granularity.BINARY).fit(X, y, groups=g)
    first = dec.forward
    assert dec.forward is first  # compiled once
    dec.fit(X[::-1], y[::-1], groups=g)
    assert dec.forward is not first
    clone = pickle.loads(pickle.dumps(dec))
    np.testing.assert_array_equal(clone.decode_batch(X[:20])[2], dec.decode_batch(X[:20])[2])
