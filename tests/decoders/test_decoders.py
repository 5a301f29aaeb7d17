"""MLP decoders: registry, parity, artifacts, CV above chance and above a label-free control, noise, cross-fitting."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC, FeatureSpec, compute_features
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.crossfit import decode_demonstrations
from neuroloop_nodes.decoders.evaluation import cross_validate, dataset_windows
from neuroloop_nodes.decoders.mlp import ArtifactError, MLPDecoder
from neuroloop_nodes.decoders.noise import flip_labels, perturb_errors
from neuroloop_nodes.types import Feedback, Granularity


@pytest.fixture(scope="module")
def windows(small_dataset):
    return dataset_windows(load_dataset(small_dataset[0], "passive"))


@pytest.fixture(scope="module")
def binary_decoder(windows):
    return registry.create("mlp", granularity="binary").fit(windows.features, windows.labels["binary"],
                                                            groups=windows.participant)


def test_registry():
    assert "mlp" in registry.available()
    assert isinstance(registry.create("mlp", granularity="ternary"), MLPDecoder)
    with pytest.raises(KeyError, match="unknown decoder 'nope'"):
        registry.create("nope")

    class Constant:
        name = "constant-test"
        granularity = Granularity.BINARY

    registry.register("constant-test", Constant)
    assert isinstance(registry.create("constant-test"), Constant)


def test_feature_parity(windows, binary_decoder):
    """Decode-time features of a raw window equal the training features of the same samples."""
    for i in (0, len(windows) // 2, len(windows) - 1):
        np.testing.assert_array_equal(compute_features(windows.samples[i]), windows.features[i])
        from_window = binary_decoder.decode(windows.samples[i])
        from_feats = binary_decoder.decode(windows.features[i])
        assert from_window.predicted_class == from_feats.predicted_class
        assert from_window.confidence == pytest.approx(from_feats.confidence)


def test_decode_one_window(windows, binary_decoder):
    r = binary_decoder.decode(windows.samples[3])
    assert r.predicted_class in (0, 1) and r.probabilities.shape == (2,)
    assert r.probabilities.sum() == pytest.approx(1.0, abs=1e-5)
    assert 0.5 <= r.confidence <= 1.0 and r.confidence == pytest.approx(r.probabilities.max())
    assert np.isnan(r.error_estimate)
    with pytest.raises(Exception, match=r"\(21, 8\)"):
        binary_decoder.decode(windows.samples[3][:20])


def test_regressor_decode(windows):
    dec = registry.create("mlp", granularity="continuous").fit(windows.features, windows.labels["continuous"],
                                                               groups=windows.participant)
    r = dec.decode(windows.samples[0])
    assert r.predicted_class == -1 and 0.0 <= r.error_estimate <= 1.0 and 0.0 <= r.confidence <= 1.0


def test_artifact_roundtrip_and_spec_mismatch(windows, binary_decoder, tmp_path):
    binary_decoder.metrics = {"note": "test"}
    binary_decoder.save(tmp_path / "bin")
    meta = json.loads((tmp_path / "bin.json").read_text())
    assert meta["feature_spec_id"] == DEFAULT_SPEC.spec_id and "scikit-learn" in meta["versions"]
    assert meta["config"]["classifier_hidden"] == [75, 50, 5]
    loaded = registry.load_artifact(tmp_path / "bin.joblib")
    a, b = loaded.decode_batch(windows.features[:50]), binary_decoder.decode_batch(windows.features[:50])
    np.testing.assert_array_equal(a[0], b[0])
    other = FeatureSpec(window_samples=26)
    with pytest.raises(ArtifactError, match=r"bin\.json: field 'feature_spec_id' is 'fs1-[0-9a-f]+' but"):
        MLPDecoder.load(tmp_path / "bin", feature_spec=other)
    meta["feature_spec_id"] = other.spec_id
    (tmp_path / "bin.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="retrain"):
        registry.load_artifact(tmp_path / "bin")


def test_noise_flips_uniformly_to_other_classes():
    rng = np.random.default_rng(0)
    c = np.zeros(30000, np.int64)
    c[:10] = -1
    out = flip_labels(c, 3, 0.3, rng)
    assert np.all(out[:10] == -1)
    frac = np.bincount(out[10:], minlength=3) / len(out[10:])
    assert frac[0] == pytest.approx(0.7, abs=0.02) and frac[1] == pytest.approx(frac[2], abs=0.02)
    assert np.all(flip_labels(np.ones(100, np.int64), 2, 1.0, rng) == 0)
    np.testing.assert_array_equal(flip_labels(c, 3, 0.3, np.random.default_rng(5)),
                                  flip_labels(c, 3, 0.3, np.random.default_rng(5)))
    e = perturb_errors(np.full(1000, 0.5), 0.1, rng)
    assert 0.0 <= e.min() and e.max() <= 1.0 and e.std() == pytest.approx(0.1, abs=0.01)
    with pytest.raises(ValueError, match="tau"):
        flip_labels(c, 3, 1.5, rng)


def test_crossfit_decodes_each_participant_with_other_model(small_dataset):
    log = []
    pairs = decode_demonstrations(small_dataset[0], "passive", "ternary", noise_tau=0.0, seed=1, fold_log=log)
    assert {pid for pid, _ in log} == {"001", "002", "003"}
    for pid, trained_on in log:
        assert pid not in trained_on and trained_on
    for ep, fb in pairs:
        assert isinstance(fb, Feedback) and fb.predicted_class.shape == (ep.n_steps,)
        has = fb.predicted_class >= 0
        assert has.mean() > 0.9  # nearly every step has a window ending within 0.5 s
        assert set(np.unique(fb.predicted_class[has])) <= {0, 1, 2}
    noisy = decode_demonstrations(small_dataset[0], "passive", "ternary", noise_tau=0.5, seed=1)
    a = np.concatenate([fb.predicted_class for _, fb in pairs])
    b = np.concatenate([fb.predicted_class for _, fb in noisy])
    assert 0.4 < np.mean(a != b) < 0.6


def test_in_sample_fitting_trains_one_model_on_everyone(small_dataset):
    log = []
    pairs = decode_demonstrations(small_dataset[0], "passive", "binary", seed=1, fold_log=log, fitting="in_sample")
    assert {pid for pid, _ in log} == {"001", "002", "003"}
    assert all(set(trained_on) == {"001", "002", "003"} for _, trained_on in log)  # leaky by definition
    assert pairs and all(fb.predicted_class.shape == (ep.n_steps,) for ep, fb in pairs)
    with pytest.raises(ValueError, match="fitting"):
        decode_demonstrations(small_dataset[0], "passive", "binary", fitting="calibrate")


def _labels_permuted_within_participant(ws, rng):
    """The same windows and class balance per participant, with the labels' information removed."""
    import copy

    out = copy.copy(ws)
    out.labels = {k: v.copy() for k, v in ws.labels.items()}
    for pid in np.unique(ws.participant):
        idx = np.flatnonzero(ws.participant == pid)
        perm = rng.permutation(idx)
        for k in out.labels:
            out.labels[k][idx] = ws.labels[k][perm]
    return out


