"""Deterministic evaluation on a fixed, documented seed set.

``evaluate(policy, env, n_episodes=25, seed=1_000_000)`` plays episode i
from ``env.reset(seed=seed + i)`` with the deterministic policy (no noise).
Success = ``info["is_success"]`` at the last step; return = sum of the env's
sparse rewards. The env must be a dedicated evaluation env: resetting it
with a seed reseeds only that env, and the policy takes no RNG, so an
evaluation never touches the training RNG or the training env (the
reference code reseeded the training RNG; docs/design.md 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from neuroloop_nodes.defaults import EVAL_EPISODES, EVAL_SEED

__all__ = ["EvalResult", "evaluate", "eval_seeds"]


def eval_seeds(n_episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED) -> list[int]:
    """The evaluation seed set: seed, seed + 1, ..., seed + n - 1."""
    return [seed + i for i in range(n_episodes)]


@dataclass
class EvalResult:
    success_rate: float
    mean_return: float
    n_episodes: int
    successes: list[bool] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)

    def as_row(self) -> dict:
        return {"success_rate": self.success_rate, "mean_return": self.mean_return, "eval_episodes": self.n_episodes}


class EvaluationCancelled(Exception):
    """``should_stop()`` said so between two episodes (a node shutting down mid-evaluation)."""


def evaluate(policy, env, n_episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED, should_stop=None) -> EvalResult:
    """policy(obs, achieved_goal, goal) -> action; env a FetchEnv used only for evaluation."""
    succ, rets = [], []
    for s in eval_seeds(n_episodes, seed):
        if should_stop is not None and should_stop():
            raise EvaluationCancelled(f"cancelled after {len(succ)} of {n_episodes} episodes")
        ep = env.rollout(policy, seed=s, source="evaluation")
        succ.append(bool(ep.successes[-1]))
        rets.append(float(ep.rewards.sum()))
    return EvalResult(float(np.mean(succ)), float(np.mean(rets)), n_episodes, succ, rets)
