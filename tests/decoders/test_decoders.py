"""MLP decoders: registry, parity, artifacts, CV above chance and above a label-free control, noise, cross-fitting."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC, NO_NORMALISER, SESSION_CAUSAL, FeatureSpec, compute_features
from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.crossfit import decode_demonstrations
from neuroloop_nodes.decoders.evaluation import cross_validate, dataset_windows
from neuroloop_nodes.decoders.artifact import ArtifactError
from neuroloop_nodes.decoders.mlp import MLPDecoder
from neuroloop_nodes.decoders.noise import flip_labels, perturb_errors
from neuroloop_nodes.types import Feedback, Granularity


@pytest.fixture(scope="module")
def windows(small_dataset):
    # raw features: these tests check raw-window vs feature parity (normalised decoders: below)
    return dataset_windows(load_dataset(small_dataset[0], "passive"), normaliser=NO_NORMALISER)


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
    loaded = registry.load_artifact(tmp_path / "bin.skops")
    a, b = loaded.decode_batch(windows.features[:50]), binary_decoder.decode_batch(windows.features[:50])
    np.testing.assert_array_equal(a[0], b[0])
    other = FeatureSpec(window_samples=26)
    with pytest.raises(ArtifactError, match=r"bin\.json: field 'feature_spec_id' is 'fs1-[0-9a-f]+' but"):
        MLPDecoder.load(tmp_path / "bin", feature_spec=other)
    meta["feature_spec_id"] = other.spec_id
    (tmp_path / "bin.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="retrain"):
        registry.load_artifact(tmp_path / "bin")


def test_normalised_artifact_records_normaliser(small_dataset, tmp_path):
    ws = dataset_windows(load_dataset(small_dataset[0], "passive"), normaliser=SESSION_CAUSAL)
    dec = registry.create("mlp", granularity="binary", normaliser=SESSION_CAUSAL)
    dec.fit(ws.features, ws.labels["binary"], groups=ws.participant)
    dec.save(tmp_path / "n")
    meta = json.loads((tmp_path / "n.json").read_text())
    assert meta["normaliser"] == SESSION_CAUSAL.to_dict() and meta["input_spec_id"].endswith(SESSION_CAUSAL.spec_id)
    loaded = registry.load_artifact(tmp_path / "n")
    assert loaded.normaliser == SESSION_CAUSAL and loaded.input_spec_id == dec.input_spec_id
    with pytest.raises(ValueError, match="normalised per session"):
        loaded.decode(ws.samples[0])  # a raw window alone cannot be normalised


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
    cal_log = []
    cal = decode_demonstrations(small_dataset[0], "passive", "binary", seed=1, fitting="calibrated", fold_log=cal_log)
    assert len(cal) == len(pairs) and all(pid in trained for pid, trained in cal_log)
    with pytest.raises(ValueError, match="fitting"):
        decode_demonstrations(small_dataset[0], "passive", "binary", fitting="lopo")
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


def test_lda_decoder_is_a_drop_in_decoder(windows, tmp_path):
    from neuroloop_nodes.decoders.lda import LDAConfig, LDADecoder

    assert "lda" in registry.available()
    for g in ("binary", "ternary", "continuous"):
        dec = registry.create("lda", granularity=g)
        assert isinstance(dec, LDADecoder)
        dec.fit(windows.features, windows.labels[g], groups=windows.participant)
        cls, conf, proba, err = dec.decode_batch(windows.samples[:20])  # raw windows, same features as training
        assert cls.shape == conf.shape == err.shape == (20,)
        if g == "continuous":
            assert np.all((err >= 0) & (err <= 1)) and np.all(cls == -1)
        else:
            assert proba.shape == (20, Granularity(g).n_classes) and np.allclose(proba.sum(1), 1, atol=1e-5)
            assert set(np.unique(cls)) <= set(range(Granularity(g).n_classes)) and np.all(conf >= 1 / proba.shape[1] - 1e-6)
        dec.save(tmp_path / g)
        loaded = registry.load_artifact(tmp_path / g)
        assert isinstance(loaded, LDADecoder) and loaded.config == dec.config
        np.testing.assert_array_equal(loaded.decode_batch(windows.features[:20])[0], cls)
    with pytest.raises(ValueError, match="shrinkage"):
        LDAConfig(shrinkage="lots")
    r = cross_validate(windows, "binary", "lopo", decoder="lda")
    assert r.pooled["f1_macro"] > r.pooled["chance_f1_macro"] + 0.05


def test_third_party_decoder_plugs_in_through_an_entry_point(tmp_path, monkeypatch):
    """A package installed beside NeuroLoop adds a decoder by declaring an entry point only."""
    import sys

    pkg = tmp_path / "site"
    (pkg / "nl_plugin_demo").mkdir(parents=True)
    (pkg / "nl_plugin_demo" / "__init__.py").write_text(
        "class Threshold:\n    name = 'threshold-demo'\n    def __init__(self, granularity='binary'):\n"
        "        self.granularity = granularity\n")
    dist = pkg / "nl_plugin_demo-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: nl-plugin-demo\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[neuroloop.decoders]\nthreshold-demo = nl_plugin_demo:Threshold\n"
                                          "broken-demo = nl_plugin_demo:Missing\n")
    monkeypatch.syspath_prepend(str(pkg))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    with pytest.warns(UserWarning, match="decoder plugin 'broken-demo'.*failed to load"):
        names = registry.available()
    assert "threshold-demo" in names and "broken-demo" not in names and {"mlp", "lda"} <= set(names)
    dec = registry.create("threshold-demo", granularity="ternary")
    assert type(dec).__module__ == "nl_plugin_demo" and dec.granularity == "ternary"
    sys.modules.pop("nl_plugin_demo", None)
