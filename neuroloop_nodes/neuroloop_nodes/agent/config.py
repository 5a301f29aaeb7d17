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
  augmentation  which quantity the neural signal modulates, mu arrays, beta
  demos         where the demonstrations come from, when they are injected
  eval          evaluation cadence and its fixed seed set
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from neuroloop_nodes.agent.schedule import ScheduleConfig
from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_enum, check_range
from neuroloop_nodes.sim.fetch import SUPPORTED_ENVS
from neuroloop_nodes.types import Granularity, InteractionTask
from neuroloop_nodes.defaults import (DECODER, ENV_ID, EVAL_EPISODES, EVAL_SEED, EXPLORATION_NOISE_EPS,
                                      EXPLORATION_RANDOM_EPS, FITTING, GRANULARITY, INTERACTION_TASK, LABELS,
                                      MAX_EPISODE_STEPS, NORMALISER)

__all__ = [
    "ConfigError",
    "DDPGConfig",
    "ReplayConfig",
    "AugmentationConfig",
    "DemoConfig",
    "EvalConfig",
    "LearnerConfig",
    "AUGMENTATION_CONDITIONS",
    "LABEL_SOURCES",
    "ONLINE_LABEL_SOURCES",
    "ONLINE_CENTRINGS",
    "PROFILES",
]

# Augmentation conditions. "none" = pure online (no demonstrations injected);
# "baseline" = demonstrations injected without neural signal; "bc" = the neural
# signal weights a (Q-filtered) behaviour-cloning term on the demonstrations;
# "advantage_bc" = the (centred) Q bonus becomes an advantage weight on cloning the
# steps it favours, the robot's own online actions included, instead of a Q-target
# change; "label_model" = a model of the labels, fitted to the Q-bonus column, pulls the actor's
# actions towards those it predicts the participant judges best (issue 36 item 6; AugmentationConfig).
AUGMENTATION_CONDITIONS = ("none", "baseline", "prioritization", "reward", "q_augmentation", "all", "bc",
                           "advantage_bc", "label_model")
