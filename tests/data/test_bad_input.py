"""Bad input gets a clear error naming file, row and column; partial datasets load what is valid."""

import shutil

import numpy as np
import pandas as pd
import pytest

from neuroloop_nodes.data.features import FeatureError, compute_features, make_windows
from neuroloop_nodes.data.loader import DataFormatError, load_dataset, read_filtered


@pytest.fixture()
def copy_dataset(small_dataset, tmp_path):
    dst = tmp_path / "ds"
    shutil.copytree(small_dataset[0], dst)
    return dst


def _filtered(root, key="002_RW"):
    return root / "fNIRS" / "FilteredData" / f"{key}_processed.csv"


def test_missing_channel(copy_dataset):
    p = _filtered(copy_dataset)
    pd.read_csv(p, index_col=0).drop(columns=["R_D_DSphi"]).to_csv(p)
    with pytest.raises(DataFormatError, match=r"002_RW_processed\.csv: column 'R_D_DSphi': required column missing"):
        read_filtered(p)


def test_nan_value(copy_dataset):
    p = _filtered(copy_dataset)
    df = pd.read_csv(p, index_col=0)
    df.loc[17, "L_D_DSI"] = np.nan
    df.to_csv(p)
    with pytest.raises(DataFormatError, match=r"002_RW_processed\.csv: row 17, column 'L_D_DSI': value is NaN"):
        read_filtered(p)


def test_non_monotonic_clock(copy_dataset):
    p = _filtered(copy_dataset)
    df = pd.read_csv(p, index_col=0)
    df.loc[30, "time"] = df.loc[10, "time"]
    df.to_csv(p)
    with pytest.raises(DataFormatError, match=r"row 30, column 'time': timestamps must increase strictly"):
        read_filtered(p)


def test_short_window():
    with pytest.raises(FeatureError, match=r"shape \(21, 8\)"):
        compute_features(np.zeros((20, 8)))
    with pytest.raises(FeatureError, match="NaN"):
        w = np.zeros((21, 8))
        w[3, 2] = np.nan
        compute_features(w)
    # a session shorter than one window yields no windows rather than a short one
    t = np.arange(15) / 5.2
    assert len(make_windows(t, np.zeros((15, 8)))) == 0


def test_partial_dataset_reports_skipped(copy_dataset):
    p = _filtered(copy_dataset, "003_RW")
    df = pd.read_csv(p, index_col=0)
    df["R_O_DSI"] = df["R_O_DSI"].astype(object)
    df.loc[5, "R_O_DSI"] = "oops"
    df.to_csv(p)
    (copy_dataset / "fNIRS" / "FilteredData" / "001_RW_processed.csv").unlink()
    ds = load_dataset(copy_dataset, "passive")
    assert [s.key for s in ds.sessions] == ["002_RW"]
    skipped = dict(ds.skipped)
    assert "row 5, column 'R_O_DSI'" in skipped["003_RW"]
    assert skipped["001_RW"] == "no FilteredData file"
    assert "skipped 003_RW" in ds.report()


def test_duplicate_files_pick_deterministically(copy_dataset):
    src = _filtered(copy_dataset)
    shutil.copy(src, src.with_name("002_RW_processed (1).csv"))
    ds = load_dataset(copy_dataset, "passive", participants=[2])
    (s,) = ds.sessions
    assert s.filtered_path.name == "002_RW_processed.csv"
    assert any("using 002_RW_processed.csv" in n for n in ds.notes)


def test_not_a_dataset(tmp_path):
    with pytest.raises(DataFormatError, match="not an fNIRS2RL dataset"):
        load_dataset(tmp_path)
