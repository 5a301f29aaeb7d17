import numpy as np
import pytest

from neuroloop_nodes.sim.fetch import make_env


@pytest.mark.parametrize("env_id", ["FetchPickAndPlace-v4", "FetchReach-v4"])
def test_fast_step_is_bit_identical_to_the_env(env_id):
    import gymnasium
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
    ref = gymnasium.make(env_id, max_episode_steps=50)
    fast = make_env(env_id)
    rng = np.random.default_rng(0)
    for ep in range(3):
        d, _ = ref.reset(seed=ep)
        o, ag, g = fast.reset(seed=ep)
        assert np.array_equal(o, d["observation"].astype(np.float32)) and np.array_equal(g, d["desired_goal"].astype(np.float32))
        for t in range(50):
            a = rng.uniform(-1.2, 1.2, 4).astype(np.float32)  # also beyond the box: clipped
            d, r, _, _, info = ref.step(a)
            o, ag, r2, s2, trunc = fast.step(a)
            assert np.array_equal(o, d["observation"].astype(np.float32)), (ep, t)
            assert np.array_equal(ag, d["achieved_goal"].astype(np.float32))
            assert r2 == float(r) and s2 == bool(info["is_success"])
        assert trunc
    with pytest.raises(ValueError, match="action must have shape"):
        fast.step(np.zeros(3))


def test_rollout_and_rng_state_round_trip():
    env = make_env("FetchReach-v4")
    env.reset(seed=5)
    state = env.rng_state()
    pol = lambda o, ag, g: np.zeros(4, np.float32)  # noqa: E731
    a = env.rollout(pol)
    env.set_rng_state(state)
    b = env.rollout(pol)
    assert np.array_equal(a.obs, b.obs) and np.array_equal(a.desired_goal, b.desired_goal)
    assert a.obs.shape == (51, env.obs_dim) and a.actions.shape == (50, 4)
    assert np.allclose(env.compute_reward(a.achieved_goal[1:], np.repeat(a.desired_goal[None], 50, 0)), a.rewards)


def test_making_an_env_does_not_print_the_adroit_notice():
    """gymnasium-robotics prints a notice about its Adroit envs on import; every node used to show it.
    Only that notice is dropped (sim/fetch.import_gymnasium_robotics)."""
    import subprocess
    import sys

    code = ("import farama_notifications as f; assert f.GYMNASIUM_ROBOTICS_ADROIT_WARNING;"
            "from neuroloop_nodes.sim.fetch import make_env; make_env('FetchReach-v4');"
            "import gymnasium_robotics, sys; print(gymnasium_robotics.__version__)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "Adroit" not in p.stderr and "Adroit" not in p.stdout, p.stderr
    # the notice exists for this version: without our import the same process would print it
    p = subprocess.run([sys.executable, "-c", "import gymnasium_robotics"], capture_output=True, text=True, timeout=120)
    assert "AdroitHand" in p.stderr


def test_the_sims_visualisation_state_names_the_arm_joints_and_poses_object_and_goal():
    """sim/scene.py: what the sim node publishes as joint states and scene poses (ROS-free)."""
    import numpy as np

    from neuroloop_nodes.sim.fetch import make_env
    from neuroloop_nodes.sim.scene import joint_layout, object_and_goal

    env = make_env("FetchPickAndPlace-v4")
    env.reset(seed=3)
    names, adr = joint_layout(env.raw.model)
    assert "robot0:shoulder_pan_joint" in names and len(names) == len(adr)
    assert "object0:joint" not in names  # the object's free joint is a pose, not a joint state
    (obj_p, obj_q), (goal_p, goal_q) = object_and_goal(env.raw)
    np.testing.assert_allclose(obj_p, env.raw.data.xpos[env.raw.model.body("object0").id])
    np.testing.assert_allclose(goal_p, np.asarray(env.raw.goal)[:3])
    assert goal_q == (1.0, 0.0, 0.0, 0.0) and abs(np.linalg.norm(obj_q) - 1) < 1e-6
    reach = make_env("FetchReach-v4")
    reach.reset(seed=0)
    assert len(object_and_goal(reach.raw)) == 1  # no object: the goal alone
