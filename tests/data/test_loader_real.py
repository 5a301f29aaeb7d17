"""The loader reads the two real fNIRS2RL excerpts (skipped when ../shared is absent)."""

import numpy as np
import pandas as pd
import pytest

from neuroloop_nodes.data.features import CHANNELS
from neuroloop_nodes.data.loader import estimate_clock_offset, load_dataset, parse_array, read_filtered, read_labeled

pytestmark = pytest.mark.realdata


@pytest.fixture()
def real_layout(fnirs2rl_fixtures, tmp_path):
    """The excerpts linked (not copied) into the real directory layout."""
    f = tmp_path / "fNIRS" / "FilteredData"
    lab = tmp_path / "fNIRS" / "LabeledData"
    f.mkdir(parents=True)
    lab.mkdir(parents=True)
    (f / "002_RW_processed.csv").symlink_to(fnirs2rl_fixtures / "002_RW_processed.head.csv")
    (lab / "002_RW_LabeledData.csv").symlink_to(fnirs2rl_fixtures / "002_RW_LabeledData.excerpt.csv")
    return tmp_path


def test_filtered_excerpt(fnirs2rl_fixtures):
    times, values, df = read_filtered(fnirs2rl_fixtures / "002_RW_processed.head.csv", expect_pid="002")
    assert len(times) == 41 and values.shape == (41, 8)
    assert [c for c in df.columns if c in CHANNELS] == list(CHANNELS)
    # nanosecond timestamp preserved
    assert pd.Timestamp(int(round(times[0] * 1e9))) == pd.Timestamp("2024-09-14 18:17:22.391887872")
    assert values[0, 0] == pytest.approx(1.8864598842995375)
    assert values[0, 6] == pytest.approx(-41.282200456604784)  # R_O_DSphi: the large phase channel
    assert np.all(np.diff(times) > 0)
    # bursty: many ~65 ms steps and some ~0.9 s gaps; 5.2 Hz on average
    assert 4.5 < (len(times) - 1) / (times[-1] - times[0]) < 5.8


def test_labeled_excerpt(fnirs2rl_fixtures):
    df = read_labeled(fnirs2rl_fixtures / "002_RW_LabeledData.excerpt.csv", expect_pid="002")  # pid is "2" here
    assert list(df.index) == [1, 2, 9, 12, 14, 16]
    assert df["continuous_optimal"].iloc[0] == pytest.approx(1.3481628894805908)
    assert df["binary_optimal"].tolist() == [0] * 6 and df["discrete_optimal"].tolist() == [0] * 6
    assert df["episode"].tolist() == [0, 0, 0, 0, 1, 1]
    state = parse_array(df["states"].iloc[0])
    assert state.shape == (25,) and state[0] == pytest.approx(1.20331432)
    assert parse_array(df["actions"].iloc[0]).shape == (4,)


def test_clock_offset_002_rw(fnirs2rl_fixtures):
    df = read_labeled(fnirs2rl_fixtures / "002_RW_LabeledData.excerpt.csv")
    off, method = estimate_clock_offset(df)
    assert 100.0 < off < 102.0, off  # about 101 s in 002_RW
    assert "median" in method


def test_load_dataset_real_layout(real_layout):
    ds = load_dataset(real_layout, "passive")
    assert not ds.skipped and not ds.synthetic
    (s,) = ds.sessions
    assert (s.participant, s.condition) == ("002", "RW")
    assert 100.0 < s.clock_offset_s < 102.0
    labelled = np.isfinite(s.sample_labels["binary"])
    assert labelled.sum() == 6  # the six excerpt rows found their FilteredData rows by timestamp
    assert np.flatnonzero(labelled).tolist() == [1, 2, 9, 12, 16, 18]  # 'Unnamed: 0' of the excerpt
    assert "101" in ds.report() or "100." in ds.report()
