"""The neural signal's configuration: how the labels augment learning (``augmentation``) and how the
participant's verdicts on the robot's own episodes reach it (``feedback``), with the vocabularies
their fields take. Sections of LearnerConfig (agent/config.py), which re-exports them."""

from __future__ import annotations

import copy
from dataclasses import dataclass

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_range
from neuroloop_nodes.defaults import CREDIT_RULE, FEEDBACK_WAIT_S, LABELS, RESPONSE_SPREAD_STEPS

__all__ = ["AugmentationConfig", "FeedbackConfig", "AUGMENTATION_CONDITIONS", "LABEL_SOURCES", "ONLINE_ONLY_LABELS",
           "ONLINE_LABEL_SOURCES", "ONLINE_CENTRINGS", "FEEDBACK_MODES", "ONLINE_CREDIT"]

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
# Online feedback (FeedbackConfig.mode): off, or the label control its online steps get (decoded, the
# controls of LABEL_SOURCES the closed loop runs, and the mean-matched ONLINE_ONLY_LABELS).
FEEDBACK_MODES = ("off", "decoded", "shuffled", "constant", "oracle", *ONLINE_ONLY_LABELS)
# How a window's verdict credits the steps of an online episode (loop/matcher.py window_of_step).
ONLINE_CREDIT = ("forward_fill", "response")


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
        check_choice("augmentation.labels", self.labels, LABEL_SOURCES)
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
class FeedbackConfig(ConfigSection):
    """Online feedback: the participant's verdicts on the robot's own episodes. One setting, read by every
    way in: the graph (the replay's simulated participant watches when it is not off; the learner holds
    each online episode for its windows), ``./nl learn train --feedback MODE`` and a sweep's
    ``online_feedback`` factor."""

    # off: online episodes reach the learner at once, no verdict; else the label control their steps get:
    # decoded, shuffled, constant, oracle, or the mean-matched shuffled_online, constant_matched, episode_mean
    mode: str = FEEDBACK_MODES[0]
    # how a window's verdict credits steps (loop/matcher.py): response (the steps within spread_steps of
    # the one it reacts to) or forward_fill (every step until the next window)
    credit: str = CREDIT_RULE
    spread_steps: int = RESPONSE_SPREAD_STEPS  # credit response: steps on either side of that step that share its verdict
    # the graph: an online episode waits this long (wall time) for its windows; in one process the
    # windows come when the participant has watched the next episode
    wait_s: float = FEEDBACK_WAIT_S

    def validate(self) -> None:
        check_choice("feedback.mode", self.mode, FEEDBACK_MODES)
        check_choice("feedback.credit", self.credit, ONLINE_CREDIT)
        check_range("feedback.spread_steps", self.spread_steps, 0, 1000)
        check_range("feedback.wait_s", self.wait_s, 0.0, 3600.0)

    @property
    def on(self) -> bool:
        return self.mode != FEEDBACK_MODES[0]

    def online_augmentation(self, a: AugmentationConfig) -> AugmentationConfig:
        """The augmentation ``a`` the online steps' feedback gets: this mode's label control (which may be
        an online-only control, so the copy is not checked as the demonstrations' section is), centred
        when ``a.online_centre``."""
        labels = self.mode if self.on else ""
        if not (labels or a.online_centre):
            return a
        online = copy.copy(a)
        online.labels, online.centre = labels or a.labels, a.centre or a.online_centre
        return online
