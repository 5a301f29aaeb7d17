"""Decoder artifacts: truncated files and edited metadata are refused naming the file; `inspect` reports one."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.decoder_cli import main
from neuroloop_nodes.decoders.artifact import ArtifactError


@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(240, DEFAULT_SPEC.n_features))
    y = (x[:, 0] > 0).astype(np.int64)
    dec = registry.create("mlp", granularity="binary").fit(x, y, groups=np.repeat(["001", "002", "003"], 80))
    dec.trained_on = ["001", "002", "003"]
    base = tmp_path_factory.mktemp("art") / "bin"
    dec.save(base, extra={"task": "passive", "synthetic_data": True})
    return base


@pytest.fixture()
def copy(artifact, tmp_path):
    for suffix in (".json", ".skops"):
        (tmp_path / f"bin{suffix}").write_bytes(artifact.with_suffix(suffix).read_bytes())
    return tmp_path / "bin"


def test_intact_artifact_loads(copy):
    assert registry.load_artifact(copy).granularity.value == "binary"


def test_truncated_model_file_names_the_file(copy):
    p = copy.with_suffix(".skops")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    with pytest.raises(ArtifactError, match=r"bin\.skops: cannot load the decoder model .*truncated or corrupt"):
        registry.load_artifact(copy)


def test_truncated_json_names_the_file(copy):
    p = copy.with_suffix(".json")
    p.write_text(p.read_text()[:300])
    with pytest.raises(ArtifactError, match=r"bin\.json: not valid JSON .*truncated"):
        registry.load_artifact(copy)


def test_edited_feature_spec_with_the_old_id_is_refused(copy):
    p = copy.with_suffix(".json")
    meta = json.loads(p.read_text())
    meta["feature_spec"]["window_samples"] = 26  # the id still says the default spec
    assert meta["feature_spec_id"] == DEFAULT_SPEC.spec_id
    p.write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match=r"bin\.json: field 'feature_spec' hashes to 'fs1-[0-9a-f]+' but field "
                                            r"'feature_spec_id' is"):
        registry.load_artifact(copy)


def test_inspect_reports_an_artifact(copy, capsys):
    assert main(["inspect", str(copy)]) == 0
    out = capsys.readouterr().out
    assert "decoder:       mlp (binary)" in out
    assert f"{DEFAULT_SPEC.spec_id} (8 channels x 6 stats, 21 samples at 5.2 Hz); matches this build" in out
    assert "trained on:    3 participant(s): 001, 002, 003" in out and "loads:         yes" in out
    # `info` recognises an artifact instead of calling it "not an fNIRS2RL dataset"
    assert main(["info", str(copy.with_suffix(".skops"))]) == 0
    assert "loads:         yes" in capsys.readouterr().out


def test_inspect_a_broken_artifact_exits_2_with_the_reason(copy, capsys):
    p = copy.with_suffix(".skops")
    p.write_bytes(p.read_bytes()[:100])
    assert main(["inspect", str(copy)]) == 2
    cap = capsys.readouterr()
    assert "loads:         NO" in cap.out and "bin.skops: cannot load" in cap.err


MARKER = "/tmp/neuroloop_pwned_by_a_decoder_pickle"


class _Boom:
    """Unpickling this runs code: what a hostile pickle does."""

    def __reduce__(self):
        import os

        return (os.system, (f"touch {MARKER}",))


def test_a_pickle_model_is_not_unpickled_and_the_error_says_how_to_convert(copy, tmp_path):
    import pickle

    copy.with_suffix(".skops").unlink()
    copy.with_suffix(".joblib").write_bytes(pickle.dumps({"model": _Boom()}))
    import os

    if os.path.exists(MARKER):
        os.unlink(MARKER)
    with pytest.raises(ArtifactError, match=r"bin\.joblib: a joblib \(pickle\) decoder model.*"
                                            r"decoders convert .*bin --trust-pickle"):
        registry.load_artifact(copy)
    assert not os.path.exists(MARKER)  # nothing of the file ran
    assert main(["convert", str(copy)]) == 2  # converting needs the user's explicit trust


def test_a_model_file_holding_untrusted_types_is_refused_naming_them(copy):
    import skops.io as sio

    sio.dump({"model": np.float64(1.0), "regression_confidence": 0.5, "x": ArtifactError("y")},
             copy.with_suffix(".skops"))
    with pytest.raises(ArtifactError, match=r"bin\.skops: holds types this build does not trust: "
                                            r"\['neuroloop_nodes\.decoders\.artifact\.ArtifactError'\]"):
        registry.load_artifact(copy)


def test_convert_turns_a_trusted_legacy_joblib_into_skops(artifact, tmp_path, capsys):
    import joblib

    dec = registry.load_artifact(artifact)
    base = tmp_path / "old"
    (base.with_suffix(".json")).write_text(artifact.with_suffix(".json").read_text())
    joblib.dump({"model": dec.model, "regression_confidence": dec.regression_confidence}, base.with_suffix(".joblib"))
    assert main(["convert", str(base), "--trust-pickle"]) == 0
    again = registry.load_artifact(base)
    x = np.random.default_rng(1).normal(size=(20, DEFAULT_SPEC.n_features))
    np.testing.assert_array_equal(again.decode_batch(x)[1], dec.decode_batch(x)[1])
