"""Real fNIRS2RL file-name and content variants: loaded or listed in ``skipped``, never dropped silently.

Issue 12: the public dataset names some FilteredData files PID_processed_COND.csv
and adds suffixes (008_FW_processed_o.csv, 013_processed_FW_b.csv,
015_processed_RW_o.csv); MARKER may hold 0 instead of TASK_BEGIN; TaskData
dates are MMDDYY; a session can be shorter than one window.
"""

import datetime
import shutil
import warnings

import pandas as pd
import pytest

from neuroloop_nodes.data.loader import (estimate_clock_offset, load_dataset, parse_filtered_name,
                                         taskdata_date)
from neuroloop_nodes.decoders.decoder_cli import main as decoders_main


@pytest.fixture()
def ds_copy(small_dataset, tmp_path):
    dst = tmp_path / "ds"
    shutil.copytree(small_dataset[0], dst)
    return dst


def _fdir(root):
    return root / "fNIRS" / "FilteredData"


def test_parse_filtered_name_both_spellings():
    assert parse_filtered_name("002_RW_processed.csv") == ("002", "RW", "")
    assert parse_filtered_name("008_FW_processed_o.csv") == ("008", "FW", "_o")
    assert parse_filtered_name("013_processed_FW_b.csv") == ("013", "FW", "_b")
    assert parse_filtered_name("015_processed_RW_o.csv") == ("015", "RW", "_o")
    assert parse_filtered_name("notes.txt") is None


def test_taskdata_dates_are_mmddyy():
    assert taskdata_date("002_FW_091424.pickle") == datetime.date(2024, 9, 14)
    with pytest.raises(ValueError, match=r"002_RW_140924\.pickle: '140924' is not a valid MMDDYY"):
        taskdata_date("002_RW_140924.pickle")  # DDMMYY spelling: month 14 does not exist


def test_the_baseline_small_dataset_skips_nothing(small_dataset):
    ds = load_dataset(small_dataset[0], "pooled")
    assert ds.skipped == [] and len(ds.sessions) == 6


def test_variant_names_load_or_are_listed(ds_copy):
    fd = _fdir(ds_copy)
    # 001_RW only as PID_processed_COND with a suffix; 002_RW in the other spelling; 003_RW untouched
    (fd / "001_RW_processed.csv").rename(fd / "015_processed_RW_o.csv".replace("015", "001"))
    (fd / "002_RW_processed.csv").rename(fd / "002_processed_RW.csv")
    # a non-robot condition in both spellings and a stray file
    shutil.copy(fd / "003_RW_processed.csv", fd / "008_FW_processed_o.csv")
    shutil.copy(fd / "003_RW_processed.csv", fd / "013_processed_FW_b.csv")
    (fd / "README.txt").write_text("not data")
    ds = load_dataset(ds_copy, "passive")
    assert [s.key for s in ds.sessions] == ["001_RW", "002_RW", "003_RW"]
    by_key = {s.key: s for s in ds.sessions}
    assert by_key["001_RW"].filtered_path.name == "001_processed_RW_o.csv"
    assert by_key["002_RW"].filtered_path.name == "002_processed_RW.csv"
    skipped = dict(ds.skipped)
    assert "008_FW" in skipped and "not a robot-domain condition" in skipped["008_FW"]
    assert "008_FW_processed_o.csv" in skipped["008_FW"]
    assert "013_FW" in skipped and "013_processed_FW_b.csv" in skipped["013_FW"]
    assert "matches no FilteredData pattern" in skipped["fNIRS/FilteredData/README.txt"]
    assert "skipped 008_FW" in ds.report()


def test_suffixed_name_loses_to_the_plain_one(ds_copy):
    fd = _fdir(ds_copy)
    shutil.copy(fd / "002_RW_processed.csv", fd / "002_processed_RW_o.csv")
    ds = load_dataset(ds_copy, "passive", participants=[2])
    (s,) = ds.sessions
    assert s.filtered_path.name == "002_RW_processed.csv"
    assert any("002_processed_RW_o.csv" in n and "using 002_RW_processed.csv" in n for n in ds.notes)


def test_marker_zero_fallback_says_what_it_used(ds_copy):
    """No LabeledData and MARKER 0: the offset comes from row 0 and the method says so."""
    (ds_copy / "fNIRS" / "LabeledData" / "002_RW_LabeledData.csv").unlink()
    p = _fdir(ds_copy) / "002_RW_processed.csv"
    df = pd.read_csv(p, index_col=0)
    df["MARKER"] = 0
    df.to_csv(p)
    ds = load_dataset(ds_copy, "passive", participants=[2])
    (s,) = ds.sessions
    assert "TASK_BEGIN" not in s.clock_offset_method.replace("no sample marked TASK_BEGIN", "")
    assert s.clock_offset_method.startswith("first fNIRS sample - first task timestamp")
    assert "'0'" in s.clock_offset_method
    assert any("not a TASK_BEGIN marker" in n for n in ds.notes)


def test_task_begin_fallback_uses_the_marked_row():
    times = pd.Series([10.0, 11.0, 12.0]).to_numpy()
    off, method = estimate_clock_offset(None, times, pd.Series(["x", "TASK_BEGIN", "TASK_BEGIN"]), 1.0)
    assert off == 10.0 and method == "first TASK_BEGIN fNIRS sample - first task timestamp"
    off, method = estimate_clock_offset(None, times, pd.Series(["0", "0", "0"]), 1.0)
    assert off == 9.0 and "no sample marked TASK_BEGIN" in method


def _shorten(root, key, n=10):
    p = _fdir(root) / f"{key}_processed.csv"
    pd.read_csv(p, index_col=0).iloc[:n].to_csv(p)


def test_session_shorter_than_a_window_warns(ds_copy):
    _shorten(ds_copy, "002_RW")
    with pytest.warns(UserWarning, match="002_RW: session 002_RW_processed.csv is shorter than one"):
        ds = load_dataset(ds_copy, "passive")
    assert any("002_RW" in n and "yields no windows" in n for n in ds.notes)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_dataset(ds_copy, "passive", participants=[1, 3])  # the others load without warning


def test_evaluate_with_one_group_is_a_clear_error(ds_copy, capsys):
    for key in ("001_RW", "002_RW"):
        _shorten(ds_copy, key)
    with pytest.warns(UserWarning):
        rc = decoders_main(["evaluate", str(ds_copy), "--task", "passive", "--granularity", "binary", "-q"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "lopo cross-validation needs windows from at least 2 participants" in err
    assert "003" in err and "001_RW" in err and "002_RW" in err and "no labelled windows" in err
    assert "Traceback" not in err
