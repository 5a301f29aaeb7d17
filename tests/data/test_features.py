"""Window features: the compiled kernel and the numpy code give the same numbers, and both are the
documented statistics (scipy's skewness/kurtosis, numpy's least-squares line)."""

import numpy as np
import pytest
from scipy import stats

from neuroloop_nodes.data import features as F


def _windows(n=40, seed=1):
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(n, 21, 8)) * rng.uniform(0.01, 100, size=8) + rng.normal(size=8) * 50
    w[3, :, 2] = 5.0  # a flat channel
    return w


def _numpy_path(monkeypatch, w, spec=F.DEFAULT_SPEC):
    monkeypatch.setattr(F, "_KERNEL", [None])
    return F.compute_features(w, spec)


def test_kernel_equals_numpy_code(monkeypatch):
    if F._moments_kernel() is None:
        pytest.skip("numba is not installed: only the numpy code runs")
    w = _windows()
    compiled = F.compute_features(w)
    np.testing.assert_allclose(compiled, _numpy_path(monkeypatch, w), rtol=1e-12, atol=1e-12)


def test_features_are_the_documented_statistics(monkeypatch):
    w = _windows()
    t = np.arange(21) / F.DEFAULT_SPEC.sample_rate_hz
    for feats in (F.compute_features(w), _numpy_path(monkeypatch, w)):
        f = feats.reshape(len(w), 8, 6)  # channel-major: mean, std, slope, intercept, skewness, kurtosis
        np.testing.assert_allclose(f[..., 0], w.mean(axis=1), rtol=1e-12)
        np.testing.assert_allclose(f[..., 1], w.std(axis=1), rtol=1e-9)
        i, c = 7, 5
        slope, icpt = np.polyfit(t, w[i, :, c], 1)
        assert f[i, c, 2] == pytest.approx(slope, rel=1e-9) and f[i, c, 3] == pytest.approx(icpt, rel=1e-9)
        ok = np.ones((len(w), 8), bool)
        ok[3, 2] = False
        np.testing.assert_allclose(f[..., 4][ok], stats.skew(w, axis=1)[ok], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(f[..., 5][ok], stats.kurtosis(w, axis=1)[ok], rtol=1e-8, atol=1e-10)
        assert f[3, 2, 4] == 0.0 and f[3, 2, 5] == 0.0  # flat: 0, not NaN


def test_another_statistic_order_is_honoured(monkeypatch):
    spec = F.FeatureSpec(stats=("kurtosis", "mean"))
    w = _windows(5)
    full = F.compute_features(w).reshape(5, 8, 6)
    got = F.compute_features(w, spec).reshape(5, 8, 2)
    np.testing.assert_allclose(got[..., 0], full[..., 5])
    np.testing.assert_allclose(got[..., 1], full[..., 0])
    np.testing.assert_allclose(_numpy_path(monkeypatch, w, spec).reshape(5, 8, 2), got, rtol=1e-12, atol=1e-12)