def test_lopo_above_chance_and_above_a_label_free_control(windows):
    """LOPO (at chance without label signal: test_label_strength.py) beats chance and beats the same
    CV on labels permuted within each participant, so the F1 comes from the labels' information.

    (By-episode CV is not asserted above chance: it reads above chance even without any label
    signal, through the drift neighbouring episodes share; here only its grouping is checked.)"""
    r = cross_validate(windows, "binary", "lopo")
    assert r.pooled["f1_macro"] > r.pooled["chance_f1_macro"] + 0.05
    assert len(r.folds) == 3 and {f["group"] for f in r.folds} == {"001", "002", "003"}
    control = cross_validate(_labels_permuted_within_participant(windows, np.random.default_rng(0)), "binary", "lopo")
    assert control.pooled["f1_macro"] < control.pooled["chance_f1_macro"] + 0.05, control.pooled  # no information
    assert r.pooled["f1_macro"] > control.pooled["f1_macro"] + 0.05, (r.pooled, control.pooled)


def test_episode_cv_predicts_every_window_out_of_fold(windows):
    r = cross_validate(windows, "ternary", "episode")
    n = int(np.isfinite(windows.labels["ternary"]).sum())
    assert len(r.folds) == 5 and r.oof_pred.shape == (n,)
    assert np.all(np.isin(r.oof_pred, [0, 1, 2]))  # every labelled window predicted once, by a model not fit on it
