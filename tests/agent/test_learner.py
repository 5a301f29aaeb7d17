import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from neuroloop_nodes.agent.config import ConfigError
from neuroloop_nodes.agent.learner import EnvSpec, Learner, actor_from_state
from neuroloop_nodes.loop.trainer import Trainer
from neuroloop_nodes.sim.fetch import make_env
from neuroloop_nodes.types import Episode, Feedback, Granularity

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def reach_env():
    return make_env("FetchReach-v4")


def test_evaluation_has_its_own_rng(tiny_cfg, reach_env):
    env, eval_env = reach_env, make_env("FetchReach-v4")
    L = Learner(tiny_cfg, EnvSpec.from_env(env))
    env.reset(seed=11)
    L.add_episode(env.rollout(L.policy(True)))
    rng_before = L.rng.bit_generator.state
    env_before = env.rng_state()
    r1 = L.evaluate(eval_env)
    r2 = L.evaluate(eval_env)
    assert L.rng.bit_generator.state == rng_before  # training RNG untouched
    assert env.rng_state() == env_before  # training env untouched
    assert r1.successes == r2.successes and r1.returns == r2.returns  # fixed seed set


def test_actor_state_reproduces_policy(tiny_cfg, reach_env):
    L = Learner(tiny_cfg, EnvSpec.from_env(reach_env))
    o, ag, g = reach_env.reset(seed=0)
    L.add_episode(reach_env.rollout(L.policy(True)))
    st = L.actor_state()
    assert st.params.dtype == np.float32 and st.params.ndim == 1
    np.testing.assert_allclose(actor_from_state(st)(o, ag, g), L.act(o, g, explore=False), atol=1e-6)


def test_update_schedule_counts_online_data(tiny_cfg, reach_env):
    cfg = tiny_cfg.with_overrides({"schedule.unit": "episodes", "schedule.every": 2, "schedule.gradient_steps": 3})
    L = Learner(cfg, EnvSpec.from_env(reach_env))
    reach_env.reset(seed=0)
    done = []
    for _ in range(5):
        L.add_episode(reach_env.rollout(L.policy(True)))
        done.append(L.maybe_update())
    assert done == [0, 3, 0, 3, 0] and L.updates == 6 and L.version == 2


def test_training_a_gradient_step_at_a_time_is_the_same_training(tiny_cfg, reach_env):
    """The learner node's train_within (a tick's budget cut into a cycle) runs the cycles maybe_update runs,
    step for step: the same weights; a cut cycle finishes at the next call, and a checkpoint taken while
    cycles are owed counts them as due again."""
    cfg = tiny_cfg.with_overrides({"schedule.unit": "episodes", "schedule.every": 2, "schedule.gradient_steps": 3})
    episodes = [reach_env.rollout(lambda o, ag, g: np.full(4, 0.1 * i, np.float32), seed=i) for i in range(4)]
    whole, cut = Learner(cfg, EnvSpec.from_env(reach_env)), Learner(cfg, EnvSpec.from_env(reach_env))
    for ep in episodes:
        whole.add_episode(ep)
        whole.maybe_update()
    calls = 0
    for ep in episodes:
        cut.add_episode(ep)
        cut.train_within(time.monotonic() - 1.0)  # a deadline already past: one gradient step per call
        calls += 1
        if ep is episodes[1]:
            assert cut.owes_cycles and cut.updates == 1 and cut.version == 0
            assert cut.state_dict(include_replay=False)["counters"]["_pending"] == 2  # the cut cycle is due again
        while cut.owes_cycles:
            cut.train_within(time.monotonic() - 1.0)
            calls += 1
    assert (cut.updates, cut.version, calls) == (whole.updates, whole.version, 8) == (6, 2, 8)
    for a, b in zip(whole.agent.actor.parameters(), cut.agent.actor.parameters()):
        assert torch.equal(a, b)
    assert cut.state_dict(include_replay=False)["counters"]["_pending"] == 0


