"""Experiments tests: one torch thread, tiny budgets; fake trials only for runner mechanics."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def fake_sweep():
    """A sweep of 6 trials for runner-mechanics tests (trial functions in fake_trials.py)."""
    from neuroloop_nodes.experiments.sweep import SweepSpec

    return SweepSpec.from_dict({
        "name": "fake", "seeds": [0, 1],
        "base": {"total_steps": 1000, "eval": {"every_steps": 200, "n_episodes": 2}},
        "studies": {"main": {"condition": ["baseline", "q_augmentation", "all"]}},
    })
