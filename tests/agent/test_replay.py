import numpy as np
import pytest

from neuroloop_nodes.agent.config import AugmentationConfig, ReplayConfig
from neuroloop_nodes.agent.replay import HerReplayBuffer, SumTree, buffer_options
from neuroloop_nodes.types import Episode


def reward_fn(ag, g):
    return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)


def make_ep(T=10, goal=(5.0, 5.0, 5.0), seed=0, obs_dim=25):
    rng = np.random.default_rng(seed)
    ag = np.cumsum(rng.normal(0, 0.1, (T + 1, 3)), axis=0).astype(np.float32)
    obs = rng.normal(size=(T + 1, obs_dim)).astype(np.float32)
    obs[:, 0] = np.arange(T + 1)  # step index, to identify transitions
    return Episode(obs=obs, achieved_goal=ag, desired_goal=np.array(goal, np.float32),
                   actions=rng.uniform(-1, 1, (T, 4)).astype(np.float32),
                   rewards=-np.ones(T, np.float32), successes=np.zeros(T, bool))


def buf(T=10, capacity=200, **kw):
    kw = {"keep_demonstrations": False, "q_bonus_on_relabelled": False, **kw}  # the buffer's switches, off
    return HerReplayBuffer(capacity, T, 25, 3, 4, reward_fn, **buffer_options(ReplayConfig(), AugmentationConfig(), **kw))


# -- sum tree ---------------------------------------------------------------------------
def test_sum_tree_totals_and_updates():
    t = SumTree(5)
    t.update([0, 1, 2, 3, 4], [1, 2, 3, 4, 0])
    assert t.total == 10
    t.update([2, 2], [7, 0.5])  # last write wins
    assert t.get([2])[0] == 0.5 and t.total == 7.5
    assert t.find(np.array([0.0, 0.99, 1.0, 2.99, 3.0, 3.49, 3.5, 7.49])).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    with pytest.raises(ValueError):
        t.update([0], [-1.0])


@pytest.mark.parametrize("capacity", [1, 7, 1000])
def test_compiled_sum_tree_equals_the_numpy_one(monkeypatch, capacity):
    """The numba walk (the default) and the numpy code it replaces give bit-identical trees and draws,
    repeated indices included (the last value wins)."""
    from neuroloop_nodes.agent import sumtree

    if sumtree.compiled_kernels() is None:
        pytest.skip("numba is not installed: only the numpy code runs")
    rng = np.random.default_rng(3)
    steps = [(rng.integers(0, capacity, 64), rng.random(64) * (rng.random(64) > 0.3)) for _ in range(20)]

    def run():
        t, r, draws = SumTree(capacity), np.random.default_rng(0), []
        for idx, vals in steps:
            t.update(idx, vals)
            if t.total > 0:
                draws.append(t.sample(32, r))
        return t.tree.copy(), draws

    compiled = run()
    monkeypatch.setattr(sumtree, "_KERNELS", [None])
    plain = run()
    np.testing.assert_array_equal(compiled[0], plain[0])
    assert len(compiled[1]) == len(plain[1]) > 0
    for a, b in zip(compiled[1], plain[1]):
        np.testing.assert_array_equal(a, b)


def test_sum_tree_never_returns_zero_leaf():
    t = SumTree(8)
    t.update(np.arange(8), [0, 1, 0, 0, 2, 0, 0, 0])
    leaves = t.find(np.linspace(0, t.total, 1001))  # includes the right edge
    assert set(leaves.tolist()) <= {1, 4}


def test_sum_tree_sampling_frequencies_match_priorities():
    t = SumTree(6)
    p = np.array([1.0, 2.0, 3.0, 0.0, 4.0, 10.0])
    t.update(np.arange(6), p)
    rng = np.random.default_rng(0)
    counts = np.bincount(np.concatenate([t.sample(256, rng) for _ in range(400)]), minlength=6)
    freq = counts / counts.sum()
    np.testing.assert_allclose(freq, p / p.sum(), atol=0.01)
    assert counts[3] == 0


# -- HER ---------------------------------------------------------------------------------
def test_her_relabel_rewards_recomputed_from_goals():
    b = buf(her_k=4)
    ep = make_ep()
    b.add_episode(ep)
    rng = np.random.default_rng(1)
    s = b.sample(4000, rng)
    assert 0.75 < s.relabelled.mean() < 0.85  # future_p = 0.8
    kept = b.sample(500, np.random.default_rng(2), future_p=0.0)  # the label model's batches: no relabelling
    assert not kept.relabelled.any() and np.all(kept.goal == ep.desired_goal)
    t = s.obs[:, 0].astype(int)
    np.testing.assert_array_equal(s.next_obs[:, 0].astype(int), t + 1)
    np.testing.assert_allclose(s.reward, reward_fn(ep.achieved_goal[t + 1], s.goal))
    # relabelled goals are achieved goals of a later step of the same episode
    for i in np.flatnonzero(s.relabelled)[:200]:
        later = ep.achieved_goal[t[i] + 1 :]
        assert np.any(np.all(later == s.goal[i], axis=1))
    # original goals kept elsewhere; far goal -> -1
    assert np.all(s.goal[~s.relabelled] == ep.desired_goal) and np.all(s.reward[~s.relabelled] == -1)
    # some relabelled transitions reach their goal (t' = t + 1 gives reward 0)
    assert (s.reward[s.relabelled] == 0).any()


