"""benchmarks/bench_online_decoding.py (issue 41): the online window figures come from a real causal
participant watching real robot episodes, decoded by a real bundle and a calibration-session ridge."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest


def test_the_online_decoding_benchmark_writes_its_table(small_v3_dataset, repo_root, tmp_path):
    root, _ = small_v3_dataset
    out = tmp_path / "online.csv"
    res = subprocess.run([sys.executable, str(repo_root / "benchmarks" / "bench_online_decoding.py"),
                          "--dataset", str(root), "--participants", "001,002", "--episodes", "6",
                          "--calibration-episodes", "8", "--delays", "5,6", "--csv", str(out)],
                         capture_output=True, text=True, timeout=600, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert res.returncode == 0, res.stderr[-2000:]
    t = pd.read_csv(out)
    assert list(t.columns) == ["participant", "decoder", "fitting", "delay_s", "windows", "online_window_r",
                               "online_balanced_accuracy", "loso_macro_f1", "machine"]
    assert set(t["fitting"]) == {"calibrated", "watch"} and set(t["delay_s"]) == {5.0, 6.0}
    assert set(t["participant"]) == {"001", "002", "pooled"} and len(t) == 18  # bundle, watch, sequence
    assert set(t["decoder"]) == {"per_participant lda", "sequence ridge lag3"}
    assert t["windows"].min() > 20 and t["online_window_r"].between(-1, 1).all()
    assert t["online_balanced_accuracy"].between(0, 1).all()
    keys = ["decoder", "fitting", "delay_s"]
    per = t[t["participant"] != "pooled"].groupby(keys)["windows"].sum()
    assert t[t["participant"] == "pooled"].set_index(keys)["windows"].sort_index().equals(per.sort_index())


def test_the_benchmark_names_a_dataset_that_is_not_generator_v3(small_dataset, repo_root):
    root, _ = small_dataset
    res = subprocess.run([sys.executable, str(repo_root / "benchmarks" / "bench_online_decoding.py"),
                          "--dataset", str(root)], capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "generator-v3 dataset" in res.stderr and str(root) in res.stderr


def test_a_calibration_session_decoder_is_a_bundle_that_records_its_delay(small_v3_dataset, repo_root, tmp_path):
    """./nl decoders calibrate (sources/calibration.py): per participant a ridge fitted on their own
    session watching scripted robot episodes; the artifact loads as a per-participant bundle, routes
    each participant's windows to their member, and the closed loop refuses it at another delay."""
    from neuroloop_nodes.configbase import ConfigError
    from neuroloop_nodes.decoders.registry import load_artifact
    from neuroloop_nodes.loop.feedback import check_decoder_delay
    from neuroloop_nodes.sources.calibration import main

    root, _ = small_v3_dataset
    out = tmp_path / "watch"
    assert main([str(root), "--out", str(out), "--haemodynamic-delay-s", "7", "--episodes", "6", "--participants", "001,002"]) == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["fitting"] == "watch" and meta["delay_s"] == 7.0 and sorted(meta["participants"]) == ["001", "002"]
    dec = load_artifact(str(out))
    assert dec.fitting == "watch" and dec.model_for("001", "001_RW", 1e9) is dec.members["001"].model
    assert dec.model_for("003", "003_RW", 0.0) is dec.everyone
    x = np.zeros((2, dec.feature_spec.n_features))
    cls, conf, _, err = dec.decode_windows(x, ["001", "002"], ["001_RW", "002_RW"], [0.0, 0.0])
    assert np.all(np.isfinite(err)) and list(cls) == [-1, -1]
    check_decoder_delay(str(out), 7.0)
    with pytest.raises(ConfigError, match=r"fitted with windows attributed 7 s .* closed_loop.haemodynamic_delay_s is 5"):
        check_decoder_delay(str(out), 5.0)


def test_calibrate_options_are_the_sessions_fields_and_a_bad_one_is_named(small_v3_dataset, tmp_path, capsys):
    """Issue 38: ./nl decoders calibrate's options come from CalibrationConfig, whose checks name a bad value."""
    from neuroloop_nodes.sources.calibration import main

    root, _ = small_v3_dataset
    assert main([str(root), "--out", str(tmp_path / "x"), "--participants", "042", "--episodes", "2"]) == 2
    assert "participants ['042']" in capsys.readouterr().err
    assert main([str(root), "--out", str(tmp_path / "x"), "--lags", "-1"]) == 2
    assert "parameter 'lags' must be in [0, inf], got -1" in capsys.readouterr().err
    assert main([str(root), "--out", str(tmp_path / "x"), "--haemodynamic-delay-s", "90"]) == 2
    assert "parameter 'haemodynamic_delay_s' must be in [0, 60], got 90.0" in capsys.readouterr().err
    assert main([str(root), "--out", str(tmp_path / "x"), "--granularity", "fine"]) == 2
    assert "parameter 'granularity' must be binary, ternary or continuous, got 'fine'" in capsys.readouterr().err


def test_calibrate_without_a_delay_fits_at_the_closed_loops_own(small_v3_dataset, tmp_path):
    """A calibration-session decoder made with the defaults is one the default closed loop accepts (the
    default delay was 7 s while the loop's is 5 s, so the default artifact was refused)."""
    from neuroloop_nodes.loop.feedback import ClosedLoopConfig, check_decoder_delay
    from neuroloop_nodes.sources.calibration import main

    root, _ = small_v3_dataset
    out = tmp_path / "watch_default"
    assert main([str(root), "--out", str(out), "--episodes", "2", "--participants", "001"]) == 0
    assert json.loads(out.with_suffix(".json").read_text())["delay_s"] == ClosedLoopConfig().haemodynamic_delay_s
    check_decoder_delay(str(out), ClosedLoopConfig().haemodynamic_delay_s)