def _demo(T=50, obs_dim=25):
    z = np.zeros
    ep = Episode(obs=z((T + 1, obs_dim), np.float32), achieved_goal=z((T + 1, 3), np.float32),
                 desired_goal=z(3, np.float32), actions=z((T, 4), np.float32), rewards=-np.ones(T, np.float32),
                 successes=z(T, bool), source="demonstration")
    return ep, Feedback(Granularity.TERNARY, np.zeros(T, np.int64), np.ones(T, np.float32))


def test_demonstration_with_wrong_shapes_is_named():
    env = make_env("FetchPickAndPlace-v4")
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(replay=dict(capacity=1000), augmentation=dict(condition="q_augmentation"),
                                       ddpg=dict(actor_hidden=[8], critic_hidden=[8])))
    L = Learner(cfg, EnvSpec.from_env(env))
    good, bad = _demo(), _demo()
    bad[0].achieved_goal = bad[0].achieved_goal[:, :2]
    with pytest.raises(ValueError, match=r"demonstration 1 .*'achieved_goal' must have shape \(51, 3\), got \(51, 2\)"):
        L.inject_demonstrations([good, bad])
    with pytest.raises(ValueError, match="tuple"):
        L.inject_demonstrations([good[0]])
    ep, fb = _demo()
    fb.confidence = fb.confidence[:10]
    with pytest.raises(ValueError, match="feedback has 50 steps"):
        L.inject_demonstrations([(ep, fb)])
    assert L.inject_demonstrations([good]) == 50 and L.injected_steps == 50 and L.env_steps == 50


def test_checkpoint_from_another_config_is_refused(tiny_cfg, reach_env, tmp_path):
    spec = EnvSpec.from_env(reach_env)
    path = Learner(tiny_cfg, spec).save(tmp_path / "c.pt")
    other = tiny_cfg.with_overrides({"ddpg.gamma": 0.9, "ddpg.critic_hidden": [16]})
    with pytest.raises(ConfigError, match=r"ddpg.critic_hidden: checkpoint \[32, 32\] vs now \[16\].*|ddpg.critic_hidden"):
        Learner.load(path, other, spec)
    with pytest.raises(ConfigError, match="ddpg.gamma: checkpoint 0.98 vs now 0.9"):
        Learner.load(path, other, spec)
    # run-length keys may change on resume
    Learner.load(path, tiny_cfg.replace(total_steps=5000), spec)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        Learner.load(tmp_path / "junk.pt", tiny_cfg, spec)
    with pytest.raises(FileNotFoundError):
        Learner.load(tmp_path / "missing.pt", tiny_cfg, spec)


def test_checkpoint_older_than_a_setting_resumes_with_its_default(tiny_cfg, reach_env, tmp_path):
    import torch

    spec = EnvSpec.from_env(reach_env)
    path = Learner(tiny_cfg, spec).save(tmp_path / "c.pt")
    d = torch.load(path, weights_only=False)
    del d["config"]["demos"]["fitting"]  # written before demos.fitting existed
    torch.save(d, path)
    Learner.load(path, tiny_cfg, spec)  # the default ("crossfit") is what it ran with
    with pytest.raises(ConfigError, match="demos.fitting: checkpoint 'crossfit' vs now 'in_sample'"):
        Learner.load(path, tiny_cfg.with_overrides({"demos.fitting": "in_sample"}), spec)


def _rows(tr):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in tr.rows]


def test_resume_is_bit_identical(tiny_cfg, tmp_path):
    full = Trainer(tiny_cfg, tmp_path / "full", progress=False, run_name="r")
    assert full.run() == "done"
    half = Trainer(tiny_cfg.replace(total_steps=500), tmp_path / "half", progress=False, run_name="r")
    half.run()
    resumed = Trainer(tiny_cfg, tmp_path / "half", progress=False, run_name="r")
    resumed.resume()
    assert resumed.run() == "done"
    a, b = full.learner.state_dict(), resumed.learner.state_dict()
    for k in ("actor", "critic", "actor_target", "critic_target"):
        for name, t in a["agent"][k].items():
            assert torch.equal(t, b["agent"][k][name]), (k, name)
    assert a["rng"] == b["rng"] and a["counters"] == b["counters"]
    assert np.array_equal(a["replay"]["obs"], b["replay"]["obs"])
    assert np.array_equal(a["replay"]["leaves"], b["replay"]["leaves"])
    assert _rows(full) == _rows(resumed)
    assert full.learner.updates > 0


