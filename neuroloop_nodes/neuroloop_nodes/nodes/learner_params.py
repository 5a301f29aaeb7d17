"""The learner node's parameters: composed from the core sections it uses, plus its own.

Loop-wide settings (``env_id``, ``max_episode_steps``, ``seed``,
``granularity``, ``interaction_task``, ``feedback.mode``) come once from the
parameters file's ``/**`` section. The core's ``ddpg``, ``schedule``, ``replay``,
``augmentation``, ``feedback`` and ``eval`` sections are the learner core's own (the
node runs exactly what the in-process trainer runs). What the node does not
use is not a parameter: the ``demos`` section's data source (the
demonstrations arrive on a topic), ``checkpoint_every_steps`` (the node
checkpoints every ``checkpoint_period_s``), ``schedule.overlap`` and
``schedule.collectors`` (in-process trainer options; the graph's parallel
collectors are its ``sim`` instances).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from neuroloop_nodes.agent.config import (AugmentationConfig, DDPGConfig, DemoConfig, EvalConfig, FeedbackConfig,
                                          LearnerConfig, ReplayConfig, ScheduleConfig)
from neuroloop_nodes.configbase import ConfigSection, check_choice, check_enum, check_path, check_range
from neuroloop_nodes.defaults import FEEDBACK_TIMEOUT_S
from neuroloop_nodes.types import Granularity, InteractionTask

__all__ = ["LearnerNodeConfig", "EXCLUDED", "CORE_DOCS"]

_CORE = {f.name: f for f in dataclasses.fields(LearnerConfig)}
_DEMOS = {f.name: f for f in dataclasses.fields(DemoConfig)}

# Core parameters the node leaves at their defaults (not declared).
EXCLUDED = ("schedule.overlap", "schedule.collectors")

# Descriptions of the core fields that carry no comment in agent/config.py (yet).
CORE_DOCS = {
    "ddpg.actor_hidden": "actor MLP hidden layer sizes",
    "ddpg.critic_hidden": "critic MLP hidden layer sizes",
    "ddpg.actor_lr": "Adam learning rate of the actor",
    "ddpg.critic_lr": "Adam learning rate of the critic",
    "ddpg.gamma": "discount factor",
    "ddpg.batch_size": "transitions per gradient step",
    "schedule.unit": "what the schedule counts: online 'episodes' or online env 'steps'",
    "schedule.every": "run one update cycle every this many units (online data only)",
    "schedule.gradient_steps": "gradient steps per update cycle, followed by one soft target update",
    "augmentation.condition": "which quantity the neural signal modulates: none (no demonstrations), baseline "
                              "(demonstrations without signal), prioritization, reward, q_augmentation, all, bc (label-weighted "
                              "cloning of the demonstrations), advantage_bc (the centred Q bonus as a weight on "
                              "cloning the steps it favours, online ones included), label_model (a model fitted to "
                              "the labels pulls the actor towards the actions it predicts are judged better)",
    "augmentation.labels": "where the labels come from: decoded, oracle, shuffled, inverted, constant (controls)",
    "augmentation.mu_reward": "reward bonus per class, index 0 = optimal (n = (x + c * mu[y]) * beta)",
    "augmentation.mu_priority": "priority bonus per class, index 0 = optimal",
    "augmentation.mu_q": "Q-target bonus per class, index 0 = optimal",
    "augmentation.beta_reward": "scale of the reward augmentation",
    "augmentation.beta_priority": "scale of the priority augmentation",
    "augmentation.beta_q": "scale of the Q augmentation",
}


def _core(name: str, doc: str):
    return field(default=_CORE[name].default, metadata={"doc": doc})


@dataclass
class LearnerNodeConfig(ConfigSection):
    # -- loop-wide (loop.yaml's /** section gives them to every node) --
    env_id: str = _core("env_id", "Fetch task id (gymnasium-robotics); the sim runs the same")
    max_episode_steps: int = _core("max_episode_steps", "env steps per episode (the sim's episodes have this length)")
    seed: int = _core("seed", "seed of the learner's networks, exploration and replay sampling")
    granularity: str = field(default=_DEMOS["granularity"].default, metadata={
        "doc": "granularity of the neural feedback expected from the decoder: binary | ternary | continuous"})
    interaction_task: str = field(default=_DEMOS["task"].default, metadata={
        "doc": "interaction task of the replayed recordings (passive | active | pooled), reported in the status"})
    n_sims: int = field(default=1, metadata={
        "doc": "sims feeding this learner (loop-wide: each numbers its episodes sim_index + n_sims * k)"})
    # -- the run --
    total_steps: int = _core("total_steps", "env steps of the run, injected ones included; done after its evaluation")
    torch_threads: int = _core("torch_threads", "torch intra-op threads (0 = leave torch's default)")
    save_replay: bool = _core("save_replay", "include the replay buffer in checkpoints (needed for exact resume)")
    finetune_threshold: float = field(default=_DEMOS["finetune_threshold"].default, metadata={
        "doc": "inject the demonstrations once an evaluation's success rate reaches this; 0.0 = before online learning"})
    demo_episodes: int = field(default=_DEMOS["episodes"].default, metadata={
        "doc": "inject only this many of the demonstrated episodes received, a draw seeded by seed (0 = all)"})
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    augmentation: AugmentationConfig = field(default_factory=AugmentationConfig)
    # feedback.mode is loop-wide (the replay's participant watches when it is not off); the learner holds each
    # online episode feedback.wait_s for its windows and credits them by feedback.credit
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    # -- the node --
    run_dir: str = "runs/loop"  # checkpoint.pt, eval.csv, summary.md, learning_curve.png, feedback logs
    resume: bool = True  # continue from run_dir/checkpoint.pt if it exists
    status_period_s: float = 1.0  # seconds between LearnerStatus messages
    # learning time one timer tick may take before the node reads its topics again (0 = learn every ready
    # episode at once): a backlog learned in one tick held the feedback of later episodes in the DDS queue
    tick_budget_s: float = 0.0
    checkpoint_period_s: float = 60.0  # seconds between checkpoints (and one at the end)
    demo_wait_s: float = 120.0  # wait this long for a complete demonstration stream, then inject what arrived
    feedback_timeout_s: float = FEEDBACK_TIMEOUT_S  # a demonstration waits this long after its last window for missing feedback
    # service (the sim evaluates; learning waits) | in_process (own env; learning waits) | background (a frozen copy
    # of the policy in a thread with its own env while learning and the sim go on); before online starts: own env
    evaluation: str = "service"
    log_feedback: bool = False  # write every applied feedback to run_dir/feedback_applied.csv (+ feedback_received.csv)
    tensorboard: bool = True  # TensorBoard event files in run_dir (tensorboard --logdir runs)

    def validate(self) -> None:
        check_enum("granularity", self.granularity, Granularity)
        check_enum("interaction_task", self.interaction_task, InteractionTask)
        check_range("finetune_threshold", self.finetune_threshold, 0.0, 1.0)
        check_range("demo_episodes", self.demo_episodes, 0, hint="0 = all")
        check_range("n_sims", self.n_sims, 1)
        check_range("tick_budget_s", self.tick_budget_s, 0, hint="seconds; 0 = no budget")
        for name in ("status_period_s", "checkpoint_period_s"):
            check_range(name, getattr(self, name), 0, lo_open=True)
        for name in ("demo_wait_s", "feedback_timeout_s"):
            check_range(name, getattr(self, name), 0)
        check_choice("evaluation", self.evaluation, ("service", "in_process", "background"))
        check_path("run_dir", self.run_dir, "the run's directory")
        self.learner_config()  # the core checks the rest, with the same names

    def learner_config(self) -> LearnerConfig:
        """The core's configuration this node runs (demonstrations come from the topic)."""
        return LearnerConfig(
            env_id=self.env_id, max_episode_steps=self.max_episode_steps, total_steps=self.total_steps,
            seed=self.seed, torch_threads=self.torch_threads, save_replay=self.save_replay,
            ddpg=self.ddpg, schedule=self.schedule, replay=self.replay, augmentation=self.augmentation,
            feedback=self.feedback, eval=self.eval, demos=DemoConfig(source="none", task=self.interaction_task, granularity=self.granularity,
                                             finetune_threshold=self.finetune_threshold, episodes=self.demo_episodes))
