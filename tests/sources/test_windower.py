"""The online windower cuts the offline windows of the same samples, whatever the burst pattern."""

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC, make_windows
from neuroloop_nodes.sources.windower import OnlineWindower


def _session(n=400, seed=0):
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.cumsum(rng.uniform(0.12, 0.26, n))  # irregular, about 5 Hz
    x = np.cumsum(rng.normal(0, 1, (n, len(DEFAULT_SPEC.channels))), axis=0)
    return t, x


@pytest.mark.parametrize("burst", [1, 7, 50])
def test_online_windows_equal_offline(burst):
    t, x = _session()
    offline = make_windows(t, x, stride=5)
    w = OnlineWindower(hop=5)
    live = []
    for i in range(0, len(t), burst):
        live += w.push(t[i:i + burst], x[i:i + burst])
    assert len(live) == len(offline) > 50
    np.testing.assert_allclose([lw.end_time for lw in live], offline.end_time, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.stack([lw.features for lw in live]), offline.features, rtol=1e-9, atol=1e-9)
    assert len(w.times) < 40  # only what the next window needs is kept


def test_gap_ends_the_segment_and_is_counted():
    t, x = _session()
    t = t.copy()
    t[200:] += 30.0  # the stream disappears for 30 s and comes back
    offline = make_windows(t, x, stride=5)
    w = OnlineWindower(hop=5)
    live = w.push(t, x)
    assert w.gaps == 1 and {lw.segment for lw in live} == {0, 1}
    assert len(live) == len(offline)
    for lw in live:  # no window spans the gap
        start = lw.end_time - (DEFAULT_SPEC.window_samples - 1) / DEFAULT_SPEC.sample_rate_hz
        assert not (start < t[200] - 1 and lw.end_time > t[199] + 1)
    assert w.push(t[-3:] - 0.5, x[:3]) == [] and w.dropped_out_of_order == 3  # late samples: dropped, counted
    again = w.push(t[:200] - 100.0, x[:200])  # a restarted stream whose clock starts over: a new segment
    assert w.gaps == 2 and len(again) == len(make_windows(t[:200], x[:200], stride=5))
    with pytest.raises(ValueError, match="channels"):
        w.push([t[-1] + 1], np.zeros((1, 3)))


def test_a_bad_sample_ends_the_segment_like_the_recordings_gap():
    """Issue 37: a live stream's NaN samples (a device's bad ones, or a SNIRF file's bad stretch played
    over LSL) end the segment; the windows are those the file path cuts around the same stretch."""
    from neuroloop_nodes.data.recordings import Recording, recording_windows
    from neuroloop_nodes.data.quality import find_bad_stretches

    t, x = _session()
    x = x.copy()
    x[300:304, 1] = np.nan
    w = OnlineWindower(hop=5)
    live = []
    for i in range(0, len(t), 7):
        live += w.push(t[i:i + 7], x[i:i + 7])
    assert w.bad_samples == 4 and w.gaps == 1 and {lw.segment for lw in live} == {0, 1}
    bad, stretches = find_bad_stretches(t, x, DEFAULT_SPEC.channels)
    offline = recording_windows(Recording(None, t, x, DEFAULT_SPEC.channels, bad=bad, stretches=stretches), stride=5)
    np.testing.assert_allclose([lw.end_time for lw in live], offline.end_time, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.stack([lw.features for lw in live]), offline.features, rtol=1e-9, atol=1e-9)