def test_finetune_threshold_injects_once_success_reached(tmp_path):
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(
        total_steps=300, torch_threads=1, replay=dict(capacity=5000),
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=16),
        schedule=dict(unit="episodes", every=1, gradient_steps=1),
        augmentation=dict(condition="all"), eval=dict(every_steps=100, n_episodes=1)))
    demos = [_demo(), _demo()]
    tr = Trainer(cfg, tmp_path / "t0", demos=demos, progress=False)
    tr.run()
    assert tr.rows[0]["env_steps"] == 0 and tr.rows[0]["injected"] is False
    assert tr.rows[1]["injected"] is True and tr.learner.injected_steps == 100
    never = Trainer(cfg.with_overrides({"demos.finetune_threshold": 1.0}), tmp_path / "t1", demos=demos, progress=False)
    never.run()  # an untrained policy never reaches success 1.0 on pick-and-place
    assert never.learner.injected_steps == 0 and not never.injected


def _cli(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(REPO / "neuroloop_nodes"))
    return subprocess.Popen([sys.executable, "-m", "neuroloop_nodes.loop.train_cli", *args], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


TINY_SETS = ["--set", "env_id=FetchReach-v4", "--set", "torch_threads=1", "--set", "replay.capacity=5000",
             "--set", "ddpg.actor_hidden=[32]", "--set", "ddpg.critic_hidden=[32]", "--set", "eval.n_episodes=2",
             "--set", "eval.every_steps=500", "--set", "augmentation.condition=none"]


def test_cli_sigint_leaves_usable_checkpoint_and_resumes(tmp_path):
    out = tmp_path / "run"
    p = _cli(["train", "--out", str(out), "--no-progress", "--schedule", "her", "--set", "total_steps=1000000", *TINY_SETS])
    deadline = time.time() + 60
    while not (out / "results.csv").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    assert '"status": "interrupted"' in stdout
    d = Learner.read_checkpoint(out / "checkpoint.pt")
    steps = d["counters"]["env_steps"]
    assert steps > 0
    # resume with a larger... smaller budget: finishes at once, from the checkpoint
    p = _cli(["train", "--out", str(out), "--no-progress", "--resume", "--set", f"total_steps={steps + 100}"])
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 0, stderr
    assert Learner.read_checkpoint(out / "checkpoint.pt")["counters"]["env_steps"] == steps + 100


def test_cli_bad_input_exit_code(tmp_path, capsys):
    # in this process (the exit code is main's return; the command line itself: the SIGINT test below)
    from neuroloop_nodes.loop.train_cli import main

    assert main(["train", "--out", str(tmp_path / "x"), "--set", "ddpg.gamma=2"]) == 2
    stderr = capsys.readouterr().err
    assert "ddpg.gamma" in stderr and "[0, 1)" in stderr
    # resuming a run with a different config is refused and leaves the run untouched
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--no-progress", "--set", "total_steps=100", *TINY_SETS]) == 0
    before = (out / "config.yaml").read_text()
    capsys.readouterr()
    assert main(["train", "--out", str(out), "--no-progress", "--resume", "--set", "ddpg.gamma=0.9"]) == 2
    assert "ddpg.gamma: checkpoint 0.98 vs now 0.9" in capsys.readouterr().err
    assert (out / "config.yaml").read_text() == before


def test_cli_evaluate_takes_the_eval_sections_options_and_the_checkpoints_for_the_rest(tmp_path, capsys):
    """learn evaluate's options are the eval section's fields (issue 38: one name each): --n-episodes, --seed."""
    from neuroloop_nodes.loop.train_cli import main

    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--no-progress", "--set", "total_steps=100", *TINY_SETS,
                 "--set", "eval.n_episodes=3"]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(out / "checkpoint.pt"), "--n-episodes", "2", "--seed", "5"]) == 0
    assert json.loads(capsys.readouterr().out)["eval_episodes"] == 2
    assert main(["evaluate", str(out / "checkpoint.pt")]) == 0
    assert json.loads(capsys.readouterr().out)["eval_episodes"] == 3  # the checkpoint's eval section
    assert main(["evaluate", str(out / "checkpoint.pt"), "--n-episodes", "0"]) == 2
    assert "eval.n_episodes" in capsys.readouterr().err


