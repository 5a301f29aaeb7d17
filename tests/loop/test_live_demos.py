"""Demonstrations received but not yet injected survive a learner death (checkpoint + resume)."""

from __future__ import annotations

import numpy as np
import pytest

from neuroloop_nodes.loop.message_loop import LiveLoop
from neuroloop_nodes.types import DecodeResult
from neuroloop_nodes.nodes.learner_params import LearnerNodeConfig
from neuroloop_nodes.types import Episode


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def demo(eid: int, T: int = 5) -> Episode:
    rng = np.random.default_rng(eid)
    return Episode(obs=rng.normal(size=(T + 1, 25)).astype(np.float32),
                   achieved_goal=rng.normal(size=(T + 1, 3)).astype(np.float32),
                   desired_goal=np.zeros(3, np.float32), actions=np.zeros((T, 4), np.float32),
                   rewards=-np.ones(T, np.float32), successes=np.zeros(T, bool), episode_id=eid,
                   source="demonstration")


def make_loop(run_dir, clock, **extra):
    cfg = LearnerNodeConfig.from_dict(dict(
        **extra, env_id="FetchReach-v4", total_steps=1000, torch_threads=1, run_dir=str(run_dir), resume=True,
        finetune_threshold=1.0,  # not injected during the test: the demonstrations stay waiting
        evaluation="in_process", feedback_timeout_s=5.0, demo_wait_s=1000.0,
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=8),
        replay=dict(capacity=2000), augmentation=dict(condition="q_augmentation"),
        eval=dict(every_steps=500, n_episodes=1)))
    return LiveLoop(cfg, cfg.learner_config(), clock=clock)


def test_waiting_and_finished_demonstrations_survive_a_learner_death(tmp_path):
    clock = Clock()
    loop = make_loop(tmp_path, clock)
    loop.start()
    loop.tick()  # step-0 evaluation in its own env
    assert loop.session.rows and not loop.session.injected
    for w in (10, 11):
        loop.on_window(w, None, 0, None)
    loop.on_demonstration(demo(1), [10, 10, 11, 11, -1], sequence_length=3)
    loop.on_demonstration(demo(2), [-1] * 5, sequence_length=3)
    loop.on_feedback(10, DecodeResult(2, 0.9, float("nan")))
    loop.tick()
    assert set(loop.matcher.pending_demos) == {1} and [e.episode_id for e, _ in loop.matcher.ready_demos] == [2]
    loop.save_checkpoint()
    # the learner dies here (kill -9: no close()); a new one resumes from the checkpoint
    clock.t = 100.0
    again = make_loop(tmp_path, clock)
    m = again.matcher
    assert set(m.pending_demos) == {1} and [e.episode_id for e, _ in m.ready_demos] == [2]
    np.testing.assert_array_equal(m.pending_demos[1][0].obs, demo(1).obs)
    assert m.feedback[10] == DecodeResult(2, 0.9, float("nan")) or m.feedback[10].predicted_class == 2
    assert m.expected_demos == 3
    # the replay's transient-local history re-delivers what it sent: nothing doubles
    again.on_demonstration(demo(1), [10, 10, 11, 11, -1], sequence_length=3)
    again.on_demonstration(demo(2), [-1] * 5, sequence_length=3)
    again.on_demonstration(demo(3), [-1] * 5, sequence_length=3)
    again.on_feedback(11, DecodeResult(1, 0.6, float("nan")))
    again.tick()
    assert m.demonstrations_complete
    got = m.take_demonstrations()
    assert [e.episode_id for e, _ in got] == [1, 2, 3]
    np.testing.assert_array_equal(got[0][1].predicted_class, [2, 2, 1, 1, -1])  # window 10 from before the death
    np.testing.assert_array_equal(got[1][1].predicted_class, [-1] * 5)


def test_nothing_is_saved_once_injected(tmp_path):
    clock = Clock()
    loop = make_loop(tmp_path, clock)
    loop.start()
    loop.tick()
    loop.on_demonstration(demo(1), [-1] * 5, sequence_length=1)
    loop.tick()
    loop.session.injected = True  # as after the injection
    loop.save_checkpoint()
    again = make_loop(tmp_path, clock)
    assert not again.matcher.ready_demos and not again.matcher.pending_demos


def online(eid: int, T: int = 50) -> Episode:
    e = demo(eid, T)  # FetchReach-v4 dims: 10-D observations
    return Episode(obs=e.obs[:, :10].copy(), achieved_goal=e.achieved_goal, desired_goal=e.desired_goal,
                   actions=e.actions, rewards=e.rewards, successes=e.successes, episode_id=eid, source="online")


