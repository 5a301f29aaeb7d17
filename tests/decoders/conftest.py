import os

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A --small synthetic dataset (3 passive + 3 active, ~1 min each; a few seconds)."""
    from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset

    out = tmp_path_factory.mktemp("synthetic_small")
    meta = generate_dataset(out, SyntheticConfig.small(seed=3))
    return out, meta