def test_online_episode_with_live_feedback(reach_env):
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(env_id="FetchReach-v4", replay=dict(capacity=1000),
                                       ddpg=dict(actor_hidden=[8], critic_hidden=[8]),
                                       augmentation=dict(condition="q_augmentation", binary_mapping="last")))
    L = Learner(cfg, EnvSpec.from_env(reach_env))
    reach_env.reset(seed=0)
    ep = reach_env.rollout(L.policy(True))
    fb = Feedback(Granularity.BINARY, np.r_[np.zeros(25, np.int64), np.ones(25, np.int64)], np.full(50, 0.5, np.float32))
    L.add_episode(ep, fb)
    np.testing.assert_allclose(L.buffer.bonus[0, :, 2], np.r_[np.full(25, 0.5), np.full(25, -0.5)])
    assert L.buffer.mask[0, :, 2].all() and not L.buffer.mask[0, :, :2].any()
    assert L.online_steps == 50 and L.injected_steps == 0


def _whole_and_split(cfg, tmp_path, split_at: int, before_run=None):
    """One run whole, and one stopped at ``split_at`` steps and resumed; asserts equal actors and rows."""
    a = Trainer(cfg, tmp_path / "a", progress=False, run_name="r")
    if before_run is not None:
        before_run(a)
    a.run()
    b = Trainer(cfg.replace(total_steps=split_at), tmp_path / "b", progress=False, run_name="r")
    b.run()
    b = Trainer(cfg, tmp_path / "b", progress=False, run_name="r")
    b.resume()
    b.run()
    sa, sb = a.learner.state_dict(), b.learner.state_dict()
    for name, t in sa["agent"]["actor"].items():
        assert torch.equal(t, sb["agent"]["actor"][name])
    assert _rows(a) == _rows(b)
    return a, b


def test_pipelined_schedule_is_deterministic_and_resumes(tiny_cfg, tmp_path):
    a, b = _whole_and_split(tiny_cfg.with_overrides({"schedule.overlap": True}), tmp_path, 500)
    # same update-to-data ratio (5 per 100 steps); the cycle due at the last step stays pending
    assert a.learner.updates == b.learner.updates == 45 and a.learner._pending == 100


def test_parallel_collectors_are_deterministic_resume_and_keep_the_ratio(tiny_cfg, tmp_path):
    cfg = tiny_cfg.with_overrides({"schedule.overlap": True, "schedule.collectors": 2, "schedule.unit": "episodes",
                                   "schedule.every": 4})
    seen = []

    def record(tr):
        add = tr.session.add_online
        tr.session.add_online = lambda ep, *x, **k: (seen.append(ep), add(ep, *x, **k))[1]

    a, b = _whole_and_split(cfg, tmp_path, 400, before_run=record)
    # 20 episodes of 50 steps, 5 updates per 4 episodes; the cycle due with the last episodes stays pending
    assert a.learner.online_steps == b.learner.online_steps == 1000
    assert a.learner.updates == b.learner.updates == 20
    # the two envs play different episodes (own seeds and noise), ids in collection order
    assert [ep.episode_id for ep in seen] == list(range(20))
    assert not np.array_equal(seen[0].desired_goal, seen[1].desired_goal)
    assert not np.array_equal(seen[0].actions, seen[1].actions)