# Where the labels come from (controls): the decoder's output, the ground truth,
# the decoded labels shuffled across steps, inverted, or a constant bonus with
# the same mean as the decoded one.
LABEL_SOURCES = ("decoded", "oracle", "shuffled", "inverted", "constant")
# Online feedback only (agent/online_controls.py): the decoded bonuses permuted among online steps,
# every online step the decoded arm's own running mean bonus (same mean, no information), each step
# its episode's mean decoded bonus (the episode-level verdict alone).
ONLINE_ONLY_LABELS = ("shuffled_online", "constant_matched", "episode_mean")
ONLINE_LABEL_SOURCES = LABEL_SOURCES + ONLINE_ONLY_LABELS
# The running mean that centres the online bonus: every decoded step seen, the injected demonstrations
# included (the committed rule, which leaves online feedback a negative mean), or the online steps' own
# labels only (no mean left: decoded, shuffled and constant online feedback all average 0).
ONLINE_CENTRINGS = ("all_steps", "online")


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
class AugmentationConfig(ConfigSection):
    """n = (x + c * mu_X[y]) * beta_X (docs/design.md), per quantity X.

    Index 0 of each mu array is the optimal class. Ternary labels index the
    arrays directly. Binary labels (``binary_mapping``): "last" maps y = 1 (not
    optimal) to the last index, "index" to mu[1] as the paper's mu[y] and the
    reference code do. Continuous error estimates e in [0, 1]
    (``continuous_mapping``): "interp" interpolates the array linearly from
    index 0 (e = 0) to the last index (e = 1), weighted by c = |2e - 1|;
    "reference" is the reference code's (1 - 2e) * mu[0], no confidence.

    Behaviour cloning (condition ``bc``, not in the paper): the actor loss
    gains ``beta_bc * mean_batch(w * f * |pi(s) - a|^2 / max_action^2)`` on
    demonstration samples, with per-step weight ``w = c * mu_bc[y]`` from the
    neural signal and, with ``bc_q_filter``, ``f = 1[Q(s, a) > Q(s, pi(s))]``
    (Nair et al. 2018: clone a demonstrated action only where the critic
    rates it above the policy's own). The labels decide which demonstrated
    actions are imitated; the Q-target, rewards and priorities are untouched.
    ``bc_decay_steps`` scales the term by ``max(0, 1 - online_steps / bc_decay_steps)``
    (0: never decays): cloning gives an early lead and then holds the policy
    near the demonstrations (docs/results/signal), so it is let go.

    Advantage-weighted cloning (condition ``advantage_bc``, not in the paper): the
    same cloning term, with the step's Q bonus (``mu_q``, centred as the Q bonus
    is, so it reads "better or worse than this robot's usual step") as its weight
    where it is positive, and no Q-target change. With online feedback the robot
    imitates its own online actions the participant judged better than usual; the
    mean-matched control is ``shuffled_online`` (the same weights, on random steps).
    A Q-target bonus whose mean is matched adds noise; a weight on which actions
    to imitate is where step-to-step information can act alone.

    A model of the labels (condition ``label_model``, not in the paper): L(s, g, a) fitted to the
    centred Q bonus pulls the actor by ``-beta_label_model * L(s, g, pi)`` (``DDPG.label_model_step``);
    constant and shuffled labels fit a flat model, so the mean cannot matter by construction.

    ``centre``: subtract from every signal-carrying step the mean bonus of all
    injected steps (per quantity, after the label control), so that labels
    without information (shuffled, constant) add nothing on average; the
    constant control then adds exactly 0. ``confidence_gate``: steps whose
    decoded confidence is below it carry no signal.

    Q bonus reach: ``q_bonus_on_relabelled`` adds it to every sample of a
    signal-carrying step, hindsight goals included (the reference);
    otherwise only where the goal was kept. ``q_bonus_in_clip`` adds it
    before the target clip to [-1/(1-gamma), 0] (the reference); otherwise
    after it.
    """

    condition: str = "baseline"
    labels: str = LABELS
    mu_reward: tuple[float, ...] = (0.0, -0.5, -1.0)
    mu_priority: tuple[float, ...] = (1.0, -0.1, -1.0)
    mu_q: tuple[float, ...] = (1.0, -0.1, -1.0)
    beta_reward: float = 1.0
    beta_priority: float = 1.0
    beta_q: float = 1.0
    # binary y = 1 -> mu[-1] ("last") or mu[1] ("index", the paper's mu[y]); with "last" (mu[-1] = -1 on
    # every failed-episode step) the effect came 80k steps later
    binary_mapping: str = "index"
    # "interp": abs(2e-1) * interp(e, mu); "reference": (1 - 2e) * mu[0] (not measured; the reference's,
    # since a weaker good/bad contrast measured slower with binary labels)
    continuous_mapping: str = "reference"
    # Q bonus also on hindsight-relabelled samples of a signal-carrying step; decisive at the paper's
    # schedule: on kept goals only (20 % of samples) never reached 0.1 by 200k, on all 0.5 at 140k
    q_bonus_on_relabelled: bool = True
    q_bonus_in_clip: bool = False  # add the Q bonus before the target clip to [-1/(1-gamma), 0] (else after)
    mu_bc: tuple[float, ...] = (1.0, 0.0, 0.0)  # condition bc: weight of cloning a step of class y (0 = optimal)
    beta_bc: float = 1.0  # condition bc: scale of the behaviour-cloning term in the actor loss
    bc_q_filter: bool = True  # condition bc: clone only where Q(s, a_demo) > Q(s, pi(s))
    bc_decay_steps: int = 0  # condition bc: the cloning term falls linearly to 0 over this many online env steps (0 = never)
    centre: bool = False  # subtract the injected steps' mean bonus (labels without information add nothing)
    confidence_gate: float = 0.0  # steps decoded with confidence below this carry no signal
    online_labels: str = ""  # the label control on online feedback ("" = augmentation.labels)
    online_centre: bool = False  # centre the online feedback's bonus (also when 'centre' is off)
    online_centring: str = "all_steps"  # ONLINE_CENTRINGS: the running mean the online bonus is centred by
    # the online rule's window: its means (centring, constant_matched) and shuffled_online's draws cover the
    # last this many online episodes; a cumulative mean lags the robot's improvement and leaves a mean
    online_window_episodes: int = 100
    beta_label_model: float = 1.0  # condition label_model: weight of -L(s, g, pi) in the actor loss
    label_model_hidden: tuple[int, ...] = (256, 256)  # condition label_model: the label model's hidden layers
    # condition label_model: fit the model on the demonstrations' labels too (else on online verdicts only:
    # demonstrations are the expert's actions, not the robot's, and a verdict on them says nothing of its own)
    label_model_demos: bool = False
    # condition label_model: what it is fitted on each gradient step: "update_batch", the kept-goal rows of
    # the update's batch (about 20 % of it; fit R^2 about 0.2 with perfect labels at 0.1 gradient steps per
    # env step: 5ab9601's rule), or "own_batch", a batch of its own drawn without hindsight relabelling
    # (every sample at its own goal, about 5x the signal rows; one more sample per gradient step)
    label_model_fit: str = "update_batch"
    label_model_decay_steps: int = 0  # condition label_model: the pull falls linearly to 0 over this many online env steps (0 = never)

    def validate(self) -> None:
        check_choice("augmentation.condition", self.condition, AUGMENTATION_CONDITIONS)
        check_choice("augmentation.binary_mapping", self.binary_mapping, ("last", "index"))
        check_choice("augmentation.continuous_mapping", self.continuous_mapping, ("interp", "reference"))
        if not (self.labels in ONLINE_ONLY_LABELS and self.online_labels == self.labels):  # the learner's online copy
            check_choice("augmentation.labels", self.labels, LABEL_SOURCES)
        if self.online_labels:
            check_choice("augmentation.online_labels", self.online_labels, ONLINE_LABEL_SOURCES)
        check_choice("augmentation.online_centring", self.online_centring, ONLINE_CENTRINGS)
        check_choice("augmentation.label_model_fit", self.label_model_fit, ("own_batch", "update_batch"))
        check_range("augmentation.online_window_episodes", self.online_window_episodes, 1, 1_000_000)
        for name in ("mu_reward", "mu_priority", "mu_q", "mu_bc"):
            mu = getattr(self, name)
            if len(mu) < 2:
                raise ConfigError(f"parameter 'augmentation.{name}' must have at least 2 entries (index 0 = optimal), got {list(mu)}")
            for v in mu:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ConfigError(f"parameter 'augmentation.{name}' must hold numbers, got {list(mu)}")
                check_range(f"augmentation.{name}", float(v), -100.0, 100.0)
        if not self.label_model_hidden or any(type(h) is not int or not 1 <= h <= 65536 for h in self.label_model_hidden):
            raise ConfigError(f"parameter 'augmentation.label_model_hidden' must be a non-empty list of layer sizes in [1, 65536], got {list(self.label_model_hidden)}")
        for name in ("beta_reward", "beta_priority", "beta_q", "beta_bc", "beta_label_model"):
            check_range(f"augmentation.{name}", getattr(self, name), 0.0, 100.0, lo_open=True)
        if any(float(v) < 0 for v in self.mu_bc):
            raise ConfigError(f"parameter 'augmentation.mu_bc' must hold weights >= 0 (a cloning weight), got {list(self.mu_bc)}")
        check_range("augmentation.confidence_gate", self.confidence_gate, 0.0, 1.0)
        for name in ("bc_decay_steps", "label_model_decay_steps"):
            n = getattr(self, name)
            if type(n) is not int or n < 0:
                raise ConfigError(f"parameter 'augmentation.{name}' must be an integer >= 0 (online env steps; 0 = no decay), got {n!r}")
        if self.centre and self.condition == "bc":  # advantage_bc's weight is centred on purpose
            raise ConfigError("parameter 'augmentation.centre' is true but 'augmentation.condition' is bc: a centred "
                              "cloning weight would be negative (cloning away from an action); centre the Q, reward "
                              "or priority bonus instead")

    # Which quantities the condition modulates.
    @property
    def uses_reward(self) -> bool:
        return self.condition in ("reward", "all")

    @property
    def uses_priority(self) -> bool:
        return self.condition in ("prioritization", "all")

    @property
    def uses_q(self) -> bool:
        return self.condition in ("q_augmentation", "all")

    @property
    def uses_bc(self) -> bool:
        """The actor loss gains the cloning term (its weights in the q column)."""
        return self.condition in ("bc", "advantage_bc")

    @property
    def uses_label_model(self) -> bool:
        """The actor loss gains the label model's pull (its targets in the q column)."""
        return self.condition == "label_model"

    @property
    def uses_q_column(self) -> bool:
        """The q column carries a signal: a Q bonus, a cloning weight or the label model's target."""
        return self.uses_q or self.uses_bc or self.uses_label_model

    @property
    def bc_weights(self) -> tuple[float, ...]:
        """The class weights of the q column: mu_bc for bc, mu_q otherwise (advantage_bc's is the Q bonus)."""
        return self.mu_bc if self.condition == "bc" else self.mu_q

    @property
    def injects(self) -> bool:
        return self.condition != "none"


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

    every_steps: int = 10_000
    n_episodes: int = EVAL_EPISODES
    seed: int = EVAL_SEED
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
    eval: EvalConfig = field(default_factory=EvalConfig)

    # Keys that may differ between a checkpoint and the config resuming it.
    RESUMABLE_KEYS = ("total_steps", "checkpoint_every_steps", "save_replay", "torch_threads",
                      "eval.stop_at_success")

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
