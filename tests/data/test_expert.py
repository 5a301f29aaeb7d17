"""The scripted expert solves FetchPickAndPlace-v4 and defines action deviation."""

import numpy as np
import pytest

from neuroloop_nodes.sim.expert import action_deviation, action_deviations, expert_action, expert_actions


@pytest.fixture(scope="module")
def env():
    gym = pytest.importorskip("gymnasium")
    gymnasium_robotics = pytest.importorskip("gymnasium_robotics")
    gym.register_envs(gymnasium_robotics)
    e = gym.make("FetchPickAndPlace-v4")
    yield e
    e.close()


def test_expert_solves_pick_and_place(env):
    successes = []
    for seed in range(50):
        o, _ = env.reset(seed=seed)
        for _ in range(50):
            a = expert_action(o["observation"], o["desired_goal"])
            assert a.shape == (4,) and np.all(np.abs(a) <= 1.0)
            o, _, _, _, info = env.step(a)
        successes.append(bool(info["is_success"]))
    assert np.mean(successes) >= 0.9, f"expert success {np.mean(successes):.2f} over 50 seeds"


def test_deviation_uses_whole_action(env):
    o, _ = env.reset(seed=1)
    obs, goal = o["observation"], o["desired_goal"]
    ref = expert_action(obs, goal)
    assert action_deviation(ref, obs, goal) == pytest.approx(0.0, abs=1e-6)
    moved = ref.copy()
    moved[0] = np.clip(moved[0] - 0.5, -1, 1) if moved[0] > 0 else moved[0] + 0.5
    # A change in the position part alone must count (the reference's bug counted
    # only the gripper component).
    assert action_deviation(moved, obs, goal) == pytest.approx(0.5, abs=1e-5)


def test_vectorised_matches_single(env):
    o, _ = env.reset(seed=2)
    rng = np.random.default_rng(0)
    obs = np.repeat(o["observation"][None], 8, axis=0) + rng.normal(0, 0.01, (8, 25))
    acts = rng.uniform(-1, 1, (8, 4))
    batch = action_deviations(acts, obs, o["desired_goal"])
    single = [action_deviation(a, x, o["desired_goal"]) for a, x in zip(acts, obs)]
    np.testing.assert_allclose(batch, single, rtol=1e-6)
    np.testing.assert_array_equal(expert_actions(obs, o["desired_goal"])[3], expert_action(obs[3], o["desired_goal"]))


def test_bad_obs_shape():
    with pytest.raises(ValueError, match="25 columns"):
        expert_action(np.zeros(10), np.zeros(3))
