"""The per-session normaliser (causal, label-free) and the fitting modes' data splits (no leakage)."""

import numpy as np
import pytest

from neuroloop_nodes.data.features import (NO_NORMALISER, SESSION_CAUSAL, NormaliserSpec, SessionNormaliser,
                                           normalise_session)
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders.crossfit import FITTING_MODES, fitting_split
from neuroloop_nodes.decoders.evaluation import dataset_windows


def _stream(n=300, seed=0):
    rng = np.random.default_rng(seed)
    t = 1000.0 + np.arange(n) * 0.96
    x = rng.normal(5.0, 3.0, (n, 4)) + 0.02 * np.arange(n)[:, None]  # offset, scale and a trend
    return x, t


def test_normaliser_is_causal():
    x, t = _stream()
    full = normalise_session(x, t)
    for k in (1, 10, 150):  # the first k windows' features never depend on later windows
        np.testing.assert_array_equal(normalise_session(x[:k], t[:k]), full[:k])
    changed = x.copy()
    changed[200:] += 100.0
    np.testing.assert_array_equal(normalise_session(changed, t)[:200], full[:200])
    assert not np.allclose(normalise_session(changed, t)[200:], full[200:])


def test_normaliser_is_label_free_and_standardises():
    x, t = _stream()
    z = normalise_session(x, t)  # takes no labels at all: the signature is features and times
    assert abs(z[50:].mean()) < 0.5 and 0.5 < z[50:].std() < 1.5  # offset, scale and trend removed
    assert np.array_equal(normalise_session(x, t, NO_NORMALISER), x)
    # out-of-order windows use the statistics as they are and do not update them
    n = SessionNormaliser(SESSION_CAUSAL)
    for i in range(100):
        n(x[i], t[i])
    before = n.mean.copy()
    n(x[5] + 50.0, t[5])
    np.testing.assert_array_equal(n.mean, before)
    with pytest.raises(ValueError, match="method"):
        NormaliserSpec("zscore")


def test_stride_invariant_enough():
    """Live decodes at stride 1, training uses stride 5: time-weighted statistics nearly agree."""
    rng = np.random.default_rng(1)
    t = np.arange(2000) / 5.2
    x = np.cumsum(rng.normal(0, 0.1, (2000, 3)), axis=0) + rng.normal(0, 1, (2000, 3))
    z1 = normalise_session(x, t)[::5]
    z5 = normalise_session(x[::5], t[::5])
    assert np.median(np.abs(z1[60:] - z5[60:])) < 0.1


@pytest.fixture(scope="module")
def ws(small_dataset):
    return dataset_windows(load_dataset(small_dataset[0], "passive"))


def test_crossfit_split_has_no_participant_leakage(ws):
    for pid in sorted(set(ws.participant)):
        sp = fitting_split(ws, pid, "crossfit")
        assert not np.any(ws.participant[sp.train] == pid)
        assert np.all(ws.participant[sp.evaluate] == pid) and sp.evaluate.sum() == (ws.participant == pid).sum()


def test_calibrated_split(ws):
    W = ws.spec.window_seconds
    for pid in sorted(set(ws.participant)):
        sp = fitting_split(ws, pid, "calibrated", calibration_fraction=0.3)
        own = ws.participant == pid
        assert np.array_equal(sp.train & ~own, ~own)  # every other participant
        assert np.array_equal(sp.train & own, sp.own_train) and sp.own_train.any()
        assert not np.any(sp.train & sp.evaluate)  # never evaluates what it trained on
        for key, end in sp.cal_end.items():
            s = ws.session == key
            assert np.all(ws.end_time[s & sp.own_train] <= end)  # calibration: the session's first part
            # evaluated windows share no sample with any calibration window
            assert np.all(ws.end_time[s & sp.evaluate] - W > end)
            span = ws.end_time[s].max() - ws.end_time[s].min()
            assert end == pytest.approx(ws.end_time[s].min() + 0.3 * span)
        assert 0.5 < sp.evaluate.sum() / own.sum() < 0.7
    assert set(FITTING_MODES) == {"in_sample", "crossfit", "calibrated"}
    ins = fitting_split(ws, "001", "in_sample")
    assert ins.train.all()  # the paper's leaky mode trains on everyone
    with pytest.raises(ValueError, match="fitting mode"):
        fitting_split(ws, "001", "lopo")
