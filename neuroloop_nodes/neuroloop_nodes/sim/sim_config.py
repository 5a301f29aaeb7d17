"""The sim node's parameters, ROS-free (nodes/sim_node.py runs the episodes)."""

from __future__ import annotations

from dataclasses import dataclass

from neuroloop_nodes.configbase import ConfigSection, check_choice, check_range
from neuroloop_nodes.defaults import (ENV_ID, EVAL_EPISODES, EVAL_SEED, EXPLORATION_NOISE_EPS, EXPLORATION_RANDOM_EPS,
                                      MAX_EPISODE_STEPS)


@dataclass
class SimNodeConfig(ConfigSection):
    env_id: str = ENV_ID  # Fetch task id (loop-wide)
    max_episode_steps: int = MAX_EPISODE_STEPS  # env steps per episode (loop-wide)
    seed: int = 0  # seed of the env resets and the exploration noise (loop-wide)
    noise_eps: float = EXPLORATION_NOISE_EPS  # Gaussian exploration std (units of max_action), as the learner's DDPG default
    random_eps: float = EXPLORATION_RANDOM_EPS  # probability of a uniformly random action
    wait_for_weights: bool = True  # act only once a policy has arrived (the learner decides when online starts)
    max_episodes: int = 0  # stop producing after this many episodes (0 = no limit)
    publish_clock: bool = False  # publish /clock = simulated time (0.04 s per env step)
    clock_every_steps: int = 10  # publish_clock: one /clock message per this many env steps
    joint_state_every_steps: int = 10  # 0 = do not publish joint states (nor the object's and goal's poses)
    eval_episodes: int = EVAL_EPISODES  # episodes per evaluation when a request names none
    eval_seed: int = EVAL_SEED  # first evaluation seed when a request names none
    max_inflight_episodes: int = 0  # pause when the learner lags this many episodes behind (0 = never)
    n_sims: int = 1  # sims feeding the learner (loop-wide: sim, learner); each runs as its own process
    sim_index: int = 0  # this sim among them: its episode ids are sim_index + n_sims * k, its seed (seed, index);
    # only sim 0 serves evaluations (one answer per request)

    def validate(self) -> None:
        # lazy: sim.fetch loads numpy; importing this module does not
        from neuroloop_nodes.sim.fetch import SUPPORTED_ENVS

        check_choice("env_id", self.env_id, SUPPORTED_ENVS)
        for name in ("max_episode_steps", "clock_every_steps", "eval_episodes", "n_sims"):
            check_range(name, getattr(self, name), 1)
        for name in ("max_episodes", "joint_state_every_steps", "seed", "max_inflight_episodes"):
            check_range(name, getattr(self, name), 0)
        check_range("sim_index", self.sim_index, 0, self.n_sims, hi_open=True, hint=f"n_sims is {self.n_sims}")
        check_range("random_eps", self.random_eps, 0.0, 1.0)
        check_range("noise_eps", self.noise_eps, 0.0)
