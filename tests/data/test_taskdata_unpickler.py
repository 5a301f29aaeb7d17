"""A TaskData pickle is data (issue 39): loading a dataset never runs what a crafted file names."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pandas as pd
import pytest

from neuroloop_nodes.data.errors import DataFormatError
from neuroloop_nodes.data.taskdata import read_taskdata


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):  # what a hostile file carries: a call made while it is unpickled
        return (os.system, (f"touch {self.marker}",))


def test_a_crafted_taskdata_file_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "001_FW_091424.pickle"
    path.write_bytes(pickle.dumps({0: {"timestamps": _Payload(marker)}, "NumberOfDemos": 1}))
    with pytest.raises(DataFormatError, match=r"001_FW_091424\.pickle.*posix\.system|001_FW_091424\.pickle.*os\.system"):
        read_taskdata(path)
    assert not marker.exists()
    path.write_bytes(pickle.dumps({0: {"x": eval}}))  # builtins.eval by reference
    with pytest.raises(DataFormatError, match="builtins.eval"):
        read_taskdata(path)
    path.write_bytes(b"\x80\x04not a pickle")
    with pytest.raises(DataFormatError, match="not a readable TaskData pickle"):
        read_taskdata(path)


def test_the_data_a_taskdata_file_holds_still_loads(small_dataset, tmp_path):
    """numpy arrays, numpy scalars and pandas timestamps (the synthetic sessions' and the recordings')
    load as before: the same episodes as pickle.load gives."""
    root, _ = small_dataset
    files = sorted((root / "TaskData").glob("*.pickle"))
    assert files
    for f in files[:3]:
        with f.open("rb") as fh:
            plain = pickle.load(fh)  # noqa: S301 - the test's own dataset, to compare with
        got = read_taskdata(f)
        keys = sorted(k for k in plain if isinstance(k, (int, np.integer)))
        assert len(got.episodes) == len(keys)
        for ep, k in zip(got.episodes, keys):
            np.testing.assert_array_equal(ep.states, np.asarray([np.asarray(x, np.float64).reshape(-1) for x in plain[k]["states"]]))
    extra = tmp_path / "extra_types.pickle"  # the types a recording's pickle holds build, nothing refused
    ok = {"t": pd.Timestamp("2024-09-14 10:00"), "s": np.float64(1.5), "d": np.dtype("float32"), "a": np.arange(3)}
    extra.write_bytes(pickle.dumps(ok))
    assert read_taskdata(extra).episodes == []
