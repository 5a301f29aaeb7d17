"""benchmarks/bench_online_decoding.py (issue 41): the online window figures come from a real causal
participant watching real robot episodes, decoded by a real bundle and a calibration-session ridge."""

from __future__ import annotations

import os
import subprocess
import sys

import pandas as pd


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
    assert set(t["decoder"]) == {"bundle", "watch_ridge"} and set(t["delay_s"]) == {5.0, 6.0}
    assert set(t["participant"]) == {"001", "002", "pooled"} and len(t) == 12
    assert t["windows"].min() > 20 and t["online_window_r"].between(-1, 1).all()
    assert t["online_balanced_accuracy"].between(0, 1).all()
    pooled = t[t["participant"] == "pooled"]
    assert (pooled["windows"] == 2 * t[t["participant"] == "001"]["windows"].iloc[0]).all()


def test_the_benchmark_names_a_dataset_that_is_not_generator_v3(small_dataset, repo_root):
    root, _ = small_dataset
    res = subprocess.run([sys.executable, str(repo_root / "benchmarks" / "bench_online_decoding.py"),
                          "--dataset", str(root)], capture_output=True, text=True, timeout=300)
    assert res.returncode != 0 and "generator-v3 dataset" in res.stderr and str(root) in res.stderr
