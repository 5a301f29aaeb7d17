"""Decoded demonstrations are cached per dataset contents: a regenerated dataset at the same path is refused,
with both keys named, instead of training on the old data's labels."""

import json
import shutil

import pytest

from neuroloop_nodes.agent.config import DemoConfig
from neuroloop_nodes.agent.demos import configured_demonstrations
from neuroloop_nodes.data.loader import SYNTHETIC_MARKER


def test_cache_is_reused_and_refused_for_other_contents(small_dataset, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(small_dataset[0], data)
    cfg = DemoConfig(dataset_dir=str(data), cache_file=str(tmp_path / "demos.pkl"), task="passive",
                     granularity="binary", decoder="lda")
    first = configured_demonstrations(cfg, "FetchPickAndPlace-v4", 50, seed=0)
    mtime = (tmp_path / "demos.pkl").stat().st_mtime_ns
    again = configured_demonstrations(cfg, "FetchPickAndPlace-v4", 50, seed=0)
    assert (tmp_path / "demos.pkl").stat().st_mtime_ns == mtime  # read, not rewritten
    assert [e.episode_id for e, _ in again] == [e.episode_id for e, _ in first]
    marker = json.loads((data / SYNTHETIC_MARKER).read_text())
    marker["config"]["seed"] = 99  # as if regenerated with another seed
    (data / SYNTHETIC_MARKER).write_text(json.dumps(marker))
    with pytest.raises(ValueError, match=r"demos\.pkl: cached demonstrations were decoded with .*'dataset'"):
        configured_demonstrations(cfg, "FetchPickAndPlace-v4", 50, seed=0)
