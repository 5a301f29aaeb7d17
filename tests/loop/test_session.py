"""The Session's rules, driven with a fake learner, fake episodes and a fake clock."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.fileio import allow_in_checkpoints
from neuroloop_nodes.loop.session import Callback, Driver, Session, next_multiple


@dataclass
class Ep:
    n_steps: int = 50
    episode_id: int = 0


allow_in_checkpoints(Ep)  # this test double rides in checkpoints (weights_only loading allows listed types only)


class FakeLearner:
    """What a Session uses of the Learner: counters, add/inject/update, save/load."""

    def __init__(self, cfg: LearnerConfig) -> None:
        self.cfg = cfg
        self.env_steps = self.online_steps = self.injected_steps = self.episodes = self.updates = self.version = 0
        self.added: list = []
        self.injected_calls = 0

    def add_episode(self, ep, feedback=None) -> None:
        self.added.append((ep.episode_id, feedback))
        self.env_steps += ep.n_steps
        self.online_steps += ep.n_steps
        self.episodes += 1

    def maybe_update(self) -> int:
        if self.episodes % self.cfg.schedule.every == 0:
            self.updates += 1
            self.version += 1
            return 1
        return 0

    def inject_demonstrations(self, demos) -> int:
        self.injected_calls += 1
        n = sum(ep.n_steps for ep, _ in demos)
        self.env_steps += n
        self.injected_steps += n
        return n

    COUNTERS = ("env_steps", "online_steps", "injected_steps", "episodes", "updates", "version")

    def save(self, path, extra=None):
        torch.save({"counters": {k: getattr(self, k) for k in self.COUNTERS}, "extra": extra}, path)
        return path

    def load_state_dict(self, d) -> None:
        for k, v in d["counters"].items():
            setattr(self, k, v)


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def make_cfg(**kw) -> LearnerConfig:
    base = dict(total_steps=1000, eval=dict(every_steps=100, n_episodes=1), schedule=dict(every=2, gradient_steps=1),
                augmentation=dict(condition="baseline"), checkpoint_every_steps=300)
    for k, v in kw.items():
        if isinstance(v, dict):
            base[k] = {**base.get(k, {}), **v}
        else:
            base[k] = v
    return LearnerConfig.from_dict(base)


def make_session(tmp_path, cfg=None, **kw):
    cfg = cfg or make_cfg()
    clock = Clock()
    s = Session(cfg, FakeLearner(cfg), tmp_path, clock=clock, **kw)
    return s, clock


DEMOS = [(Ep(50, 1000 + i), None) for i in range(3)]


def drive(s: Session, bursts, success=lambda row_index: 0.0, demos=DEMOS):
    """A driver like the node's: each tick evaluates/injects when due, then hands over a burst."""
    ids = iter(range(10**6))
    for burst in bursts:
        if s.evaluation_due:
            s.record_evaluation(success(len(s.rows)), -1.0, 1)
        if s.injection_due:
            s.inject(demos)
        for _ in range(burst):
            s.add_online(Ep(50, next(ids)))
        s.drain_backlog()
        if s.finished:
            break
    return s


def test_the_formula():
    assert [next_multiple(n, 100) for n in (0, 99, 100, 150, 250)] == [100, 100, 200, 200, 300]


def test_evaluations_happen_at_exactly_the_configured_counts_under_bursts(tmp_path):
    steady, _ = make_session(tmp_path / "a")
    drive(steady, [1] * 200)
    bursty, _ = make_session(tmp_path / "b")
    drive(bursty, [7, 0, 13, 1, 0, 25, 3] * 30)
    want = [0, 200, 300, 400, 500, 600, 700, 800, 900, 1000]  # 150 injected steps right after step 0
    assert [r["env_steps"] for r in steady.rows] == want
    assert [r["env_steps"] for r in bursty.rows] == want
    # every online episode was learned from, in arrival order (none lost in the backlog)
    ids = [i for i, _ in bursty.learner.added]
    assert ids == sorted(ids) and bursty.learner.online_steps + 150 == bursty.learner.env_steps
    assert steady.finished and bursty.finished and bursty.learner.env_steps == 1000
    assert (tmp_path / "b" / "results.csv").read_text().count("\n") == len(want) + 1


def test_the_backlog_holds_episodes_while_an_evaluation_is_due(tmp_path):
    s, _ = make_session(tmp_path, make_cfg(augmentation=dict(condition="none")))
    assert s.evaluation_due and s.add_online(Ep()) == 0 and len(s.backlog) == 1
    s.record_evaluation(0.0, 0.0, 1)
    s.add_online(Ep())  # joins behind the waiting one
    assert len(s.backlog) == 2 and s.learner.env_steps == 0
    s.drain_backlog()
    assert s.learner.env_steps == 100 and not s.backlog and s.evaluation_due
    s.add_online(Ep())
    assert s.backlog and s.learner.env_steps == 100


