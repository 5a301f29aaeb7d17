"""Learner configuration: every hyperparameter in one typed, validated place.

Defaults are the reference values of docs/design.md (the paper's DDPG +
HER set-up). Load from YAML with ``LearnerConfig.from_yaml(path)`` or from a
dict; unknown keys and out-of-range values raise
:class:`~neuroloop_nodes.configbase.ConfigError` naming the field and the
range it must lie in.

Sections:
  ddpg          networks, optimiser, targets, exploration, normalisation
  schedule      when gradient steps and target updates happen (agent/schedule.py)
  replay        buffer size, HER, prioritised replay
  augmentation  which quantity the neural signal modulates, mu arrays, beta (agent/signal_config.py)
  demos         where the demonstrations come from, when they are injected
  feedback      online feedback (agent/signal_config.py): whether (and which label control of) the
                participant's verdicts on the robot's own episodes reach the learner, and how they
                credit its steps
  eval          evaluation cadence and its fixed seed set
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from neuroloop_nodes.agent.schedule import ScheduleConfig
from neuroloop_nodes.agent.signal_config import (AUGMENTATION_CONDITIONS, FEEDBACK_MODES, LABEL_SOURCES,
                                                 ONLINE_CENTRINGS, ONLINE_CREDIT, ONLINE_LABEL_SOURCES,
                                                 ONLINE_ONLY_LABELS, AugmentationConfig, FeedbackConfig)
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_enum, check_range
from neuroloop_nodes.sim.fetch import SUPPORTED_ENVS
from neuroloop_nodes.types import Granularity, InteractionTask
from neuroloop_nodes.defaults import (DECODER, ENV_ID, EVAL_EPISODES, EVAL_SEED, EXPLORATION_NOISE_EPS,
                                      EXPLORATION_RANDOM_EPS, FITTING, GRANULARITY, INTERACTION_TASK, MAX_EPISODE_STEPS,
                                      NORMALISER)

__all__ = [
    "ConfigError",
    "DDPGConfig",
    "ReplayConfig",
    "AugmentationConfig",
    "DemoConfig",
    "EvalConfig",
    "FeedbackConfig",
    "LearnerConfig",
    "FEEDBACK_MODES",
    "ONLINE_CREDIT",
    "AUGMENTATION_CONDITIONS",
    "LABEL_SOURCES",
    "ONLINE_LABEL_SOURCES",
    "ONLINE_CENTRINGS",
    "ONLINE_ONLY_LABELS",
    "PROFILES",
]



@dataclass
class DDPGConfig(ConfigSection):
    actor_hidden: tuple[int, ...] = (256, 256, 256)
    critic_hidden: tuple[int, ...] = (512, 512, 512)
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    gamma: float = 0.98
    polyak: float = 0.95  # target <- polyak * target + (1 - polyak) * online (tau = 0.05)
    batch_size: int = 256
    action_l2: float = 1.0  # weight of mean((pi / max_action)^2) in the actor loss
    clip_target: bool = True  # clip the TD target to [-1/(1-gamma), 0]
    noise_eps: float = EXPLORATION_NOISE_EPS  # Gaussian exploration std, in units of max_action
    random_eps: float = EXPLORATION_RANDOM_EPS  # probability of a uniformly random action
    clip_obs: float = 5.0  # normalised observations and goals clipped to [-clip, clip]
    norm_eps: float = 0.01  # floor of the normaliser's std
    # "bf16": gradient steps under bfloat16 autocast (master weights fp32), fast only where the CPU
    # multiplies bf16 natively (AMX / AVX512-BF16); "auto": bf16 there, fp32 elsewhere (the choice is
    # logged). fp32 by default: the same numbers on every machine.
    precision: str = "fp32"

    def validate(self) -> None:
        for name in ("actor_hidden", "critic_hidden"):
            sizes = getattr(self, name)
            if len(sizes) < 1 or any((not isinstance(s, int)) or s < 1 or s > 65536 for s in sizes):
                raise ConfigError(f"parameter 'ddpg.{name}' must be a non-empty list of layer sizes in [1, 65536], got {list(sizes)}")
        check_range("ddpg.actor_lr", self.actor_lr, 0.0, 1.0, lo_open=True)
        check_range("ddpg.critic_lr", self.critic_lr, 0.0, 1.0, lo_open=True)
        check_range("ddpg.gamma", self.gamma, 0.0, 1.0, hi_open=True)
        check_range("ddpg.polyak", self.polyak, 0.0, 1.0)
        check_range("ddpg.batch_size", self.batch_size, 1, 65536)
        check_range("ddpg.action_l2", self.action_l2, 0.0)
        check_range("ddpg.noise_eps", self.noise_eps, 0.0, 10.0)
        check_range("ddpg.random_eps", self.random_eps, 0.0, 1.0)
        check_range("ddpg.clip_obs", self.clip_obs, 0.0, lo_open=True)
        check_range("ddpg.norm_eps", self.norm_eps, 0.0, lo_open=True)
        check_choice("ddpg.precision", self.precision, ("fp32", "bf16", "auto"))


@dataclass
class ReplayConfig(ConfigSection):
    capacity: int = 1_000_000  # transitions (episodes are stored whole, FIFO)
    her_k: int = 4  # "future" strategy: relabel with probability 1 - 1/(1 + k)
    prioritized: bool = True  # transition-level sum-tree PER; False = uniform
    alpha: float = 0.6  # priority exponent
    beta0: float = 0.4  # initial importance-sampling exponent, annealed linearly to 1
    beta_anneal_updates: int = 50_000  # gradient steps over which beta reaches 1
    priority_eps: float = 1e-6  # added to |TD error|
    priority_floor: float = 1e-3  # smallest priority after neural augmentation (> 0)
    # "td": Schaul-style PER, transition priorities from every gradient step's
    # TD errors, new transitions at the running max, IS weights in the loss.
    # "episode_static" (the reference): each step's |TD error| is computed once,
    # when the episode is stored; an episode is drawn with probability
    # proportional to its largest step priority, its step uniformly; never
    # updated, no IS weights.
    priority_mode: str = "td"
    # Never overwrite demonstration episodes when the ring is full (the
    # reference's buffer of 7e5 episodes never evicts anything); online
    # episodes are overwritten oldest first. Runs here stay below 1M transitions.
    keep_demonstrations: bool = True

    def validate(self) -> None:
        check_choice("replay.priority_mode", self.priority_mode, ("td", "episode_static"))
        check_range("replay.capacity", self.capacity, 1, 100_000_000)
        check_range("replay.her_k", self.her_k, 0, 64)
        check_range("replay.alpha", self.alpha, 0.0, 1.0)
        check_range("replay.beta0", self.beta0, 0.0, 1.0)
        check_range("replay.beta_anneal_updates", self.beta_anneal_updates, 1)
        check_range("replay.priority_eps", self.priority_eps, 0.0, lo_open=True)
        check_range("replay.priority_floor", self.priority_floor, 0.0, lo_open=True)

    @property
    def future_p(self) -> float:
        return 1.0 - 1.0 / (1.0 + self.her_k)




@dataclass
class DemoConfig(ConfigSection):
    """Demonstrations to inject (ignored when augmentation.condition = none).

    source: "dataset" decodes a dataset directory with the cross-fitted
    decoders (neuroloop_nodes.decoders.crossfit.decode_demonstrations);
    "expert" rolls out the scripted expert with synthetic feedback (for
    tests and smoke runs); "none" injects nothing.
    """

    source: str = "dataset"
    dataset_dir: str = ""
    cache_file: str = ""  # source = dataset: decoded demonstrations are read from / written to this file (arrays, no pickle)
    task: str = INTERACTION_TASK
    granularity: str = GRANULARITY
    noise_tau: float = 0.0
    n_expert_episodes: int = 100  # source = expert only
    episodes: int = 0  # inject only this many of the demonstration episodes, a seeded draw (0: all)
    finetune_threshold: float = 0.0  # inject once eval success >= this; 0.0 = before online learning
    # source = dataset: "crossfit" decodes each participant with a model trained on the others;
    # "calibrated" adds the first part of the participant's own session, as a real BCI calibrates;
    # "in_sample" (the reference code's, leaky: the model saw the decoded participant) for replication only
    fitting: str = FITTING
    # label-free per-session feature normalisation before decoding (data/features.py): none | session_causal
    normaliser: str = NORMALISER
    # source = dataset: the registered decoder that decodes the demonstrations: mlp (the paper's) | lda
    decoder: str = DECODER

    def validate(self) -> None:
        check_choice("demos.source", self.source, ("dataset", "expert", "none"))
        check_enum("demos.task", self.task, InteractionTask)
        check_enum("demos.granularity", self.granularity, Granularity)
        check_range("demos.noise_tau", self.noise_tau, 0.0, 1.0)
        check_choice("demos.fitting", self.fitting, ("in_sample", "crossfit", "calibrated"))
        check_choice("demos.normaliser", self.normaliser, ("none", "session_causal"))
        check_choice("demos.decoder", self.decoder, ("mlp", "lda"))
        check_range("demos.n_expert_episodes", self.n_expert_episodes, 1, 1_000_000)
        check_range("demos.episodes", self.episodes, 0, 1_000_000)
        check_range("demos.finetune_threshold", self.finetune_threshold, 0.0, 1.0)




@dataclass
class EvalConfig(ConfigSection):
    """Every ``every_steps`` env steps (injected ones included), ``n_episodes``
    deterministic episodes on seeds ``seed, seed + 1, ...`` in a separate env.
    ``stop_at_success`` > 0 ends the run at the first evaluation that reaches it
    (sweeps that measure time to a success level need not run on)."""

    every_steps: int = 10_000  # evaluate at env step 0 and every this many env steps (injected ones included)
    n_episodes: int = EVAL_EPISODES  # deterministic episodes per evaluation
    seed: int = EVAL_SEED  # first seed of the fixed evaluation seed set (seed, seed + 1, ...)
    # end the run at the first evaluation whose success rate reaches this (0 = run to total_steps)
    stop_at_success: float = 0.0

    def validate(self) -> None:
        check_range("eval.every_steps", self.every_steps, 1)
        check_range("eval.n_episodes", self.n_episodes, 1, 100_000)
        check_range("eval.seed", self.seed, 0, 2**31 - 1)
        check_range("eval.stop_at_success", self.stop_at_success, 0.0, 1.0)


# Where NeuroLoop deliberately differs from the reference implementation, one
# switch each; a profile sets them all. "reference" reproduces the reference
# code (its clear bugs stay fixed: the discarded reward bonus, |priority|,
# the reseeded training RNG); "neuroloop" is our defaults, the dataclass
# defaults, chosen from side-by-side runs (docs/results/parity, oracle binary
# Q-Augmentation, paper schedule, seed 1; steps to 0.5 success). Keys given
# explicitly next to ``profile`` win over it. Only the switches that differ are
# listed; where we agree with the reference (binary_mapping "index",
# continuous_mapping "reference", q_bonus_on_relabelled, updates_during_injection,
# keep_demonstrations) the default is the reference's, with the measurement
# beside the field.
_REFERENCE_SWITCHES: dict[str, object] = {
    # ours: after the clip reached 0.5 at 130k, inside it at 140k: no worse, and it lets the bonus
    # mark a good step even where the target is already at its bound 0
    "augmentation.q_bonus_in_clip": True,
    # ours: Schaul-style transition PER reached 0.4 at 120k, the reference's static episode
    # priorities at 110k: no measurable difference, and ours is the prioritised replay the design asks for
    "replay.priority_mode": "episode_static",
    "replay.alpha": 1.0,
}


def _defaults_of(keys) -> dict[str, object]:
    sections = {"augmentation": AugmentationConfig(), "replay": ReplayConfig(), "schedule": ScheduleConfig()}
    return {k: getattr(sections[k.split(".")[0]], k.split(".")[1]) for k in keys}


PROFILES: dict[str, dict[str, object]] = {
    "reference": _REFERENCE_SWITCHES,
    "neuroloop": _defaults_of(_REFERENCE_SWITCHES),
}


def _set_dotted(data: dict, key: str, value: object, only_if_absent: bool = False) -> None:
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        if p not in node or node[p] is None:
            node[p] = {}
        if not isinstance(node[p], dict):
            raise ConfigError(f"unknown configuration key {key!r}")
        node = node[p]
    if only_if_absent and parts[-1] in node:
        return
    node[parts[-1]] = value


def upgrade_config_dict(data: dict) -> dict:
    """``data`` (a LearnerConfig dict) in today's names, in place. Configurations written before
    ``feedback.mode`` (runs' config.yaml, checkpoints) carried online feedback's label control as
    ``augmentation.online_labels``, set only where online feedback ran."""
    aug = data.get("augmentation")
    if isinstance(aug, dict) and "online_labels" in aug:
        aug = data["augmentation"] = dict(aug)
        legacy = aug.pop("online_labels")
        if legacy:
            fb = data.get("feedback")
            fb = data["feedback"] = dict(fb) if isinstance(fb, dict) else {}
            if fb.setdefault("mode", legacy) != legacy:
                raise ConfigError(f"augmentation.online_labels {legacy!r} and feedback.mode {fb['mode']!r}: "
                                  "online_labels is feedback.mode's old name; give only feedback.mode")
    return data


@dataclass
class LearnerConfig(ConfigSection):
    # Which definitions the switches of PROFILES take unless given explicitly.
    profile: str = "neuroloop"
    env_id: str = ENV_ID
    max_episode_steps: int = MAX_EPISODE_STEPS
    total_steps: int = 4_300_000  # env steps, injected ones included
    seed: int = 0
    torch_threads: int = 0  # 0 = leave torch's default
    checkpoint_every_steps: int = 100_000
    save_replay: bool = True  # include the replay buffer in checkpoints (needed for exact resume)
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    augmentation: AugmentationConfig = field(default_factory=AugmentationConfig)
    demos: DemoConfig = field(default_factory=DemoConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)

    # Keys that may differ between a checkpoint and the config resuming it.
    RESUMABLE_KEYS = ("total_steps", "checkpoint_every_steps", "save_replay", "torch_threads",
                      "eval.stop_at_success", "feedback.wait_s")

    @classmethod
    def from_dict(cls, data, where: str = ""):
        """As ConfigSection.from_dict, with the profile's switches filled in
        wherever the data does not give them."""
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in dict(data or {}).items()}
        profile = data.get("profile", "neuroloop")
        if not isinstance(profile, str) or profile not in PROFILES:  # a list is unhashable (found by hypothesis)
            raise ConfigError(f"parameter 'profile' must be one of {list(PROFILES)}, got {profile!r}")
        for key, value in PROFILES[profile].items():
            _set_dotted(data, key, value, only_if_absent=True)
        upgrade_config_dict(data)
        return super().from_dict(data, where)

    @classmethod
    def for_profile(cls, profile: str, **overrides) -> "LearnerConfig":
        """Defaults with a profile's switches, plus dotted-key overrides."""
        data: dict = {"profile": profile}
        for k, v in overrides.items():
            _set_dotted(data, k, v)
        return cls.from_dict(data)

    def validate(self) -> None:
        check_choice("profile", self.profile, tuple(PROFILES))
        check_choice("env_id", self.env_id, SUPPORTED_ENVS)
        check_range("max_episode_steps", self.max_episode_steps, 1, 100_000)
        check_range("total_steps", self.total_steps, 0)
        check_range("seed", self.seed, 0, 2**31 - 1)
        check_range("torch_threads", self.torch_threads, 0, 1024)
        check_range("checkpoint_every_steps", self.checkpoint_every_steps, 1)
        if self.replay.capacity < self.max_episode_steps:
            raise ConfigError(
                f"parameter 'replay.capacity' must be >= max_episode_steps ({self.max_episode_steps}), got {self.replay.capacity}")
        if self.feedback.on and self.schedule.overlap:  # a cycle's episodes would train before their feedback came
            raise ConfigError(f"parameter 'schedule.overlap' is true with feedback.mode {self.feedback.mode}: online "
                              "feedback hands over episodes one at a time (set schedule.overlap=false)")

    def replace(self, **changes) -> "LearnerConfig":
        """A copy with top-level fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_overrides(self, overrides: dict[str, object]) -> "LearnerConfig":
        """A copy with dotted-key overrides, e.g. {"ddpg.batch_size": 128}.

        A new ``profile`` resets the profile's switches first; other
        overrides are applied after it."""
        data = self.to_dict()
        if "profile" in overrides:
            profile = overrides["profile"]
            if profile not in PROFILES:
                raise ConfigError(f"parameter 'profile' must be one of {list(PROFILES)}, got {profile!r}")
            for key, value in PROFILES[profile].items():
                _set_dotted(data, key, value)
        for key, value in overrides.items():
            if key == "augmentation.online_labels":
                raise ConfigError("unknown configuration key 'augmentation.online_labels': online feedback's label "
                                  f"control is feedback.mode ({', '.join(FEEDBACK_MODES)})")
            node = data
            parts = key.split(".")
            for p in parts[:-1]:
                if not isinstance(node.get(p), dict):
                    raise ConfigError(f"unknown configuration key {key!r}")
                node = node[p]
            if parts[-1] not in node:
                raise ConfigError(f"unknown configuration key {key!r}")
            node[parts[-1]] = value
        return LearnerConfig.from_dict(data)