def test_reward_and_q_bonus_only_on_original_goal():
    b = buf(her_k=4, beta_reward=1.0)
    ep = make_ep()
    bonus = np.zeros((10, 3), np.float32)
    bonus[:, 0] = -0.5
    bonus[:, 2] = 0.7
    mask = np.ones((10, 3), bool)
    b.add_episode(ep, bonus, mask)
    s = b.sample(3000, np.random.default_rng(2))
    t = s.obs[:, 0].astype(int)
    env_r = reward_fn(ep.achieved_goal[t + 1], s.goal)
    keep = ~s.relabelled
    # the augmented reward is really used where the goal is the original one...
    np.testing.assert_allclose(s.reward[keep], env_r[keep] - 0.5)
    # ...and never rides on a hindsight goal
    np.testing.assert_allclose(s.reward[s.relabelled], env_r[s.relabelled])
    assert np.all(s.q_mask == keep) and np.all(s.q_bonus == np.float32(0.7))


def test_priorities_from_td_errors_and_neural_priority():
    b = buf(T=10, capacity=20, prioritized=True, alpha=1.0, priority_eps=0.0, priority_floor=1e-3)
    bonus = np.zeros((10, 3), np.float32)
    bonus[:, 1] = -1.0  # a penalty on every step of episode 2
    b.add_episode(make_ep(seed=0))
    b.add_episode(make_ep(seed=1), bonus, np.ones((10, 3), bool))
    # new transitions: max priority (1.0), penalised ones floor-clipped, not boosted
    np.testing.assert_allclose(b.tree.get(np.arange(10)), 1.0)
    np.testing.assert_allclose(b.tree.get(np.arange(10, 20)), 1e-3)
    b.update_priorities(np.array([0, 1, 12]), np.array([3.0, -0.5, 2.0]))
    np.testing.assert_allclose(b.tree.get([0, 1, 12]), [3.0, 0.5, 1.0])  # |td|; 2.0 - 1.0 for the penalised one
    assert b.max_priority == 3.0
    s = b.sample(64, np.random.default_rng(0), beta=1.0)
    assert s.weight.max() == 1.0 and np.all(s.weight > 0)
    # IS weights, every sample checked: w_i = (N P(i))^-beta / max_j w_j with P(i) = p_i / sum p
    P = b.tree.get(s.index) / b.tree.total
    expect = (b.n_transitions * P) ** -1.0
    np.testing.assert_allclose(s.weight, expect / expect.max(), rtol=1e-5)
    # the most likely transition (priority 3) is in this batch and gets the smallest weight
    assert (s.index == 0).any() and np.all(s.weight[s.index == 0] <= s.weight.min() + 1e-6)
    half = b.sample(64, np.random.default_rng(0), beta=0.5)  # beta anneals the correction
    P = b.tree.get(half.index) / b.tree.total
    expect = (b.n_transitions * P) ** -0.5
    np.testing.assert_allclose(half.weight, expect / expect.max(), rtol=1e-5)


def test_alpha_shapes_priorities():
    b = buf(T=10, capacity=20, prioritized=True, alpha=0.6, priority_eps=0.01)
    b.add_episode(make_ep(seed=0))
    np.testing.assert_allclose(b.tree.get(np.arange(10)), 1.0)  # max priority 1.0 so far: 1**alpha
    b.update_priorities(np.array([0, 1, 2]), np.array([3.0, -0.5, 0.0]))
    np.testing.assert_allclose(b.tree.get([0, 1, 2]), np.array([3.01, 0.51, 0.01]) ** 0.6, rtol=1e-6)
    b.add_episode(make_ep(seed=1))  # new transitions enter at the largest base priority seen, ^alpha
    np.testing.assert_allclose(b.tree.get(np.arange(10, 20)), 3.01 ** 0.6, rtol=1e-6)
    flat = buf(T=10, capacity=20, prioritized=True, alpha=0.0)  # alpha 0: uniform whatever the TD error
    flat.add_episode(make_ep(seed=0))
    flat.update_priorities(np.array([0, 1]), np.array([9.0, 0.1]))
    np.testing.assert_allclose(flat.tree.get(np.arange(10)), 1.0)


def test_uniform_replay_has_unit_weights_and_ignores_td():
    b = buf(prioritized=False)
    for i in range(5):
        b.add_episode(make_ep(seed=i))
    before = b.tree.tree.copy()
    b.update_priorities(np.array([0, 1]), np.array([100.0, 100.0]))
    assert np.array_equal(before, b.tree.tree)
    s = b.sample(256, np.random.default_rng(0), beta=0.4)
    assert np.all(s.weight == 1.0)


