"""Shared test set-up: CPU-friendly torch, safe ROS environment."""

import os
from pathlib import Path

import pytest

# Never let DDS leave loopback, and type-check message fields.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = REPO.parent / "shared" / "fixtures" / "fnirs2rl"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def fnirs2rl_fixtures() -> Path:
    if not SHARED_FIXTURES.is_dir():
        pytest.skip("../shared/fixtures/fnirs2rl not present")
    return SHARED_FIXTURES


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A --small synthetic dataset (3 passive + 3 active, ~1 min each; a few seconds), made once per run."""
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = tmp_path_factory.mktemp("synthetic_small")
    meta = generate_dataset(out, SyntheticConfig.small(seed=3))
    return out, meta
