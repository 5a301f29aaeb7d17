"""The trainer writes TensorBoard event files in its run directory; they read back with
TensorBoard's own reader (what `tensorboard --logdir runs` shows)."""

import numpy as np

from neuroloop_nodes.agent.config import LearnerConfig
from neuroloop_nodes.agent.demos import expert_demonstrations
from neuroloop_nodes.loop.trainer import Trainer


def _scalars(run_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_trainer_writes_the_scalars_a_user_reads_in_tensorboard(tmp_path):
    cfg = LearnerConfig.from_dict(dict(
        total_steps=400, torch_threads=1, replay=dict(capacity=5000),
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=16),
        schedule=dict(unit="episodes", every=1, gradient_steps=2),
        augmentation=dict(condition="q_augmentation"), demos=dict(granularity="binary"),
        eval=dict(every_steps=200, n_episodes=1)))
    demos = expert_demonstrations(2, "binary", seed=0, max_episode_steps=50)
    tr = Trainer(cfg, tmp_path / "run", demos=demos, progress=False)
    tr.run()
    s = _scalars(tmp_path / "run")
    for tag in ("eval/success_rate", "eval/mean_return", "train/critic_loss", "train/actor_loss", "train/q_mean",
                "neural/mean_bonus", "neural/label_balanced_accuracy", "speed/env_steps_per_s"):
        assert tag in s, (tag, sorted(s))
    assert [step for step, _ in s["eval/success_rate"]] == [r["env_steps"] for r in tr.rows]
    np.testing.assert_allclose([v for _, v in s["eval/success_rate"]], [r["success_rate"] for r in tr.rows])
    # what the injection applied: the expert feedback's labels against the true ones
    ba = s["neural/label_balanced_accuracy"][-1][1]
    assert 0.0 <= ba <= 1.0 and abs(ba - tr.learner.signal.balanced_accuracy) < 1e-6
    assert all(v > 0 for _, v in s["speed/env_steps_per_s"])
    assert not any(p.suffix == ".tmp" for p in (tmp_path / "run").iterdir())


class _Watcher:
    """Continuous feedback on every online step: the true error plus noise (the trainer's ``online``
    source interface, as loop/feedback.InProcessFeedback offers it)."""

    def __init__(self):
        self.rng = np.random.default_rng(0)

    def take(self, ep):
        from neuroloop_nodes.types import Feedback, Granularity

        truth = self.rng.random(ep.n_steps).astype(np.float32)
        ep.labels["continuous"] = truth
        est = np.clip(truth + 0.3 * self.rng.standard_normal(ep.n_steps), 0, 1).astype(np.float32)
        return [(ep, Feedback(Granularity.CONTINUOUS, np.full(ep.n_steps, -1), np.ones(ep.n_steps, np.float32), est))]


def test_tensorboard_shows_the_online_bonus_applied_and_the_labels_pearson_r(tmp_path):
    """Issue 39 item 5 / issue 36: for continuous labels the balanced accuracy is empty; the online
    labels' Pearson r and the bonus the learner applied to online steps are written instead."""
    cfg = LearnerConfig.from_dict(dict(
        total_steps=400, torch_threads=1, replay=dict(capacity=5000),
        ddpg=dict(actor_hidden=[16], critic_hidden=[16], batch_size=16),
        schedule=dict(unit="episodes", every=1, gradient_steps=2),
        augmentation=dict(condition="q_augmentation", labels="constant", centre=True, online_centre=True,
                          online_centring="online"),
        feedback=dict(mode="decoded"),
        demos=dict(granularity="continuous"), eval=dict(every_steps=200, n_episodes=1)))
    demos = expert_demonstrations(2, "continuous", seed=0, max_episode_steps=50)
    tr = Trainer(cfg, tmp_path / "run", demos=demos, progress=False, online=_Watcher())
    tr.run()
    s = _scalars(tmp_path / "run")
    for tag in ("neural/online_mean_bonus", "neural/online_bonus_sd", "neural/online_label_agreement"):
        assert tag in s, (tag, sorted(s))
    r = s["neural/online_label_agreement"][-1][1]
    assert 0.5 < r < 1.0 and abs(r - tr.learner.applied.agreement) < 1e-6  # noisy but informative labels
    assert abs(s["neural/online_mean_bonus"][-1][1]) < 0.1  # centred by the online steps' own mean
