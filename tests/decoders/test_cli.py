"""Smoke tests of the decoder command line on the small synthetic dataset."""

import json

from neuroloop_nodes.decoders import registry
from neuroloop_nodes.decoders.decoder_cli import main


def test_evaluate_prints_table(small_dataset, tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["evaluate", str(small_dataset[0]), "--task", "passive", "--granularity", "binary",
                 "-q", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "macroF1" in text and "SYNTHETIC" in text and "binary" in text
    res = json.loads(out.read_text())
    assert set(res) == {"in_sample", "crossfit", "calibrated"} and "calibrated" in text
    assert "f1_macro" in res["crossfit"]["binary"]["pooled"] and "001" in res["calibrated"]["binary"]["participants"]


def test_train_saves_loadable_artifact(small_dataset, tmp_path, capsys):
    art = tmp_path / "art" / "ternary_passive"
    assert main(["train", str(small_dataset[0]), "--granularity", "ternary", "--out", str(art), "-q"]) == 0
    dec = registry.load_artifact(art)
    meta = json.loads(art.with_suffix(".json").read_text())
    assert meta["synthetic_data"] is True and "lopo_cv" in meta["metrics"]
    assert dec.granularity.value == "ternary"


def test_bad_dataset_exit_code(tmp_path, capsys):
    assert main(["info", str(tmp_path)]) == 2
    assert "not an fNIRS2RL dataset" in capsys.readouterr().err


def test_info_names_the_sessions_of_the_other_task(small_dataset, capsys):
    """Issue 39: `info DIR` listed the passive sessions and said nothing of the active ones."""
    assert main(["info", str(small_dataset[0])]) == 0
    out = capsys.readouterr().out
    assert "also holds 3 active session(s), not listed above (--task active or --task pooled lists them)" in out
    assert main(["info", str(small_dataset[0]), "--task", "pooled"]) == 0
    assert "also holds" not in capsys.readouterr().out


def test_the_job_options_are_the_sections_fields_and_a_bad_one_is_named(small_dataset, capsys):
    """Issue 38: evaluate/train/info's options come from DecoderJobConfig; its checks name a bad value."""
    assert main(["info", str(small_dataset[0]), "--task", "watching"]) == 2
    assert "decoders info: parameter 'task' must be one of ['passive', 'active', 'pooled'], got 'watching'" \
        in capsys.readouterr().err
    assert main(["evaluate", str(small_dataset[0]), "--scheme", "kfold", "-q"]) == 2
    assert "parameter 'scheme' must be one of ['lopo', 'loso', 'episode'], got 'kfold'" in capsys.readouterr().err
    assert main(["evaluate", str(small_dataset[0]), "--calibration-fraction", "1.5", "-q"]) == 2
    assert "parameter 'calibration_fraction' must be in (0, 1), got 1.5" in capsys.readouterr().err