def test_injection_at_the_threshold(tmp_path):
    successes = [0.0, 0.1, 0.3, 0.6, 0.2, 0.9]
    s, _ = make_session(tmp_path, make_cfg(demos=dict(finetune_threshold=0.5)))
    drive(s, [1] * 200, success=lambda i: successes[min(i, len(successes) - 1)])
    rows = [(r["env_steps"], r["success_rate"], r["injected"]) for r in s.rows]
    assert rows[:6] == [(0, 0.0, False), (100, 0.1, False), (200, 0.3, False), (300, 0.6, False),
                        (500, 0.2, True), (600, 0.9, True)]  # 300 + 150 injected, next multiple 500
    assert s.learner.injected_calls == 1 and s.learner.injected_steps == 150


def test_threshold_zero_injects_after_the_step_zero_evaluation_before_online_learning(tmp_path):
    s, _ = make_session(tmp_path)
    assert not s.injection_due  # no evaluation yet
    s.record_evaluation(0.0, -50.0, 1)
    assert s.injection_due and s.learner.online_steps == 0
    s.inject(DEMOS)
    assert not s.injection_due and s.next_eval == 200  # the next multiple above the 150 injected steps


def test_nothing_to_inject_counts_as_injected(tmp_path):
    s, _ = make_session(tmp_path, make_cfg(augmentation=dict(condition="none")))
    s.record_evaluation(1.0, 0.0, 1)
    assert s.injected and not s.injection_due


def test_injection_decided_by_the_last_evaluation_after_resume(tmp_path):
    s, _ = make_session(tmp_path)
    s.record_evaluation(0.0, -50.0, 1)
    s.save_checkpoint()  # stopped between the step-0 evaluation and the injection
    r, _ = make_session(tmp_path)
    r.resume()
    assert r.rows == s.rows and not r.injected and r.injection_due and not r.evaluation_due
    r.inject(DEMOS)
    assert r.learner.injected_steps == 150


def test_checkpoint_round_trip(tmp_path):
    s, clock = make_session(tmp_path)
    drive(s, [3] * 4)
    s.add_online(Ep(50, 99))
    s.next_eval = s.learner.env_steps  # an evaluation is due: the next episode waits in the backlog
    s.add_online(Ep(50, 100))
    clock.t += 12.5
    extra = {"driver": [1, 2]}
    s.save_checkpoint(**extra)
    r, clock2 = make_session(tmp_path)
    got = r.resume()
    assert got["driver"] == [1, 2]
    assert r.rows == s.rows and r.injected == s.injected and r.next_eval == s.next_eval
    assert r.next_checkpoint == s.next_checkpoint == next_multiple(s.learner.env_steps, 300)
    waiting = [e.episode_id for e, _, _ in s.backlog]
    assert [e.episode_id for e, _, _ in r.backlog] == waiting and waiting[-1] == 100
    assert r.learner.env_steps == s.learner.env_steps and r.wall_s == pytest.approx(12.5)
    clock2.t += 1.0
    assert r.elapsed_s == pytest.approx(13.5)


def test_checkpoints_fall_due_by_steps_and_by_time(tmp_path):
    s, clock = make_session(tmp_path, checkpoint_period_s=30.0)
    assert not s.checkpoint_due()
    clock.t += 31
    assert s.checkpoint_due()
    s.save_checkpoint()
    assert not s.checkpoint_due()
    s.learner.env_steps = 300
    assert s.checkpoint_due()
    s.save_checkpoint()
    assert s.next_checkpoint == 600 and not s.checkpoint_due()


def test_callbacks_see_evaluations_injections_updates_checkpoints(tmp_path):
    seen = []

    class Spy(Callback):
        def on_evaluation(self, session, row):
            seen.append(("eval", row["env_steps"]))

        def on_injection(self, session, n):
            seen.append(("inject", n))

        def on_update(self, session, n):
            seen.append(("update", n))

        def on_checkpoint(self, session, path):
            seen.append(("ckpt", path.name))

    s, _ = make_session(tmp_path, callbacks=[Spy()])
    drive(s, [1, 1, 1])
    s.save_checkpoint()
    assert seen == [("eval", 0), ("inject", 150), ("eval", 200), ("update", 1), ("ckpt", "checkpoint.pt")]


def test_row_columns_and_extras(tmp_path):
    s, clock = make_session(tmp_path, results_file="eval.csv")
    clock.t += 2.0
    row = s.record_evaluation(0.25, -40.0, 5, policy_version=3)
    assert row["policy_version"] == 3 and row["wall_s"] == 2.0 and row["granularity"] == "ternary"
    header = (tmp_path / "eval.csv").read_text().splitlines()[0].split(",")
    assert header[-1] == "policy_version" and header[0] == "run"


