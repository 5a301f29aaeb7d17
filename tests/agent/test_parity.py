"""Each reference-parity switch, checked on hand-made inputs against the
reference code's definition (and our own default beside it)."""

import numpy as np
import pytest
import torch

from neuroloop_nodes.agent.augmentation import classifier_bonus, regressor_bonus
from neuroloop_nodes.agent.config import PROFILES, ConfigError, DDPGConfig, LearnerConfig
from neuroloop_nodes.agent.ddpg import DDPG
from neuroloop_nodes.agent.replay import SOURCES, Batch

from test_replay import buf, make_ep  # tests/agent is on sys.path (rootdir-relative, no package)


# -- profiles -----------------------------------------------------------------------------
def test_profile_fills_every_switch_and_explicit_keys_win():
    ref = LearnerConfig.from_dict({"profile": "reference"})
    ours = LearnerConfig.from_dict({})
    for key, value in PROFILES["reference"].items():
        section, name = key.split(".")
        assert getattr(getattr(ref, section), name) == value, key
        assert getattr(getattr(ours, section), name) == PROFILES["neuroloop"][key], key
    assert LearnerConfig() == ours  # the dataclass defaults are the neuroloop profile
    # the profiles list only what differs: where we agree, the reference profile gets the shared default
    assert set(PROFILES["reference"]) == set(PROFILES["neuroloop"])
    assert all(PROFILES["reference"][k] != PROFILES["neuroloop"][k] for k in PROFILES["reference"])
    assert (ref.augmentation.binary_mapping, ref.augmentation.continuous_mapping) == ("index", "reference")
    assert ref.augmentation.q_bonus_on_relabelled and ref.replay.keep_demonstrations
    assert ref.schedule.updates_during_injection
    mixed = LearnerConfig.from_dict({"profile": "reference", "replay": {"alpha": 0.7}})
    assert mixed.replay.alpha == 0.7 and mixed.replay.priority_mode == "episode_static"
    # a round trip keeps the resolved values; switching profile by override resets them
    assert LearnerConfig.from_dict(mixed.to_dict()) == mixed
    back = mixed.with_overrides({"profile": "neuroloop"})
    assert back.replay.priority_mode == "td" and back.replay.alpha == 0.6
    with pytest.raises(ConfigError, match="profile"):
        LearnerConfig.from_dict({"profile": "paper"})
    with pytest.raises(ConfigError, match="binary_mapping"):
        LearnerConfig.from_dict({"augmentation": {"binary_mapping": "mu"}})


# -- label mappings ---------------------------------------------------------------------------
def test_binary_mapping_last_vs_reference_index():
    mu = (1.0, -0.1, -1.0)
    y, c = np.array([0, 1, -1]), np.array([0.8, 0.6, 0.9])
    last, m = classifier_bonus(y, c, mu, "binary", "last")
    index, _ = classifier_bonus(y, c, mu, "binary", "index")
    np.testing.assert_allclose(last, [0.8, -0.6, 0.0], rtol=1e-6)
    np.testing.assert_allclose(index, [0.8, -0.06, 0.0], rtol=1e-6)  # the paper's mu[y]
    assert m.tolist() == [True, True, False]


def test_continuous_mapping_reference_is_one_minus_two_e_times_mu0():
    mu = (1.0, -0.1, -1.0)
    e = np.array([0.0, 0.25, 0.5, 1.0, np.nan])
    ref, m = regressor_bonus(e, mu, "reference")
    np.testing.assert_allclose(ref[:4], [1.0, 0.5, 0.0, -1.0], atol=1e-6)
    ours, _ = regressor_bonus(e, mu, "interp")
    # |2e-1| * interp: 1*1, 0.5*interp(0.25)=0.5*0.45, 0, 1*(-1)
    np.testing.assert_allclose(ours[:4], [1.0, 0.225, 0.0, -1.0], atol=1e-6)
    assert m.tolist() == [True] * 4 + [False] and ref[4] == 0 and ours[4] == 0


# -- Q bonus reach and clip order ---------------------------------------------------------------
def _batch(q_bonus, q_mask):
    n = len(q_bonus)
    z = np.zeros((n, 25), np.float32)
    return Batch(obs=z, goal=np.zeros((n, 3), np.float32), action=np.zeros((n, 4), np.float32),
                 reward=np.zeros(n, np.float32), next_obs=z, weight=np.ones(n, np.float32), index=np.arange(n),
                 relabelled=np.zeros(n, bool), q_bonus=np.asarray(q_bonus, np.float32), q_mask=np.asarray(q_mask),
                 next_goal_reached=np.zeros(n, bool))


@pytest.mark.parametrize("in_clip", [False, True])
def test_q_bonus_inside_or_after_the_clip(in_clip):
    cfg = LearnerConfig.from_dict({"augmentation": {"condition": "q_augmentation", "q_bonus_in_clip": in_clip}})
    agent = DDPG(25, 3, 4, 1.0, DDPGConfig(), cfg.augmentation)
    raw = torch.tensor([-0.5, -10.0, -49.8, -3.0])
    y = agent.q_target(raw, _batch([1.0, 1.0, -1.0, 1.0], [True, True, True, False])).numpy()
    if in_clip:  # reference: clip(y + b)
        np.testing.assert_allclose(y, [0.0, -9.0, -50.0, -3.0], atol=1e-6)
    else:  # ours: clip(y) + b, so an optimal step may exceed 0
        np.testing.assert_allclose(y, [0.5, -9.0, -50.8, -3.0], atol=1e-5)


