"""Fetch environments (gymnasium-robotics) behind a small, fast interface.

``make_env("FetchPickAndPlace-v4")`` returns a :class:`FetchEnv`: reset and
step return plain float32 arrays (observation, achieved goal, desired goal),
``compute_reward`` is the env's own vectorised sparse reward, and
``rollout`` plays one episode with a policy into a :class:`~neuroloop_nodes.types.Episode`.

Why a wrapper: gymnasium 1.x wrappers do not forward attributes
(``env.unwrapped.compute_reward`` is the reward the learner needs for HER),
and the learner wants episodes, not dicts. We step ``env.unwrapped``
directly and count the time limit ourselves (``max_episode_steps``, 50 by
default), which skips the order-enforcing and checker wrappers on the hot
path; the dynamics, observations, rewards and ``is_success`` are exactly the
env's own.

Determinism: the v4 envs call ``mj_resetData`` on reset, so an episode
depends only on the env's ``np_random`` state and the actions. That state is
exposed (``rng_state``/``set_rng_state``) so a trainer can checkpoint and
resume bit-identically.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from neuroloop_nodes.types import Episode

__all__ = ["FetchEnv", "make_env", "SUPPORTED_ENVS"]

SUPPORTED_ENVS = ("FetchPickAndPlace-v4", "FetchReach-v4", "FetchPush-v4", "FetchSlide-v4")

Policy = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (obs, ag, g) -> action


class FetchEnv:
    """A goal-conditioned Fetch env with array-valued reset/step."""

    def __init__(self, env_id: str = "FetchPickAndPlace-v4", max_episode_steps: int = 50) -> None:
        if env_id not in SUPPORTED_ENVS:
            raise ValueError(f"env_id must be one of {SUPPORTED_ENVS}, got {env_id!r}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        import gymnasium
        import gymnasium_robotics

        gymnasium.register_envs(gymnasium_robotics)
        self.env_id = env_id
        self.max_episode_steps = int(max_episode_steps)
        self._gym = gymnasium.make(env_id, max_episode_steps=max_episode_steps)
        self.raw = self._gym.unwrapped
        space = self.raw.observation_space
        self.obs_dim = int(space["observation"].shape[0])
        self.goal_dim = int(space["desired_goal"].shape[0])
        self.action_dim = int(self.raw.action_space.shape[0])
        self.max_action = float(self.raw.action_space.high[0])
        self._goal = np.zeros(self.goal_dim, np.float32)
        self._t = 0

    # -- gym-like API ---------------------------------------------------------
    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start an episode; returns (obs, achieved_goal, desired_goal) as float32."""
        d, _ = self.raw.reset(seed=seed)
        self._t = 0
        self._goal = d["desired_goal"].astype(np.float32)
        return d["observation"].astype(np.float32), d["achieved_goal"].astype(np.float32), self._goal.copy()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, bool, bool]:
        """Returns (obs, achieved_goal, reward, is_success, truncated)."""
        d, reward, _, _, info = self.raw.step(np.asarray(action, dtype=np.float32))
        self._t += 1
        return (
            d["observation"].astype(np.float32),
            d["achieved_goal"].astype(np.float32),
            float(reward),
            bool(info["is_success"]),
            self._t >= self.max_episode_steps,
        )

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """The env's sparse reward, vectorised over leading axes (float32, -1 or 0)."""
        return np.asarray(self.raw.compute_reward(achieved_goal, desired_goal, None), dtype=np.float32)

    # -- RNG state for exact resume ------------------------------------------
    def rng_state(self) -> dict:
        return self.raw.np_random.bit_generator.state

    def set_rng_state(self, state: dict) -> None:
        # Touch np_random first so gymnasium creates it if the env was never reset.
        rng = self.raw.np_random
        rng.bit_generator.state = state

    # -- episodes -------------------------------------------------------------
    def rollout(self, policy: Policy, seed: int | None = None, source: str = "online", episode_id: int = 0) -> Episode:
        """Play one episode of ``max_episode_steps`` with ``policy(obs, ag, g)``."""
        T = self.max_episode_steps
        obs = np.empty((T + 1, self.obs_dim), np.float32)
        ag = np.empty((T + 1, self.goal_dim), np.float32)
        acts = np.empty((T, self.action_dim), np.float32)
        rew = np.empty(T, np.float32)
        succ = np.empty(T, bool)
        obs[0], ag[0], g = self.reset(seed)
        for t in range(T):
            a = np.asarray(policy(obs[t], ag[t], g), np.float32)
            acts[t] = a
            obs[t + 1], ag[t + 1], rew[t], succ[t], _ = self.step(a)
        return Episode(obs=obs, achieved_goal=ag, desired_goal=g, actions=acts, rewards=rew,
                       successes=succ, episode_id=episode_id, source=source)

    def close(self) -> None:
        self._gym.close()


def make_env(env_id: str = "FetchPickAndPlace-v4", max_episode_steps: int = 50) -> FetchEnv:
    """Create a :class:`FetchEnv` (``FetchPickAndPlace-v4`` or ``FetchReach-v4``, ...)."""
    return FetchEnv(env_id, max_episode_steps)
