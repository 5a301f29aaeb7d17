"""The per-participant decoder bundle: each window goes to a model that never saw it."""

import numpy as np
import pytest

from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders.evaluation import dataset_windows
from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.per_participant import PerParticipantDecoder
from neuroloop_nodes.decoders.factory import build
from neuroloop_nodes.decoders.registry import load_artifact


@pytest.fixture(scope="module")
def ws(small_dataset):
    return dataset_windows(load_dataset(small_dataset[0], "passive"), stride=5)


@pytest.fixture(scope="module")
def bundle(ws):
    # LDA members fit in milliseconds; the routing does not depend on the member kind (the ROS loop
    # test runs the default MLP bundle in the real decoder node)
    return PerParticipantDecoder.fit_bundle(ws, "binary", "calibrated", "lda", calibration_fraction=0.3)


def test_each_member_was_trained_without_the_windows_it_decodes(ws, bundle):
    participants = sorted(set(ws.participant.astype(str)))
    assert sorted(bundle.members) == participants
    for p, m in bundle.members.items():
        others = [q for q in participants if q != p]
        assert m.early.trained_on == others  # the calibration part: decoded out of participant
        assert m.model.trained_on == sorted(others + [p])  # calibrated: others + p's first 30 %
        key = f"{p}_RW"
        own = (ws.participant == p) & (ws.session.astype(str) == key)
        start = ws.end_time[own] - ws.spec.window_seconds
        cal_end = m.cal_end[key]
        assert start.min() < cal_end < start.max()
        # a window starting in the calibration part goes to the out-of-participant model, a later one
        # (which shares no sample with the calibration part) to the calibrated one
        assert bundle.model_for(p, key, float(start.min())) is m.early
        assert bundle.model_for(p, key, float(start.max())) is m.model
    assert bundle.model_for("999", "999_RW", 0.0) is bundle.everyone  # a new person: the everyone model


def test_decode_windows_routes_each_window_and_keeps_the_order(ws, bundle):
    idx = np.arange(0, len(ws), max(1, len(ws) // 40))
    starts = ws.end_time[idx] - ws.spec.window_seconds
    got = bundle.decode_windows(ws.features[idx], ws.participant[idx], ws.session[idx], starts)
    for j, i in enumerate(idx):
        m = bundle.model_for(ws.participant[i], ws.session[i], starts[j])
        want = m.decode_batch(ws.features[i:i + 1])
        assert got[0][j] == want[0][0] and np.isclose(got[1][j], want[1][0])
        np.testing.assert_allclose(got[2][j], want[2][0], rtol=1e-6)


def test_crossfit_bundle_has_no_calibration_part(ws, small_dataset):
    # built as the decoder node does when given a dataset instead of an artifact
    b = build("per_participant", "binary", params={"fitting": "crossfit", "member_decoder": "lda"},
              train_dataset=str(small_dataset[0]))
    assert b.everyone.name == "lda"
    for p, m in b.members.items():
        assert m.early is None and p not in m.model.trained_on and not m.cal_end


def test_artifact_round_trip_and_errors(ws, bundle, tmp_path):
    base = bundle.save(tmp_path / "bundle").with_suffix("")
    again = load_artifact(base)
    assert isinstance(again, PerParticipantDecoder) and again.fitting == "calibrated"
    x = ws.features[:20]
    args = (ws.participant[:20], ws.session[:20], ws.end_time[:20] - ws.spec.window_seconds)
    np.testing.assert_array_equal(again.decode_windows(x, *args)[0], bundle.decode_windows(x, *args)[0])
    assert build("per_participant", "binary", str(base)).fitting == "calibrated"  # how the decoder node makes it
    meta = (tmp_path / "bundle.json").read_text()
    (tmp_path / "bundle.json").write_text(meta.replace('"calibrated"', '"leaky"', 1))
    with pytest.raises(ArtifactError, match="field 'fitting'"):
        load_artifact(base)
    from neuroloop_nodes.configbase import ConfigError

    with pytest.raises(ConfigError, match="parameter 'artifact' is empty"):
        build("per_participant", "binary")
    with pytest.raises(ConfigError, match=r"unknown configuration key\(s\) decoder_params.threshold; valid keys of BundleSpec: "):
        build("per_participant", "binary", params={"threshold": 1}, train_dataset="x")
    with pytest.raises(ConfigError, match=r"parameter 'decoder_params.fitting' must be one of \['crossfit', 'calibrated'\], "
                                          r"got 'in_sample'"):
        build("per_participant", "binary", params={"fitting": "in_sample"}, train_dataset="x")
    with pytest.raises(ValueError, match="at least 2 participants"):
        PerParticipantDecoder.fit_bundle(ws.subset(ws.participant == ws.participant[0]), "binary")
    with pytest.raises(ValueError, match="fitting must be one of"):
        PerParticipantDecoder.fit_bundle(ws, "binary", "in_sample")