@pytest.mark.parametrize("on_relabelled", [False, True])
def test_q_bonus_reach_under_relabelling(on_relabelled):
    b = buf(her_k=4, q_bonus_on_relabelled=on_relabelled)
    ep = make_ep()
    bonus = np.zeros((10, 3), np.float32)
    bonus[:, 2] = 0.7
    mask = np.zeros((10, 3), bool)
    mask[:, 2] = True
    b.add_episode(ep, bonus, mask, source="demonstration")
    batch = b.sample(400, np.random.default_rng(0))
    assert batch.relabelled.any() and (~batch.relabelled).any()
    assert batch.q_mask[~batch.relabelled].all()
    assert batch.q_mask[batch.relabelled].all() == on_relabelled
    assert not batch.q_mask[batch.relabelled].any() or on_relabelled


# -- replay: episode-level static priorities, kept demonstrations ---------------------------------
def test_episode_static_priorities_sample_episodes_by_max_and_steps_uniformly():
    b = buf(T=10, capacity=200, priority_mode="episode_static", alpha=1.0)
    b.add_episode(make_ep(seed=1), base_priority=np.r_[np.full(9, 0.1), 3.0])  # max 3
    b.add_episode(make_ep(seed=2), base_priority=np.full(10, 1.0))  # max 1
    with pytest.raises(ValueError, match="base priority"):
        b.add_episode(make_ep(seed=3))
    rng = np.random.default_rng(0)
    leaves = np.concatenate([b.sample(256, rng).index for _ in range(200)])
    slot, t = np.divmod(leaves, 10)
    np.testing.assert_allclose((slot == 0).mean(), 0.75, atol=0.01)  # 3 / (3 + 1)
    np.testing.assert_allclose(np.bincount(t[slot == 0], minlength=10) / (slot == 0).sum(), 0.1, atol=0.01)
    batch = b.sample(64, rng)
    assert (batch.weight == 1).all()  # no IS weights
    before = b.tree.tree.copy()
    b.update_priorities(batch.index, np.full(64, 100.0))
    np.testing.assert_array_equal(b.tree.tree, before)  # never updated


def test_episode_static_priority_penalty_is_floored_not_absolute():
    b = buf(T=10, capacity=200, priority_mode="episode_static", alpha=1.0, priority_floor=1e-3)
    bonus = np.zeros((10, 3), np.float32)
    bonus[:, 1] = -5.0
    mask = np.zeros((10, 3), bool)
    mask[:, 1] = True
    b.add_episode(make_ep(), bonus, mask, base_priority=np.full(10, 1.0))
    # the reference's |1 - 5| = 4 would boost it; we floor at 1e-3
    np.testing.assert_allclose(b.tree.total, 1e-3, rtol=1e-6)


def test_keep_demonstrations_overwrites_only_online_episodes():
    b = buf(T=10, capacity=40, keep_demonstrations=True)  # 4 slots
    b.add_episode(make_ep(seed=0), source="demonstration")
    for i in range(7):
        b.add_episode(make_ep(seed=10 + i), source="online")
    assert (b.source == SOURCES["demonstration"]).sum() == 1
    assert b.source[0] == SOURCES["demonstration"] and b.obs[0, 0, 1] == make_ep(seed=0).obs[0, 1]
    full = buf(T=10, capacity=20, keep_demonstrations=True)
    full.add_episode(make_ep(seed=0), source="demonstration")
    full.add_episode(make_ep(seed=1), source="demonstration")
    with pytest.raises(ValueError, match="keep_demonstrations"):
        full.add_episode(make_ep(seed=2), source="online")
    fifo = buf(T=10, capacity=40)
    fifo.add_episode(make_ep(seed=0), source="demonstration")
    for i in range(7):
        fifo.add_episode(make_ep(seed=10 + i), source="online")
    assert (fifo.source == SOURCES["demonstration"]).sum() == 0


# -- updates during injection ------------------------------------------------------------------
@pytest.mark.parametrize("during", [False, True])
def test_updates_during_injection(during, tiny_cfg):
    from neuroloop_nodes.agent.demos import expert_demonstrations
    from neuroloop_nodes.agent.learner import EnvSpec, Learner

    cfg = LearnerConfig.from_dict({**tiny_cfg.to_dict(), "env_id": "FetchPickAndPlace-v4",
                                   "augmentation": {"condition": "q_augmentation"},
                                   "schedule": {"unit": "episodes", "every": 4, "gradient_steps": 3,
                                                "updates_during_injection": during}})
    demos = expert_demonstrations(10, "ternary", seed=0)
    learner = Learner(cfg, EnvSpec.for_env_id(cfg.env_id))
    learner.inject_demonstrations(demos)
    # 10 episodes, a cycle per 4: 2 cycles of 3 steps; the online schedule is untouched
    assert learner.updates == (6 if during else 0)
    assert learner.version == (2 if during else 0)
    assert learner.due_cycles() == 0


def test_reference_profile_learner_stores_td_priorities(tiny_cfg):
    from neuroloop_nodes.agent.learner import EnvSpec, Learner
    from neuroloop_nodes.sim.fetch import make_env

    cfg = tiny_cfg.with_overrides({"profile": "reference"})
    env = make_env(cfg.env_id, cfg.max_episode_steps)
    learner = Learner(cfg, EnvSpec.from_env(env))
    ep = env.rollout(learner.policy(explore=True), seed=0)
    td = learner.agent.td_errors(ep.obs[:-1], np.repeat(ep.desired_goal[None], ep.n_steps, 0), ep.actions,
                                 ep.obs[1:], ep.rewards)  # before storing: the normaliser moves then
    learner.add_episode(ep)
    leaves = learner.buffer.tree.get(np.arange(ep.n_steps))
    # every leaf holds max_t (|TD_t| + eps) / L
    np.testing.assert_allclose(leaves, (td.max() + 1e-6) / ep.n_steps, rtol=1e-4)