def test_parallel_collectors_need_the_pipelined_schedule(tiny_cfg):
    with pytest.raises(ConfigError, match="schedule.collectors.*schedule.overlap"):
        tiny_cfg.with_overrides({"schedule.collectors": 2})
    with pytest.raises(ConfigError, match="schedule.collectors"):
        tiny_cfg.with_overrides({"schedule.overlap": True, "schedule.collectors": 0})


def test_injection_decided_by_last_evaluation_after_resume(tmp_path):
    """A run stopped between its step-0 evaluation and the injection injects on resume."""
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(
        total_steps=100, torch_threads=1, replay=dict(capacity=5000),
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=16),
        augmentation=dict(condition="baseline"), eval=dict(every_steps=1000, n_episodes=1)))
    demos = [_demo(), _demo()]
    tr = Trainer(cfg, tmp_path / "r", demos=demos, progress=False)
    tr.evaluate()
    tr.save_checkpoint()
    tr = Trainer(cfg, tmp_path / "r", demos=demos, progress=False)
    tr.resume()
    tr.run()
    assert tr.injected and tr.learner.injected_steps == 100 and tr.learner.online_steps == 0


def test_kill_9_while_a_checkpoint_is_written_resumes_from_the_last_complete_one(tmp_path):
    """A learner killed mid-write: checkpoint.pt is still the last complete one (written to a temporary
    file, fsynced, renamed), and resuming from it ends exactly where an uninterrupted run does."""
    sets = [*TINY_SETS, "--set", "total_steps=1500", "--set", "checkpoint_every_steps=250", "--set", "eval.every_steps=750",
            "--set", "replay.capacity=2000000", "--set", "schedule.unit=steps", "--set", "schedule.every=100",
            "--set", "schedule.gradient_steps=2"]
    ref = _cli(["train", "--out", str(tmp_path / "ref"), "--no-progress", *sets])  # beside the cut run: the second core
    out = tmp_path / "run"
    p = _cli(["train", "--out", str(out), "--no-progress", *sets])
    deadline, killed = time.time() + 240, False
    while time.time() < deadline and p.poll() is None:
        mid_write = [f for f in out.glob(".checkpoint.pt.*.tmp")] if out.is_dir() else []
        if mid_write and (out / "checkpoint.pt").exists():
            os.kill(p.pid, signal.SIGKILL)
            killed = True
            break
        time.sleep(0.0005)
    p.wait(timeout=60)
    assert killed, "the run ended before a checkpoint write could be cut"
    d = Learner.read_checkpoint(out / "checkpoint.pt")
    steps = d["counters"]["env_steps"]
    assert steps > 0 and steps % 250 == 0
    p = _cli(["train", "--out", str(out), "--no-progress", "--resume"])
    _, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    assert not list(out.glob(".checkpoint.pt.*.tmp"))  # the killed writer's part is cleared by the next save
    assert ref.wait(timeout=300) == 0, ref.stderr.read()
    a = pd.read_csv(tmp_path / "ref" / "results.csv").drop(columns=["wall_s", "run"])
    b = pd.read_csv(out / "results.csv").drop(columns=["wall_s", "run"])
    pd.testing.assert_frame_equal(a, b)


def test_label_model_learner_fits_online_verdicts_only_and_resumes_its_model(reach_env):
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(env_id="FetchReach-v4", replay=dict(capacity=2000), seed=3,
                                       ddpg=dict(actor_hidden=[8], critic_hidden=[8], batch_size=32),
                                       augmentation=dict(condition="label_model", label_model_hidden=[8])))
    L = Learner(cfg, EnvSpec.from_env(reach_env))
    reach_env.reset(seed=0)
    demo = reach_env.rollout(L.policy(True))
    L.inject_demonstrations([(demo, Feedback(Granularity.TERNARY, np.zeros(50, np.int64), np.ones(50, np.float32)))])
    assert not L.buffer.mask[0, :, 2].any()  # a verdict on the expert's actions says nothing of the robot's
    ep = reach_env.rollout(L.policy(True))
    L.add_episode(ep, Feedback(Granularity.TERNARY, np.r_[np.zeros(25, np.int64), np.full(25, 2)], np.ones(50, np.float32)))
    assert L.buffer.mask[1, :, 2].all()
    L.update(3)
    summary = L.applied_summary()
    assert summary["label_model_pulls"] == 3 and summary["label_model_samples"] > 0
    import copy

    state = copy.deepcopy(L.state_dict())  # a checkpoint is a copy; the state dict holds live tensors
    M = Learner(cfg, EnvSpec.from_env(reach_env))
    M.load_state_dict(state)
    assert M.label_rng.bit_generator.state == L.label_rng.bit_generator.state
    for name, t in state["agent"]["label_model"].items():
        assert torch.equal(t, M.agent.label_model.state_dict()[name])
    L.update(1), M.update(1)
    for name, t in L.agent.actor.state_dict().items():
        assert torch.equal(t, M.agent.actor.state_dict()[name])


