"""Issue 41: the sequence decoder reads each window beside the windows before it in its episode,
causally, the same way offline (stack_lags) and live (decode_stream, windows in arrival order, of
interleaved episodes); its artifact loads through the registry and refuses what it cannot decode."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.protocol import StreamDecoder
from neuroloop_nodes.decoders.sequence import SequenceDecoder, fit_ridge, stack_lags

F = DEFAULT_SPEC.n_features


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(0)
    episode = np.repeat(np.arange(40), 5)  # 40 episodes of 5 windows
    level = rng.uniform(0, 1, 40)[episode]  # an episode-level error, as a robot's noise is
    x = rng.standard_normal((len(episode), F)) + level[:, None] * rng.standard_normal(F)
    y = np.clip(level + 0.1 * rng.standard_normal(len(episode)), 0, 1)
    lags = 3
    model = fit_ridge(stack_lags(x, episode, lags), y)
    dec = SequenceDecoder("continuous", lags, {"005": model}, fit_ridge(stack_lags(x, episode, lags), y))
    return dec, x, y, episode


def test_stack_lags_is_causal_and_stays_in_the_episode():
    x = np.arange(6, dtype=float)[:, None]
    got = stack_lags(x, np.array([0, 0, 0, 1, 1, 1]), 2)
    np.testing.assert_array_equal(got[:, 0], x[:, 0])
    np.testing.assert_array_equal(got[:, 1], [0, 0, 1, 3, 3, 4])  # the window before, or itself at an episode's start
    np.testing.assert_array_equal(got[:, 2], [0, 1, 0, 3, 4, 3])


def test_live_decoding_of_interleaved_episodes_equals_the_offline_stack(fitted):
    dec, x, y, episode = fitted
    assert isinstance(dec, StreamDecoder)
    offline = dec.members["005"].predict(stack_lags(x, episode, dec.lags)).clip(0, 1)
    # two streams (participants) and their episodes interleaved, as windows arrive at the decoder node
    # the windows of two runs of episodes interleaved (first half and second half alternate), each in time order
    half = len(x) // 2
    order = np.ravel(np.column_stack([np.arange(half), np.arange(half, len(x))]))
    live = np.empty(len(x))
    fresh = SequenceDecoder("continuous", dec.lags, dec.members, dec.everyone)
    for i in order:  # one window at a time, in time order within each episode
        live[i] = fresh.decode_stream(x[i][None], ["005"], [episode[i]])[3][0]
    np.testing.assert_allclose(live, offline, rtol=1e-6, atol=1e-6)
    # in one batch too
    batch = SequenceDecoder("continuous", dec.lags, dec.members, dec.everyone).decode_stream(x, ["005"] * len(x), episode)
    np.testing.assert_allclose(batch[3], offline, rtol=1e-6, atol=1e-6)
    assert np.corrcoef(batch[3], y)[0, 1] > 0.5


def test_the_artifact_roundtrips_and_bad_ones_are_refused(fitted, tmp_path):
    dec, x, _, episode = fitted
    dec.save(tmp_path / "seq", extra={"delay_s": 5.0})
    meta = json.loads((tmp_path / "seq.json").read_text())
    assert meta["decoder"] == "sequence" and meta["lags"] == 3 and meta["delay_s"] == 5.0
    loaded = registry.load_artifact(tmp_path / "seq")
    np.testing.assert_allclose(loaded.decode_stream(x, ["005"] * len(x), episode)[3],
                               dec.decode_stream(x, ["005"] * len(x), episode)[3], rtol=1e-6)
    np.testing.assert_allclose(loaded.decode_batch(x[:3])[3],  # no episode or participant known: each window alone
                               loaded.everyone.predict(stack_lags(x[:3], np.arange(3), 3)).clip(0, 1), rtol=1e-6)
    meta["lags"] = -1
    (tmp_path / "seq.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match=r"seq\.json: field 'lags' must be a whole number >= 0, got -1"):
        registry.load_artifact(tmp_path / "seq")
    with pytest.raises(ValueError, match="continuous error only"):
        SequenceDecoder("ternary")
    with pytest.raises(ValueError, match=r"features must have shape \(N, 48\)"):
        dec.decode_stream(np.zeros((2, 5)), ["005"] * 2, [0, 0])
