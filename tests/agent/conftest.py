"""Agent tests: one torch thread (2 shared cores), denormals flushed."""

import pytest
import torch

torch.set_num_threads(1)
torch.set_flush_denormal(True)


@pytest.fixture
def tiny_cfg():
    """A small, fast LearnerConfig on FetchReach-v4 (no demonstrations)."""
    from neuroloop_nodes.agent.config import LearnerConfig

    return LearnerConfig.from_dict(dict(
        env_id="FetchReach-v4", seed=3, total_steps=1000, torch_threads=1, checkpoint_every_steps=100_000,
        ddpg=dict(actor_hidden=[32, 32], critic_hidden=[32, 32], batch_size=32),
        schedule=dict(unit="steps", every=100, gradient_steps=5),
        replay=dict(capacity=5000), augmentation=dict(condition="none"),
        eval=dict(every_steps=500, n_episodes=2)))
