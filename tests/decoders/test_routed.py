"""Issue 41: the routed decoder hands each window to the member for its source (recorded windows to
the bundle, the participant's to the sequence decoder), keeps the sequence decoder's episode history
in arrival order, and its artifact loads both members back through the registry."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.lda import LDADecoder
from neuroloop_nodes.decoders.routed import SOURCE_RECORDING, RoutedDecoder
from neuroloop_nodes.decoders.sequence import SequenceDecoder, fit_ridge, stack_lags

F = DEFAULT_SPEC.n_features


@pytest.fixture(scope="module")
def members():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((200, F))
    y = np.clip(0.5 + 0.3 * x[:, 0] + 0.05 * rng.standard_normal(200), 0, 1)
    episode = np.repeat(np.arange(40), 5)
    seq_model = fit_ridge(stack_lags(x, episode, 2), 1 - y)  # a different map, so the member shows
    seq = SequenceDecoder("continuous", 2, {"005": seq_model}, seq_model)
    return LDADecoder(granularity="continuous").fit(x, y), seq, x


def test_each_window_goes_to_the_member_for_its_source_in_arrival_order(members):
    recorded, seq, x = members
    routed = RoutedDecoder(recorded, seq)
    src = np.array([SOURCE_RECORDING, 1, 1, SOURCE_RECORDING, 1, 2])
    eps = [0, 7, 7, 0, 7, 8]
    got = routed.decode_sources(x[:6], src, ["001", "005", "005", "002", "005", "005"], eps, ["s"] * 6, [0.0] * 6)
    want_rec = recorded.decode_batch(x[[0, 3]])[3]
    fresh = SequenceDecoder("continuous", 2, seq.members, seq.everyone)
    want_seq = fresh.decode_stream(x[[1, 2, 4, 5]], ["005"] * 4, [7, 7, 7, 8])[3]  # episode 7's history: 3 windows
    np.testing.assert_allclose(got[3][[0, 3]], want_rec, rtol=1e-6)
    np.testing.assert_allclose(got[3][[1, 2, 4, 5]], want_seq, rtol=1e-6)
    assert got[0].shape == (6,) and got[1].shape == (6,)
    np.testing.assert_allclose(routed.decode_batch(x[:3])[3], recorded.decode_batch(x[:3])[3])  # no source: recorded


def test_members_must_agree_and_the_artifact_roundtrips(members, tmp_path):
    recorded, seq, x = members
    with pytest.raises(ValueError, match="both members"):
        RoutedDecoder(recorded, None)
    with pytest.raises(ValueError, match="decodes"):
        RoutedDecoder(LDADecoder(granularity="binary").fit(x, (x[:, 0] > 0).astype(int)), seq)
    rec_path, seq_path = recorded.save(tmp_path / "m" / "bundle"), seq.save(tmp_path / "m" / "seq")
    with pytest.raises(ValueError, match="save the members first"):
        RoutedDecoder(recorded, seq).save(tmp_path / "r")
    RoutedDecoder(recorded, seq, str(rec_path.with_suffix("")), str(seq_path.with_suffix(""))).save(tmp_path / "r")
    back = registry.load_artifact(tmp_path / "r")
    assert isinstance(back, RoutedDecoder) and isinstance(back.online, SequenceDecoder)
    src = np.array([0, 1, 1])
    np.testing.assert_allclose(back.decode_sources(x[:3], src, ["001", "005", "005"], [0, 3, 3], ["s"] * 3, [0.0] * 3)[3],
                               RoutedDecoder(recorded, seq).decode_sources(x[:3], src, ["001", "005", "005"], [0, 3, 3],
                                                                          ["s"] * 3, [0.0] * 3)[3], rtol=1e-6)
    meta = json.loads((tmp_path / "r.json").read_text())
    meta["online"] = "missing/seq"
    (tmp_path / "r.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="field 'online'"):
        registry.load_artifact(tmp_path / "r")


def test_the_source_code_is_the_message_s():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "neuroloop_msgs/msg/FnirsWindow.msg").read_text()
    assert f"uint8 SOURCE_RECORDING={SOURCE_RECORDING}" in text
