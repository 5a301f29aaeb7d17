"""Property-based: the online windower under arbitrary bursts, gaps, clock jumps and restarts.
It never crashes, never emits a window that spans a gap, and on a stream whose clock only moves
forward it emits exactly the offline windows of the same samples (data.features.make_windows)."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from neuroloop_nodes.data.features import DEFAULT_SPEC, make_windows
from neuroloop_nodes.sources.windower import OnlineWindower

MAX_GAP = 2.0
S, RATE = DEFAULT_SPEC.window_samples, DEFAULT_SPEC.sample_rate_hz

burst = st.tuples(st.integers(1, 60), st.floats(0.01, 0.6, allow_subnormal=False))  # samples, spacing (s)
event = st.one_of(
    st.tuples(st.just("burst"), burst),
    st.tuples(st.just("gap"), st.floats(0.0, 8.0, allow_subnormal=False)),
    st.tuples(st.just("jump_back"), st.floats(0.0, 8.0, allow_subnormal=False)))


def stream(events, t0=1000.0):
    t, out = t0, []
    for kind, arg in events:
        if kind == "burst":
            n, dt = arg
            for _ in range(n):
                t += dt
                out.append(t)
        elif kind == "gap":
            t += arg
        else:
            t -= arg
    return np.array(out)


def segments(times):
    """The windower's rules, restated: a sample at or up to max_gap before the last one is late and
    dropped; a step of more than max_gap either way (a gap, a restarted clock) starts a new segment."""
    segs, last = [], None
    for t in times:
        if last is not None and last - MAX_GAP <= t <= last:
            continue
        if last is None or abs(t - last) > MAX_GAP:
            segs.append([])
        segs[-1].append(t)
        last = t
    return [np.array(x) for x in segs]


def run(times, values, cuts):
    w = OnlineWindower(DEFAULT_SPEC, hop=3, max_gap_s=MAX_GAP)
    out, start = [], 0
    for c in sorted(set(cuts)) + [len(times)]:
        out += w.push(times[start:c], values[start:c])
        start = c
    return out, w


@settings(max_examples=60, deadline=None)
@example(events=[("gap", 0.0)], cut=[], seed=0)  # found by hypothesis: an empty push raised ValueError
@given(events=st.lists(event, min_size=1, max_size=12), cut=st.lists(st.integers(0, 400), max_size=8),
       seed=st.integers(0, 2**16))
def test_no_window_spans_a_gap_and_nothing_crashes(events, cut, seed):
    times = stream(events)
    values = np.random.default_rng(seed).normal(size=(len(times), len(DEFAULT_SPEC.channels)))
    wins, w = run(times, values, [c for c in cut if c <= len(times)])
    segs = segments(times)
    for lw in wins:
        acc = segs[lw.segment]
        start = lw.end_time - (S - 1) / RATE
        i0 = max(0, int(np.searchsorted(acc, start, side="right")) - 1)  # the sample left of the first grid point
        i1 = int(np.searchsorted(acc, lw.end_time, side="left"))  # the sample at or after the last
        support = acc[i0:i1 + 1]
        assert len(support) >= 2 and support[0] <= start + 1e-9 and support[-1] >= lw.end_time - 1e-9
        assert np.all(np.diff(support) > 0) and np.max(np.diff(support)) <= MAX_GAP, (lw.end_time, support)
        assert np.all(np.isfinite(lw.features))
    segs = [lw.segment for lw in wins]
    assert segs == sorted(segs)


@settings(max_examples=40, deadline=None)
@given(events=st.lists(st.one_of(st.tuples(st.just("burst"), burst), st.tuples(st.just("gap"), st.floats(0.0, 8.0, allow_subnormal=False))),
                       min_size=1, max_size=10),
       cut=st.lists(st.integers(0, 400), max_size=8), seed=st.integers(0, 2**16))
def test_a_forward_stream_gives_the_offline_windows(events, cut, seed):
    times = stream(events)
    times = times[np.concatenate([[True], np.diff(times) > 1e-6])] if len(times) else times
    values = np.random.default_rng(seed).normal(size=(len(times), len(DEFAULT_SPEC.channels)))
    wins, _ = run(times, values, [c for c in cut if c <= len(times)])
    off = make_windows(times, values, stride=3, max_gap_s=MAX_GAP) if len(times) else None
    n_off = 0 if off is None else len(off)
    assert len(wins) == n_off
    if n_off:
        np.testing.assert_allclose([lw.end_time for lw in wins], off.end_time, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array([lw.features for lw in wins]), off.features, rtol=1e-7, atol=1e-9)
