"""Learning is real: DDPG + HER + PER solves FetchReach-v4 (success >= 0.9 on 25 eval episodes)."""

import time

import pytest

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.learner import EnvSpec, Learner
from neuroloop_nodes.sim.fetch import make_env


def _bf16_learning_runs_here():
    from neuroloop_nodes.agent.cpu import bf16_problem

    why = bf16_problem()
    return pytest.param("bf16", marks=pytest.mark.skipif(
        why is not None, reason=f"bf16 learning is checked only where it is native ({why}); "
                                "tests/agent/test_ddpg.py checks a bf16 update everywhere"))


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["fp32", _bf16_learning_runs_here()])
def test_ddpg_her_solves_fetch_reach(precision):
    cfg = LearnerConfig.from_dict(dict(
        env_id="FetchReach-v4", seed=1, torch_threads=1,
        # small networks: the same algorithm solves it in 1-5k steps at a quarter of the time of the reference's
        # 256x3 (the reference width's speed and learning live in benchmarks/)
        ddpg=dict(actor_hidden=[64, 64], critic_hidden=[64, 64], precision=precision),
        schedule=dict(unit="steps", every=100, gradient_steps=40),  # HER paper schedule
        replay=dict(capacity=100_000, prioritized=True),
        augmentation=dict(condition="none")))
    env, eval_env = make_env(cfg.env_id), make_env(cfg.env_id)
    learner = Learner(cfg, EnvSpec.from_env(env))
    initial = learner.evaluate(eval_env).success_rate
    env.reset(seed=cfg.seed)
    t0, history = time.perf_counter(), []
    while learner.env_steps < 15_000:
        for _ in range(20):  # evaluate every 1000 env steps
            learner.add_episode(env.rollout(learner.policy(explore=True)))
            learner.maybe_update()
        res = learner.evaluate(eval_env)
        history.append((learner.env_steps, res.success_rate))
        if res.success_rate >= 0.9:
            break
    elapsed = time.perf_counter() - t0
    print(f"FetchReach ({precision}): initial success {initial:.2f}, history {history}, {elapsed:.1f} s")
    assert initial < 0.5
    assert history[-1][1] >= 0.9, history  # (its time is printed; speed lives in benchmarks/)