def test_a_restarted_sims_episodes_are_new_and_redelivered_copies_are_not(tmp_path):
    """A restarted sim numbers its episodes from 0 again: they are new (newer stamps), not re-deliveries."""
    clock = Clock()
    loop = make_loop(tmp_path, clock)
    loop.start()  # as the node does: online from the start (finetune threshold 1.0)
    t = 1_000_000_000_000
    for i in range(5):
        loop.on_online_episode(online(i), stamp_ns=t + i)
    assert len(loop.matcher.held_online) == 5
    loop.tick()  # the step-0 evaluation (in process), then all five handed to the session
    assert not loop.matcher.held_online
    loop.save_checkpoint()
    # the learner dies and resumes; the (old) sim's transient-local history re-delivers 3 and 4
    again = make_loop(tmp_path, clock)
    for i in (3, 4):
        again.on_online_episode(online(i), stamp_ns=t + i)
    assert len(again.matcher.held_online) == 0 and again.counters["episodes_redelivered"] == 2
    # the sim restarts: ids 0, 1, 2 again, published later
    for i in range(3):
        again.on_online_episode(online(i), stamp_ns=t + 10**9 + i)
    assert [e.episode_id for _, e in again.matcher.held_online] == [0, 1, 2]
    again.on_online_episode(online(1), stamp_ns=t + 10**9 + 1)  # and a copy of one of those is still a copy
    assert len(again.matcher.held_online) == 3


def test_episodes_still_waiting_for_feedback_at_a_death_are_taken_again(tmp_path):
    """A checkpoint written while episodes wait in the matcher must not call them taken."""
    clock = Clock()
    loop = make_loop(tmp_path, clock)
    loop.start()
    t = 2_000_000_000_000
    for i in range(3):
        loop.on_online_episode(online(i), stamp_ns=t + i)
    loop.tick()  # 0, 1, 2 handed to the session
    for i in (3, 4):
        loop.on_online_episode(online(i), stamp_ns=t + i)  # still waiting in the matcher
    loop.save_checkpoint()
    again = make_loop(tmp_path, clock)  # the learner died; the sim's history re-delivers 0..4
    assert len(again.session.backlog) + again.learner.episodes == 3
    for i in range(5):
        again.on_online_episode(online(i), stamp_ns=t + i)
    assert [e.episode_id for _, e in again.matcher.held_online] == [3, 4]  # before: dropped as copies, lost
    assert again.counters["episodes_redelivered"] == 3


def test_two_sims_interleaved_episodes_are_all_taken_and_copies_judged_per_sim(tmp_path):
    """With n_sims 2 the ids interleave (sim k: k, k + 2, ...) and the two sims' stamps in any order:
    an older-stamped episode of one sim is not a copy of the other's newer one. Per sim, re-deliveries
    after a learner restart are still recognised."""
    clock = Clock()
    loop = make_loop(tmp_path, clock, n_sims=2)
    loop.start()
    t = 3_000_000_000_000
    arrivals = [(0, t + 5), (2, t + 9), (1, t + 1), (4, t + 12), (3, t + 4), (5, t + 6)]  # sim 1 lags behind
    for eid, stamp in arrivals:
        loop.on_online_episode(online(eid), stamp_ns=stamp)
    assert sorted(e.episode_id for _, e in loop.matcher.held_online) == [0, 1, 2, 3, 4, 5]
    assert loop.counters["episodes_redelivered"] == 0
    loop.tick()
    loop.save_checkpoint()
    again = make_loop(tmp_path, clock, n_sims=2)
    for eid, stamp in arrivals:  # both sims' histories re-delivered after the restart
        again.on_online_episode(online(eid), stamp_ns=stamp)
    assert not again.matcher.held_online and again.counters["episodes_redelivered"] == 6
    again.on_online_episode(online(7), stamp_ns=t + 7)  # sim 1's next one, older than sim 0's newest
    assert [e.episode_id for _, e in again.matcher.held_online] == [7]
    with pytest.raises(Exception, match="n_sims"):
        make_loop(tmp_path / "bad", clock, n_sims=0)


def _waiting_loop(tmp_path, evaluate):
    cfg = LearnerNodeConfig.from_dict(dict(
        env_id="FetchReach-v4", total_steps=1000, torch_threads=1, run_dir=str(tmp_path), finetune_threshold=0.0,
        feedback_timeout_s=5.0, demo_wait_s=1000.0, ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=8),
        replay=dict(capacity=2000), augmentation=dict(condition="q_augmentation"), eval=dict(every_steps=500, n_episodes=1)))
    loop = LiveLoop(cfg, cfg.learner_config(), clock=Clock())
    if evaluate is not None:
        loop.learner.evaluate = evaluate
    loop.start()
    return loop


