"""The learner node's ``evaluation: background``: a frozen copy of the policy is evaluated in a thread
while online episodes keep being learned from; the row is the frozen step's, its numbers the frozen policy's."""

from __future__ import annotations

import threading

import numpy as np

from neuroloop_nodes.agent.policy_evaluation import evaluate
from neuroloop_nodes.loop import message_loop
from neuroloop_nodes.loop.message_loop import LiveLoop
from neuroloop_nodes.nodes.learner_params import LearnerNodeConfig
from neuroloop_nodes.sim.fetch import make_env


def make_loop(run_dir, evaluation: str) -> LiveLoop:
    cfg = LearnerNodeConfig.from_dict(dict(
        env_id="FetchReach-v4", total_steps=400, torch_threads=1, run_dir=str(run_dir), seed=3,
        finetune_threshold=1.0,  # online from the start (nothing to inject first)
        evaluation=evaluation, ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=8),
        replay=dict(capacity=2000), augmentation=dict(condition="none"),
        schedule=dict(every=1, gradient_steps=2), eval=dict(every_steps=100, n_episodes=3), tensorboard=False))
    return LiveLoop(cfg, cfg.learner_config())


def episodes(n: int):
    env, rng = make_env("FetchReach-v4", 50), np.random.default_rng(0)
    out = [env.rollout(lambda o, ag, g: rng.uniform(-1, 1, 4).astype(np.float32), seed=i, source="online",
                       episode_id=i) for i in range(n)]
    env.close()
    return out


def test_learning_goes_on_while_the_frozen_policy_is_evaluated(tmp_path, monkeypatch):
    gate = threading.Event()  # the evaluation thread ends when the test says so

    def gated(*args, **kw):
        assert gate.wait(60)
        return evaluate(*args, **kw)

    monkeypatch.setattr(message_loop, "evaluate", gated)
    loop = make_loop(tmp_path, "background")
    loop.start()
    want = evaluate(loop.learner.snapshot_policy(explore=False), make_env("FetchReach-v4", 50), 3, loop.cfg.eval.seed)
    eps = episodes(3)
    loop.tick()  # the step-0 evaluation starts in its thread
    assert loop.eval_thread is not None and loop.session.pending_eval["env_steps"] == 0
    for ep in eps[:2]:  # arrive while it runs: learned from at once
        loop.on_online_episode(ep)
        loop.tick()
    assert loop.learner.episodes == 2 and loop.learner.updates > 0 and not loop.session.backlog
    loop.on_online_episode(eps[2])  # 100 env steps: the next evaluation is due while this one runs: it waits
    loop.tick()
    assert loop.learner.episodes == 2 and len(loop.session.backlog) == 1
    gate.set()
    loop.eval_thread.join(timeout=60)
    loop.tick()  # records the row, starts the evaluation at 100, and the waiting episode joins meanwhile
    row = loop.session.rows[0]
    assert (row["env_steps"], row["episodes"], row["updates"], row["policy_version"]) == (0, 0, 0, 0)
    assert (row["success_rate"], row["mean_return"]) == (want.success_rate, want.mean_return)  # the frozen policy's
    assert loop.session.pending_eval["env_steps"] == 100  # frozen before the episode joined
    assert loop.learner.env_steps == 150 and not loop.session.backlog
    loop.eval_thread.join(timeout=60)
    loop.tick()
    assert [r["env_steps"] for r in loop.session.rows] == [0, 100]
    loop.close()


def test_the_sims_service_path_still_waits_for_its_answer(tmp_path):
    asked = []
    loop = make_loop(tmp_path, "service")
    loop.request_evaluation = lambda: asked.append(loop.learner.env_steps) or True
    loop.start()
    loop.tick()
    assert asked == [0] and loop.eval_thread is None
    loop.on_online_episode(episodes(1)[0])
    loop.tick()
    assert loop.session.backlog and loop.learner.episodes == 0  # waits for the answer
    loop.evaluation_answer(True, 0.0, -50.0, 3)
    loop.tick()
    assert loop.learner.episodes == 1 and loop.session.rows[0]["env_steps"] == 0
    loop.close()


def test_a_ticks_budget_cuts_a_cycle_and_new_data_waits_for_the_cycles_due(tmp_path):
    """With a budget a tick trains a gradient step at a time (the node reads its topics in between); the
    next episode joins only when the cycles due are trained, so the sim's flow control counts learned data."""
    published = []
    cfg = LearnerNodeConfig.from_dict(dict(
        env_id="FetchReach-v4", total_steps=1000, torch_threads=1, run_dir=str(tmp_path), seed=3,
        finetune_threshold=1.0, evaluation="in_process", tick_budget_s=1e-9,
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=8), replay=dict(capacity=2000),
        augmentation=dict(condition="none"), schedule=dict(every=1, gradient_steps=3),
        eval=dict(every_steps=10_000, n_episodes=1), tensorboard=False))
    loop = LiveLoop(cfg, cfg.learner_config(), publish_weights=lambda: published.append(1))
    loop.start()
    published.clear()
    loop.tick()  # the step-0 evaluation
    first, second = episodes(2)
    loop.on_online_episode(first)
    loop.tick()
    L = loop.learner
    assert (L.episodes, L.updates, L.version, len(published)) == (1, 1, 0, 0) and L.owes_cycles
    loop.on_online_episode(second)
    loop.tick()
    assert (L.episodes, L.updates) == (1, 2)  # the second waits for the first's cycle
    loop.tick()
    assert (L.episodes, L.updates, L.version, len(published)) == (1, 3, 1, 1)
    loop.tick()  # the cycle done: the second episode joins and its cycle starts
    assert (L.episodes, L.updates) == (2, 4)
    loop.close()
