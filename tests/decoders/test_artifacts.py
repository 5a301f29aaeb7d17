"""Decoder artifacts: truncated files and edited metadata are refused naming the file; `inspect` reports one."""

import json

import numpy as np
import pytest

from neuroloop_nodes.data.features import DEFAULT_SPEC
from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.cli import main
from neuroloop_nodes.decoders.mlp import ArtifactError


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
    for suffix in (".json", ".joblib"):
        (tmp_path / f"bin{suffix}").write_bytes(artifact.with_suffix(suffix).read_bytes())
    return tmp_path / "bin"


def test_intact_artifact_loads(copy):
    assert registry.load_artifact(copy).granularity.value == "binary"


def test_truncated_joblib_names_the_file(copy):
    p = copy.with_suffix(".joblib")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    with pytest.raises(ArtifactError, match=r"bin\.joblib: cannot load the decoder model .*truncated or corrupt"):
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
    assert main(["info", str(copy.with_suffix(".joblib"))]) == 0
    assert "loads:         yes" in capsys.readouterr().out


def test_inspect_a_broken_artifact_exits_2_with_the_reason(copy, capsys):
    p = copy.with_suffix(".joblib")
    p.write_bytes(p.read_bytes()[:100])
    assert main(["inspect", str(copy)]) == 2
    cap = capsys.readouterr()
    assert "loads:         NO" in cap.out and "bin.joblib: cannot load" in cap.err
