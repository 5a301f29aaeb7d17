"""Property-based: a FilteredData or LabeledData CSV corrupted in ways nobody wrote down by hand
(cut rows, wrong types, NaN and inf, shuffled or duplicated timestamps, missing or extra columns,
other encodings) either loads or raises DataFormatError naming the file; nothing else escapes."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from neuroloop_nodes.data.loader import DataFormatError, read_filtered, read_labeled

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

CORRUPTIONS = ("cut", "cell", "nan", "inf", "shuffle_time", "duplicate_time", "drop_column", "extra_column",
               "encoding", "truncate_bytes", "empty", "header_only")


@pytest.fixture(scope="module")
def originals(small_dataset):
    root = small_dataset[0]
    return (sorted((root / "fNIRS" / "FilteredData").glob("*.csv"))[0],
            sorted((root / "fNIRS" / "LabeledData").glob("*.csv"))[0])


def corrupt(src, dst, kind: str, data) -> None:
    df = pd.read_csv(src, dtype=str, keep_default_na=False)
    n = len(df)
    cols = [c for c in df.columns if c]
    i = data.draw(st.integers(0, max(n - 1, 0)), label="row")
    col = data.draw(st.sampled_from(cols), label="column")
    if kind == "cut":
        df = df.iloc[: data.draw(st.integers(0, n), label="keep")]
    elif kind == "cell":
        df.loc[i, col] = data.draw(st.sampled_from(["", "abc", "1e999", "[1, 2", "None", "nan", "-", "０"]), label="v")
    elif kind == "nan":
        df.loc[i, col] = "nan"
    elif kind == "inf":
        df.loc[i, col] = data.draw(st.sampled_from(["inf", "-inf", "Infinity"]), label="v")
    elif kind == "shuffle_time" and "time" in df.columns:
        df["time"] = df["time"].sample(frac=1.0, random_state=data.draw(st.integers(0, 99), label="seed")).to_numpy()
    elif kind == "duplicate_time" and "time" in df.columns and n > 1:
        df.loc[i, "time"] = df.loc[max(i - 1, 0) if i else 1, "time"]
    elif kind == "drop_column":
        df = df.drop(columns=[col])
    elif kind == "extra_column":
        df[data.draw(st.text(min_size=1, max_size=8), label="name")] = "x"
    if kind == "encoding":
        text = df.to_csv(index=False)
        dst.write_bytes(text.encode(data.draw(st.sampled_from(["utf-16", "latin-1", "utf-8-sig", "cp1252"]),
                                              label="encoding"), errors="replace"))
    elif kind == "truncate_bytes":
        raw = src.read_bytes()
        dst.write_bytes(raw[: data.draw(st.integers(0, len(raw)), label="bytes")])
    elif kind == "empty":
        dst.write_bytes(b"")
    elif kind == "header_only":
        dst.write_text(",".join(df.columns) + "\n")
    else:
        df.to_csv(dst, index=False)


def _loads_or_names_the_file(src, tmp_path, kind, data, read):
    """The corrupted copy's read result, or None after checking the error names the file."""
    dst = tmp_path / src.name
    corrupt(src, dst, kind, data)
    try:
        return read(dst)
    except DataFormatError as exc:
        assert str(dst) in str(exc) and exc.file == str(dst)
        return None


@SETTINGS
@given(kind=st.sampled_from(CORRUPTIONS), data=st.data())
def test_a_corrupted_filtered_csv_loads_or_names_the_file(originals, tmp_path, kind, data):
    got = _loads_or_names_the_file(originals[0], tmp_path, kind, data, lambda p: read_filtered(p, expect_pid="001"))
    if got is not None:
        times, vals, _ = got
        assert len(times) == len(vals) >= 2 and (times[1:] > times[:-1]).all()
        assert pd.notna(vals).all()


@SETTINGS
@given(kind=st.sampled_from(CORRUPTIONS), data=st.data())
def test_a_corrupted_labeled_csv_loads_or_names_the_file(originals, tmp_path, kind, data):
    df = _loads_or_names_the_file(originals[1], tmp_path, kind, data, lambda p: read_labeled(p, expect_pid="001"))
    if df is not None:
        assert set(df["binary_optimal"].unique()) <= {0, 1}


def test_the_untouched_files_load(originals, tmp_path):
    for src in originals:
        shutil.copy(src, tmp_path / src.name)
    read_filtered(tmp_path / originals[0].name, expect_pid="001")
    read_labeled(tmp_path / originals[1].name, expect_pid="001")
