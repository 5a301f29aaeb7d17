"""Per-trial decoder noise on cached decodings: as decode_demonstrations applies it, with common random numbers."""

import numpy as np

from neuroloop_nodes.experiments.sweep import SweepSpec
from neuroloop_nodes.experiments.trial import apply_noise, load_trial_demos
from neuroloop_nodes.types import Feedback, Granularity


def _pairs(g, n=4000):
    rng = np.random.default_rng(0)
    if g is Granularity.CONTINUOUS:
        e = rng.uniform(0, 1, n).astype(np.float32)
        e[:100] = np.nan
        return [(None, Feedback(g, np.full(n, -1), np.ones(n, np.float32), e))]
    c = rng.integers(0, g.n_classes, n)
    c[:100] = -1
    return [(None, Feedback(g, c, np.ones(n, np.float32)))]


def test_label_flips_match_tau_and_are_nested_across_tau():
    pairs = _pairs(Granularity.TERNARY)
    orig = pairs[0][1].predicted_class.copy()
    a = apply_noise(pairs, 0.2, np.random.default_rng(5))[0][1].predicted_class
    b = apply_noise(pairs, 0.4, np.random.default_rng(5))[0][1].predicted_class
    assert np.array_equal(pairs[0][1].predicted_class, orig)  # the cache is not modified
    assert (a[:100] == -1).all() and (b[:100] == -1).all()  # no feedback stays no feedback
    fa, fb = a[100:] != orig[100:], b[100:] != orig[100:]
    assert abs(fa.mean() - 0.2) < 0.03 and abs(fb.mean() - 0.4) < 0.03
    assert not (fa & ~fb).any()  # common random numbers: the 0.2 flips are among the 0.4 flips
    assert np.array_equal(apply_noise(pairs, 0.0, np.random.default_rng(5))[0][1].predicted_class, orig)


def test_regressor_noise_is_gaussian_clipped_and_keeps_nan():
    pairs = _pairs(Granularity.CONTINUOUS)
    e0 = pairs[0][1].error_estimate
    e = apply_noise(pairs, 0.1, np.random.default_rng(1))[0][1].error_estimate
    assert np.isnan(e[:100]).all() and np.isfinite(e[100:]).all()
    assert e[100:].min() >= 0 and e[100:].max() <= 1
    mid = (e0[100:] > 0.3) & (e0[100:] < 0.7)
    assert abs(np.std(e[100:][mid] - e0[100:][mid]) - 0.1) < 0.01


def test_noise_depends_on_the_trial_seed():
    spec = SweepSpec.from_dict({"name": "t", "seeds": [0, 1], "base": {"total_steps": 1000},
                                "studies": {"m": {"condition": "q_augmentation", "noise_tau": 0.3}}})
    t0, t1 = spec.trials()
    pairs = _pairs(Granularity.BINARY)
    a = load_trial_demos(t0, pairs)[0][1].predicted_class
    b = load_trial_demos(t1, pairs)[0][1].predicted_class
    assert np.array_equal(a, load_trial_demos(t0, pairs)[0][1].predicted_class)  # reproducible
    assert not np.array_equal(a, b)
