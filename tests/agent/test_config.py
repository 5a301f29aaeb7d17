import pytest

from neuroloop_nodes.agent.config import ConfigError, LearnerConfig
from neuroloop_nodes.agent.schedule import ScheduleConfig


def test_defaults_are_the_reference_values():
    c = LearnerConfig()
    d = c.ddpg
    assert d.actor_hidden == (256, 256, 256) and d.critic_hidden == (512, 512, 512)
    assert (d.actor_lr, d.critic_lr, d.gamma, d.polyak, d.batch_size) == (1e-3, 1e-3, 0.98, 0.95, 256)
    assert (d.action_l2, d.noise_eps, d.random_eps, d.clip_obs, d.clip_target) == (1.0, 0.2, 0.3, 5.0, True)
    assert c.replay.her_k == 4 and abs(c.replay.future_p - 0.8) < 1e-12 and c.replay.capacity == 1_000_000
    assert c.max_episode_steps == 50 and c.eval.every_steps == 10_000 and c.eval.n_episodes == 25
    assert (c.schedule.unit, c.schedule.every, c.schedule.gradient_steps) == ("episodes", 20, 10)
    a = c.augmentation
    assert a.mu_reward == (0.0, -0.5, -1.0) and a.mu_priority == (1.0, -0.1, -1.0) and a.mu_q == (1.0, -0.1, -1.0)


def test_schedule_presets():
    assert ScheduleConfig.preset("paper").updates_per_step(50) == pytest.approx(10 / 1000)
    assert ScheduleConfig.preset("her").updates_per_step(50) == pytest.approx(0.4)
    with pytest.raises(ConfigError, match="paper"):
        ScheduleConfig.preset("fast")


@pytest.mark.parametrize("key, value, needle", [
    ("ddpg.gamma", 1.0, r"ddpg.gamma' must be in \[0, 1\)"),
    ("ddpg.polyak", 1.5, r"ddpg.polyak' must be in \[0, 1\]"),
    ("ddpg.batch_size", 0, r"ddpg.batch_size' must be in \[1, 65536\]"),
    ("replay.alpha", -0.1, r"replay.alpha' must be in \[0, 1\]"),
    ("demos.finetune_threshold", 1.2, r"demos.finetune_threshold' must be in \[0, 1\]"),
    ("augmentation.condition", "magic", r"augmentation.condition' must be one of"),
    ("augmentation.mu_q", [1.0], r"augmentation.mu_q' must have at least 2 entries"),
    ("ddpg.actor_hidden", [256, 0], r"ddpg.actor_hidden' must be a non-empty list"),
    ("env_id", "Hopper-v4", r"'env_id' must be one of"),
    ("replay.capacity", 10, r"replay.capacity' must be >= max_episode_steps"),
])
def test_out_of_range_names_field_and_range(key, value, needle):
    with pytest.raises(ConfigError, match=needle):
        LearnerConfig().with_overrides({key: value})


def test_unknown_and_mistyped_keys():
    with pytest.raises(ConfigError, match="ddpg.gama"):
        LearnerConfig.from_dict({"ddpg": {"gama": 0.9}})
    with pytest.raises(ConfigError, match="must be a number"):
        LearnerConfig.from_dict({"ddpg": {"gamma": "high"}})
    with pytest.raises(ConfigError, match="unknown configuration key"):
        LearnerConfig().with_overrides({"nope.x": 1})


def test_yaml_round_trip(tmp_path):
    import yaml

    c = LearnerConfig().with_overrides({"schedule.unit": "steps", "augmentation.condition": "all"})
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(c.to_dict()))
    assert LearnerConfig.from_yaml(p) == c


def test_online_feedback_refuses_a_pipelined_schedule_wherever_the_config_is_made():
    """The feedback source hands episodes over one at a time; a pipelined cycle would train them before
    their feedback came. One check, in the config, so the trainer, a sweep and a checkpoint all meet it."""
    with pytest.raises(ConfigError, match=r"'schedule.overlap' is true with feedback.mode shuffled"):
        LearnerConfig.from_dict({"feedback": {"mode": "shuffled"}, "schedule": {"overlap": True}})
    assert LearnerConfig.from_dict({"feedback": {"mode": "off"}, "schedule": {"overlap": True}}).schedule.overlap