def test_ring_overwrite_and_long_episode_chunks():
    b = buf(T=10, capacity=30)  # 3 slots
    b.add_episode(make_ep(T=25, seed=0))  # 3 chunks: 10, 10, 5 steps
    assert b.n_transitions == 25 and b.length.tolist() == [10, 10, 5]
    assert b.tree.total == pytest.approx(25.0)  # 25 new transitions at the initial priority 1.0
    s = b.sample(2000, np.random.default_rng(0))
    slot = s.index // 10
    assert np.all(s.index % 10 < b.length[slot])  # padding never sampled
    b.add_episode(make_ep(T=10, seed=1))  # overwrites slot 0
    assert b.n_transitions == 25 and b.next_slot == 1


def test_state_dict_round_trip_bit_identical():
    b = buf(capacity=100)
    for i in range(4):
        b.add_episode(make_ep(seed=i))
    b.update_priorities(np.arange(7), np.arange(7) * 0.3)
    c = buf(capacity=100)
    c.load_state_dict(b.state_dict())
    assert np.array_equal(b.tree.tree, c.tree.tree)
    s1, s2 = b.sample(64, np.random.default_rng(5)), c.sample(64, np.random.default_rng(5))
    for f in ("obs", "goal", "reward", "weight", "index"):
        assert np.array_equal(getattr(s1, f), getattr(s2, f))
    with pytest.raises(ValueError, match="shape"):
        buf(capacity=200).load_state_dict(b.state_dict())


def test_bad_episode_shapes_are_named():
    b = buf()
    ep = make_ep()
    ep.actions = ep.actions[:, :3]
    with pytest.raises(ValueError, match="'actions' must have shape"):
        b.add_episode(ep, where="demonstration 3")
    ep = make_ep()
    ep.obs = ep.obs[:-1]
    with pytest.raises(ValueError, match=r"demonstration 3: field 'obs' must have shape \(11, 25\)"):
        b.add_episode(ep, where="demonstration 3")


def test_one_million_transitions_fit_well_under_1_gib():
    b = HerReplayBuffer(1_000_000, 50, 25, 3, 4, reward_fn, **buffer_options(
        ReplayConfig(), AugmentationConfig(), keep_demonstrations=False, q_bonus_on_relabelled=False))
    assert b.capacity == 1_000_000
    assert b.nbytes < 300 * 2**20


@pytest.mark.parametrize("q_bonus_on_relabelled", [False, True])
def test_compiled_sampling_and_priorities_equal_the_numpy_code(monkeypatch, q_bonus_on_relabelled):
    """The fused numba gather and priority kernels (the default) give the numpy code's batches and trees
    bit for bit: relabelled goals, bonuses and masks, IS weights, and priorities after TD updates."""
    from neuroloop_nodes.agent import sumtree

    if sumtree.compiled_kernels() is None:
        pytest.skip("numba is not installed: only the numpy code runs")

    def run():
        b = buf(T=10, capacity=120, alpha=0.6, beta_priority=2.0, q_bonus_on_relabelled=q_bonus_on_relabelled)
        r = np.random.default_rng(5)
        for i in range(15):  # wraps the 12-slot ring; short episodes leave padding
            T = 10 if i % 3 else 7
            bonus = r.normal(size=(T, 3)).astype(np.float32)
            b.add_episode(make_ep(T=T, seed=i), bonus=bonus, mask=r.random((T, 3)) > 0.4)
        out = []
        for _ in range(6):
            batch = b.sample(64, r, beta=0.4)
            b.update_priorities(batch.index, r.normal(size=64) * 3)
            out.append(batch)
        return out, b.tree.tree.copy(), b.max_priority

    compiled = run()
    monkeypatch.setattr(sumtree, "_KERNELS", [None])
    plain = run()
    np.testing.assert_array_equal(compiled[1], plain[1])
    assert compiled[2] == plain[2]
    for a, b in zip(compiled[0], plain[0]):
        for field in ("obs", "goal", "action", "reward", "next_obs", "weight", "index", "relabelled", "q_bonus",
                      "q_mask", "next_goal_reached"):
            x, y = getattr(a, field), getattr(b, field)
            assert x.dtype == y.dtype and x.shape == y.shape, field
            np.testing.assert_array_equal(x, y, err_msg=field)
    assert any(bt.relabelled.any() and (~bt.relabelled).any() for bt in compiled[0])


def test_td_priorities_refuse_non_finite_errors_and_keep_the_tree():
    b = buf()
    b.add_episode(make_ep())
    before = b.tree.tree.copy()
    batch = b.sample(8, np.random.default_rng(0))
    with pytest.raises(ValueError, match="finite"):
        b.update_priorities(batch.index, np.full(8, np.nan))
    np.testing.assert_array_equal(b.tree.tree, before)