def test_the_step0_evaluation_does_not_hold_up_windows_and_feedback(tmp_path):
    import threading
    import time

    release, real = threading.Event(), None

    def slow_evaluate(env, **kw):
        release.wait(10)
        return real(env, **kw)

    loop = _waiting_loop(tmp_path, slow_evaluate)
    real = type(loop.learner).evaluate.__get__(loop.learner)
    assert loop.tick() is False and loop.eval_thread is not None and loop.eval_thread.is_alive()
    loop.on_window(10, None, 0, None)  # what the node's executor does meanwhile
    loop.on_feedback(10, DecodeResult(2, 0.9, float("nan")))
    assert loop.tick() is False and not loop.session.rows  # still evaluating: nothing recorded, nothing started twice
    assert loop.counters["feedback_received"] == 1 and loop.matcher.feedback[10].predicted_class == 2
    release.set()
    for _ in range(200):
        loop.tick()
        if loop.eval_thread is None:
            break
        time.sleep(0.05)
    assert len(loop.session.rows) == 1 and loop.session.rows[0]["env_steps"] == 0 and loop.eval_thread is None
    loop.close()


def test_a_failed_step0_evaluation_is_raised_in_the_nodes_thread(tmp_path):
    def broken(env, **kw):
        raise RuntimeError("sim exploded")

    loop = _waiting_loop(tmp_path, broken)
    loop.tick()
    loop.eval_thread.join(5)
    with pytest.raises(RuntimeError, match="sim exploded"):
        loop.tick()
    loop.close()


def test_a_stop_during_the_step0_evaluation_ends_it_between_episodes(tmp_path):
    import time

    loop = _waiting_loop(tmp_path, None)
    loop.cfg.eval.n_episodes = 25  # the real evaluation, 25 episodes: far longer than the stop may take
    loop.tick()
    assert loop.eval_thread.is_alive()
    t0 = time.monotonic()
    loop.close()  # Ctrl-C / SIGTERM in the node
    assert not loop.eval_thread.is_alive() and time.monotonic() - t0 < 10
    assert not loop.session.rows and loop.session.checkpoint_path.exists()


def test_a_tick_budget_leaves_the_rest_of_a_backlog_for_the_next_ticks(tmp_path):
    """tick_budget_s: a tick learns ready episodes until its budget is spent (one at least) and
    returns, so the node reads its topics (feedback, windows) in between; 0 learns them all at once.
    Nothing is lost: later ticks take the rest, in arrival order."""
    t = 3_000_000_000_000
    clock = Clock()
    loop = make_loop(tmp_path, clock, tick_budget_s=1e-9)
    loop.start()
    loop.tick()  # the step-0 evaluation
    for i in range(4):
        loop.on_online_episode(online(i), stamp_ns=t + i)
    loop.tick()
    assert [e.episode_id for _, e in loop.matcher.held_online] == [1, 2, 3]
    learned = []
    for _ in range(3):
        loop.tick()
        learned.append(loop.learner.episodes + len(loop.session.backlog))
    assert not loop.matcher.held_online and learned == [2, 3, 4]
    unbounded = make_loop(tmp_path / "all", Clock())
    unbounded.start()
    unbounded.tick()
    for i in range(4):
        unbounded.on_online_episode(online(i), stamp_ns=t + i)
    unbounded.tick()
    assert not unbounded.matcher.held_online and unbounded.learner.episodes + len(unbounded.session.backlog) == 4
    with pytest.raises(Exception, match="tick_budget_s"):
        make_loop(tmp_path / "bad", Clock(), tick_budget_s=-1.0)


class _RunsCode:
    def __reduce__(self):
        import os

        return (os.system, ("true",))


def test_a_hostile_checkpoint_on_resume_is_one_sentence_and_leaves_the_run_directory_alone(tmp_path):
    """Issue 39: the learner node printed a 40-line traceback ending in torch's advice to pass
    weights_only=False, and left an empty TensorBoard event file behind."""
    import torch

    from neuroloop_nodes.configbase import ConfigError

    run = tmp_path / "run"
    run.mkdir()
    torch.save({"format": 1, "x": _RunsCode()}, run / "checkpoint.pt")
    before = sorted(p.name for p in run.iterdir())
    with pytest.raises(ConfigError) as e:
        make_loop(run, lambda: 0.0)
    msg = str(e.value)
    assert msg.startswith("parameter 'resume' is true but the checkpoint cannot be used") and "checkpoint.pt" in msg
    assert "weights_only" not in msg and ("posix.system" in msg or "os.system" in msg), msg
    assert sorted(p.name for p in run.iterdir()) == before  # no events.out.tfevents, nothing else