def test_stop_at_success_ends_the_run_at_the_first_evaluation_that_reaches_it(tmp_path):
    successes = [0.0, 0.2, 0.5, 0.95, 1.0]
    s, _ = make_session(tmp_path, make_cfg(eval=dict(stop_at_success=0.9)))
    drive(s, [1] * 200, success=lambda i: successes[min(i, len(successes) - 1)])
    assert s.finished and s.target_reached
    assert [r["success_rate"] for r in s.rows] == [0.0, 0.2, 0.5, 0.95]
    assert s.learner.env_steps < s.cfg.total_steps
    never, _ = make_session(tmp_path / "b")  # 0 = off: runs to total_steps even at success 1.0
    drive(never, [1] * 200, success=lambda i: 1.0)
    assert never.learner.env_steps == 1000 and not never.target_reached


def test_stop_at_success_is_validated_and_resumable():
    with pytest.raises(Exception, match="eval.stop_at_success"):
        make_cfg(eval=dict(stop_at_success=1.5))
    assert "eval.stop_at_success" in LearnerConfig.RESUMABLE_KEYS


def test_an_evaluation_run_elsewhere_records_the_counts_it_froze_while_learning_goes_on(tmp_path):
    s, _ = make_session(tmp_path)
    s.record_evaluation(0.0, -1.0, 1)
    s.inject(DEMOS)
    s.add_online(Ep(50, 0))
    assert s.evaluation_due  # 200 env steps: the evaluation at 200 is due
    at = s.begin_evaluation()
    assert not s.evaluation_due and s.state_dict()["next_eval"] == 200  # a checkpoint now: evaluate at once on resume
    s.add_online(Ep(50, 1))  # learning goes on: nothing waits in the backlog
    assert not s.backlog and s.learner.episodes == 2
    row = s.record_evaluation(0.5, -2.0, 1, at=at)
    assert (row["env_steps"], row["online_steps"], row["episodes"]) == (200, 50, 1)
    assert s.pending_eval is None and s.next_eval == 300 and s.state_dict()["next_eval"] == 300
    s.add_online(Ep(50, 2))
    assert s.evaluation_due and s.rows[-1] is row  # 300: the next one is due, counted as before


class RecordingDriver(Driver):
    """A driver that collects one 50-step episode a round and writes down each hook the round calls."""

    def __init__(self, demos_after_round: int = 0, stop_after_round: int | None = None) -> None:
        self.calls: list[str] = []
        self.round = 0
        self.demos_after_round, self.stop_after_round = demos_after_round, stop_after_round
        self.next_id = 0

    @property
    def stop_requested(self) -> bool:
        return self.stop_after_round is not None and self.round > self.stop_after_round

    def poll(self, session):
        self.round += 1
        self.calls.append("poll")

    def evaluate(self, session):
        self.calls.append("evaluate")
        session.record_evaluation(0.0, -50.0, 1)

    def demonstrations(self, session):
        self.calls.append("demonstrations")
        return [(Ep(50, -1), None)] if self.round > self.demos_after_round else None

    def inject(self, session, demos):
        self.calls.append("inject")
        super().inject(session, demos)

    def learn(self, session):
        self.calls.append("learn")
        super().learn(session)

    def save_checkpoint(self, session):
        self.calls.append("checkpoint")
        super().save_checkpoint(session)

    def collect(self, session):
        self.calls.append("collect")
        session.add_online(Ep(50, self.next_id))
        self.next_id += 1


def test_one_round_runs_the_hooks_in_the_one_order_and_ends_the_run(tmp_path):
    cfg = make_cfg(total_steps=250, augmentation=dict(condition="q_augmentation"), demos=dict(finetune_threshold=0.0),
                   checkpoint_every_steps=100)
    learner = FakeLearner(cfg)
    s, d = Session(cfg, learner, tmp_path), RecordingDriver(demos_after_round=1)
    s.start()
    assert s.step(d) is None  # step 0: evaluated; the demonstrations are not there yet
    assert d.calls == ["poll", "evaluate", "demonstrations", "learn", "collect"]
    d.calls.clear()
    assert s.step(d) is None  # they are now: injected at 50 env steps (the next evaluation at 200), checkpoint at 100
    assert d.calls == ["poll", "demonstrations", "inject", "learn", "checkpoint", "collect"]
    assert learner.injected_calls == 1 and learner.env_steps == 150
    rounds = 2
    while (st := s.step(d)) is None:
        rounds += 1
    assert st == "finished" and [r["env_steps"] for r in s.rows] == [0, 200]
    assert learner.injected_calls == 1 and learner.env_steps == 250 and rounds == 4


def test_a_busy_driver_holds_the_round_and_a_stop_ends_it_after_learning(tmp_path):
    class Busy(RecordingDriver):
        busy = True

    cfg = make_cfg()
    s = Session(cfg, FakeLearner(cfg), tmp_path)
    d = Busy()
    assert s.step(d) is None and d.calls == ["poll"] and not s.rows  # e.g. an evaluation thread still runs
    d = RecordingDriver(stop_after_round=1)
    assert s.step(d) is None and s.step(d) == "stopped"
    # the stopped round evaluated what was due (100 env steps) and learned what waited; it collected nothing
    assert d.calls[-3:] == ["poll", "evaluate", "learn"] and [r["env_steps"] for r in s.rows] == [0, 100]