@pytest.mark.parametrize("condition", ["label_model", "q_augmentation"])
def test_a_label_use_without_demonstrations_centres_the_online_verdicts_alone(reach_env, condition):
    from neuroloop_nodes.agent.config import LearnerConfig

    cfg = LearnerConfig.from_dict(dict(env_id="FetchReach-v4", replay=dict(capacity=2000), seed=3,
                                       ddpg=dict(actor_hidden=[8], critic_hidden=[8], batch_size=32),
                                       demos=dict(source="none"),
                                       feedback=dict(mode="decoded"),
                                       augmentation=dict(condition=condition, labels="constant",
                                                         centre=True, online_centre=True, online_centring="online",
                                                         label_model_hidden=[8], label_model_fit="own_batch")))
    L = Learner(cfg, EnvSpec.from_env(reach_env))
    assert L.inject_demonstrations([]) == 0 and L.injected_steps == 0  # nothing demonstrated, nothing pooled
    reach_env.reset(seed=0)
    for _ in range(2):
        ep = reach_env.rollout(L.policy(True))
        L.add_episode(ep, Feedback(Granularity.TERNARY, np.r_[np.zeros(25, np.int64), np.full(25, 2)],
                                   np.ones(50, np.float32)))
    q = L.buffer.bonus[:2, :, 2][L.buffer.mask[:2, :, 2]]
    assert q.size == 100 and abs(float(q.mean())) < 1e-6 and q.std() > 0  # the online steps' own mean taken out
    L.update(2)
    assert np.isfinite(L.applied_summary()["online_mean_bonus"])


def test_demos_episodes_injects_the_same_seeded_subset_in_every_arm():
    from neuroloop_nodes.agent.config import LearnerConfig
    from neuroloop_nodes.agent.demos import subset_demonstrations

    env = make_env("FetchPickAndPlace-v4")
    demos = []
    for i in range(10):
        ep, fb = _demo()
        ep.episode_id = i
        demos.append((ep, fb))
    picked = [ep.episode_id for ep, _ in subset_demonstrations(demos, 3, seed=4)]
    assert picked == sorted(picked) and len(set(picked)) == 3
    assert picked == [ep.episode_id for ep, _ in subset_demonstrations(demos, 3, seed=4)]  # a seed's draw is fixed
    assert picked != [ep.episode_id for ep, _ in subset_demonstrations(demos, 3, seed=5)]
    assert len(subset_demonstrations(demos, 0, seed=4)) == 10 and len(subset_demonstrations(demos, 99, seed=4)) == 10
    steps = {}
    for condition in ("baseline", "q_augmentation"):  # a Baseline and a use of the labels: the same episodes
        cfg = LearnerConfig.from_dict(dict(replay=dict(capacity=1000), seed=4, demos=dict(episodes=3),
                                           augmentation=dict(condition=condition),
                                           ddpg=dict(actor_hidden=[8], critic_hidden=[8])))
        L = Learner(cfg, EnvSpec.from_env(env))
        steps[condition] = L.inject_demonstrations(demos)
        assert L.injected_steps == 150 and L.buffer.n_episodes_stored == 3
    with pytest.raises(ConfigError, match="demos.episodes"):
        LearnerConfig.from_dict(dict(demos=dict(episodes=-1)))
