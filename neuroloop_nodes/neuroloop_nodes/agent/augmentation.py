"""Neural augmentation: pure functions from decoded signal to learning signals.

The paper's rule, per augmented quantity X (reward, priority, Q-target):

    n = (x + c * mu_X[y]) * beta_X

where y is the decoded optimality label, c the decoder's confidence, mu_X an
explicit array (index 0 = optimal) and beta_X a scale. We split it in two:
the *bonus* b = c * mu_X[y] is computed once per demonstration step when the
episode is injected (``neural_bonus``), and the *augmentation* n = (x + b) *
beta is applied where x is known (``augment_reward`` at sampling time,
``augment_priority`` at every priority update, ``augment_q_target`` in the
critic's target). A boolean mask marks the steps that carry a signal; the
functions leave unmasked entries untouched (beta included).

Label mapping (switchable, ``AugmentationConfig.binary_mapping`` /
``continuous_mapping``; the reference code's choice in brackets):
  ternary     y in {0, 1, 2} indexes mu directly;
  binary      "last": y = 0 (optimal) -> mu[0], y = 1 (not optimal) -> mu[-1]
              ["index": y = 1 -> mu[1], the paper's mu[y]];
  continuous  "interp": the regressor's error estimate e in [0, 1] places y
              on the mu axis, interpolating linearly from mu[0] (e = 0,
              agrees with the experts) to mu[-1] (e = 1); its confidence is
              derived from the estimate itself, c = |2e - 1| (how far it is
              from the undecided midpoint, the regressor's analogue of a
              classifier's margin) ["reference": b = (1 - 2e) * mu[0]].

The defects of the reference code (docs/design.md) have explicit definitions:
  * reward: the augmented reward is really used. HER recomputes the reward
    from (achieved goal, goal) for every sampled transition; the neural
    bonus is added only to transitions that kept their original desired
    goal, since the participant judged the action against that goal
    (see ``replay.HerReplayBuffer.sample``).
  * priority: the augmented priority is clipped below at a positive floor
    instead of taking |.|, so a penalty can lower a priority to the floor
    but never raise it (``augment_priority`` is monotone in the bonus).
  * Q: by default the bonus is added to the TD target only for transitions
    whose goal was not relabelled, after the target clip; the reference
    adds it to every sample, inside the clip (``q_bonus_on_relabelled``,
    ``q_bonus_in_clip``).
  * evaluation uses its own env and seed set, never the training RNG
    (``evaluation.evaluate``).

Controls (``AugmentationConfig.labels``): ``oracle`` uses the ground-truth
labels with confidence 1; ``shuffled`` permutes the decoded (label,
confidence) pairs across all injected steps; ``inverted`` maps y -> K-1-y
(e -> 1-e); ``constant`` replaces every step's bonus by the mean decoded
bonus, per quantity (same mean, no information).

The same controls on online feedback (the simulated participant's windows,
``agent/online_controls.OnlineControls``), where episodes arrive one at a time:
  oracle    the true label of the window matched to each step (the
            simulated participant's own label, which the matcher puts in
            ``episode.labels``), confidence 1; the steps that carry a signal
            are the same as with decoded feedback (none before the first
            window);
  shuffled  each signal-carrying step gets a (label, confidence, error)
            triple drawn uniformly from every decoded step seen so far
            (injected demonstrations and earlier online episodes, this
            episode's added first): shuffling within one episode would keep
            its episode-level label, i.e. its information;
  constant  each signal-carrying step gets the running mean bonus over every
            decoded step seen so far (demonstrations and online episodes,
            this one included), per quantity; the mean of one episode alone
            would again be that episode's label;
  inverted  per step, as for demonstrations.
Online only (``feedback.mode``), the controls whose mean matches decoded feedback's:
  shuffled_online   as shuffled, drawn from the online steps' decoded labels only (the
                    demonstrations decode better than the robot's actions: drawing from them too
                    shifts the mean);
  constant_matched  each signal-carrying step gets the decoded arm's own running mean of its
                    centred bonus over online steps (this episode included): the same mean bonus
                    as decoded feedback, no step or episode told from another;
  episode_mean      each signal-carrying step gets its episode's mean decoded (centred) bonus.

Centring online feedback (``online_centre``; ``online_centring``): ``all_steps`` subtracts the
running mean of every decoded step seen, demonstrations included (the committed rule; the robot's
actions decode worse than the demonstrations, so decoded online feedback keeps a negative mean that
shuffled and constant lack); ``online`` subtracts the running mean of the online steps' own labels
(decoded, or the arm's own draws for shuffled, shuffled_online, inverted and oracle), which leaves
every arm a mean of about 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neuroloop_nodes.agent.config import LABEL_SOURCES, ONLINE_ONLY_LABELS
from neuroloop_nodes.types import Episode, Feedback, Granularity

__all__ = [
    "QUANTITIES",
    "mu_index",
    "regressor_confidence",
    "classifier_bonus",
    "regressor_bonus",
    "neural_bonus",
    "augment_reward",
    "augment_priority",
    "augment_q_target",
    "oracle_feedback",
    "invert_feedback",
    "shuffle_feedback",
    "constant_bonus",
    "centre_bonus",
    "step_bonuses",
    "PreparedDemo",
    "BatchPool",
    "prepare_demonstrations",
]

QUANTITIES = ("reward", "priority", "q")  # column order of the stored bonus arrays


# --- bonus: c * mu[y] ---------------------------------------------------------
BINARY_MAPPINGS = ("last", "index")
CONTINUOUS_MAPPINGS = ("interp", "reference")


def mu_index(labels: np.ndarray, granularity: Granularity | str, n_mu: int, binary_mapping: str) -> np.ndarray:
    """Map class labels to indices of a mu array of length n_mu; -1 stays -1. ``binary_mapping``:
    ``AugmentationConfig.binary_mapping`` (no default here, so none can differ from the config's)."""
    g = Granularity(granularity)
    labels = np.asarray(labels, dtype=np.int64)
    if g is Granularity.BINARY:
        if binary_mapping not in BINARY_MAPPINGS:
            raise ValueError(f"binary_mapping must be one of {list(BINARY_MAPPINGS)}, got {binary_mapping!r}")
        bad = (labels < -1) | (labels > 1)
        idx = np.where(labels == 1, n_mu - 1, labels) if binary_mapping == "last" else labels
    elif g is Granularity.TERNARY:
        bad = (labels < -1) | (labels > 2)
        idx = labels
        if n_mu < 3:
            raise ValueError(f"ternary labels need a mu array of at least 3 entries, got {n_mu}")
    else:
        raise ValueError("mu_index is for class labels; use regressor_bonus for the continuous granularity")
    if np.any(bad):
        raise ValueError(f"{g.value} labels must be in [-1, {g.n_classes - 1}], got values {np.unique(labels[bad]).tolist()}")
    return idx


def regressor_confidence(error_estimate: np.ndarray) -> np.ndarray:
    """c = |2e - 1| for an error estimate e in [0, 1] (1 = sure, 0 = undecided)."""
    e = np.clip(np.asarray(error_estimate, dtype=np.float64), 0.0, 1.0)
    return np.abs(2.0 * e - 1.0)


def classifier_bonus(predicted_class: np.ndarray, confidence: np.ndarray, mu, granularity,
                     binary_mapping: str) -> tuple[np.ndarray, np.ndarray]:
    """(bonus, mask): bonus = confidence * mu[y]; mask = y != -1."""
    mu = np.asarray(mu, dtype=np.float64)
    idx = mu_index(predicted_class, granularity, len(mu), binary_mapping)
    mask = idx >= 0
    conf = np.clip(np.asarray(confidence, dtype=np.float64), 0.0, 1.0)
    bonus = np.where(mask, conf * mu[np.maximum(idx, 0)], 0.0)
    return bonus.astype(np.float32), mask


def regressor_bonus(error_estimate: np.ndarray, mu, mapping: str) -> tuple[np.ndarray, np.ndarray]:
    """(bonus, mask) for a continuous error estimate; NaN marks no signal.

    "interp": |2e - 1| * interp(e, mu); "reference": (1 - 2e) * mu[0].
    """
    if mapping not in CONTINUOUS_MAPPINGS:
        raise ValueError(f"continuous_mapping must be one of {list(CONTINUOUS_MAPPINGS)}, got {mapping!r}")
    mu = np.asarray(mu, dtype=np.float64)
    e = np.asarray(error_estimate, dtype=np.float64)
    mask = np.isfinite(e)
    e0 = np.clip(np.where(mask, e, 0.0), 0.0, 1.0)
    if mapping == "reference":
        bonus = np.where(mask, (1.0 - 2.0 * e0) * mu[0], 0.0)
    else:
        value = np.interp(e0, np.linspace(0.0, 1.0, len(mu)), mu)
        bonus = np.where(mask, regressor_confidence(e0) * value, 0.0)
    return bonus.astype(np.float32), mask


def neural_bonus(feedback: Feedback, mu, binary_mapping: str, continuous_mapping: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-step (bonus, mask) of one episode's feedback for one mu array."""
    g = Granularity(feedback.granularity)
    if g is Granularity.CONTINUOUS:
        if feedback.error_estimate is None:
            raise ValueError("continuous feedback needs error_estimate")
        return regressor_bonus(feedback.error_estimate, mu, continuous_mapping)
    return classifier_bonus(feedback.predicted_class, feedback.confidence, mu, g, binary_mapping)


# --- augmentation: (x + b) * beta ------------------------------------------------
def augment_reward(reward: np.ndarray, bonus: np.ndarray, mask: np.ndarray, beta: float = 1.0) -> np.ndarray:
    """r' = (r + b) * beta where mask, else r."""
    reward = np.asarray(reward, dtype=np.float32)
    return np.where(mask, (reward + bonus) * np.float32(beta), reward).astype(np.float32)


def augment_priority(priority: np.ndarray, bonus: np.ndarray, mask: np.ndarray, beta: float = 1.0,
                     floor: float = 1e-3) -> np.ndarray:
    """p' = max((p + b) * beta, floor) where mask, else max(p, floor).

    Never |.|: a penalty (b < 0) can only lower the priority, down to the
    positive floor, so every transition stays sampleable.
    """
    priority = np.asarray(priority, dtype=np.float64)
    out = np.where(mask, (priority + bonus) * beta, priority)
    return np.maximum(out, floor)


def augment_q_target(target, bonus, mask, beta: float = 1.0):
    """y' = (y + b) * beta where mask, else y. Works on numpy arrays and torch tensors.

    Callers choose the mask (has_signal, and ~relabelled unless
    ``q_bonus_on_relabelled``) and whether this runs before or after the
    target clip.
    """
    try:
        # torch (about a second to import) only where a network runs
        import torch

        if isinstance(target, torch.Tensor):
            return torch.where(mask, (target + bonus) * beta, target)
    except ImportError:  # pragma: no cover
        pass
    return np.where(mask, (np.asarray(target) + bonus) * beta, target)


# --- label controls ------------------------------------------------------------
def oracle_feedback(episode: Episode, granularity: Granularity | str) -> Feedback:
    """Ground-truth labels of a demonstration as Feedback with confidence 1."""
    g = Granularity(granularity)
    if g.value not in episode.labels:
        raise ValueError(f"episode {episode.episode_id}: oracle labels need episode.labels['{g.value}'], "
                         f"available: {sorted(episode.labels)}")
    lab = np.asarray(episode.labels[g.value])
    T = episode.n_steps
    if lab.shape != (T,):
        raise ValueError(f"episode {episode.episode_id}: labels['{g.value}'] must have shape ({T},), got {lab.shape}")
    if g is Granularity.CONTINUOUS:
        return Feedback(g, np.full(T, -1, np.int64), np.ones(T, np.float32), lab.astype(np.float32))
    return Feedback(g, lab.astype(np.int64), np.ones(T, np.float32), None)


def invert_feedback(feedback: Feedback) -> Feedback:
    """y -> K-1-y (binary 0<->1, ternary 0<->2), e -> 1-e; confidence kept."""
    g = Granularity(feedback.granularity)
    if g is Granularity.CONTINUOUS:
        e = None if feedback.error_estimate is None else (1.0 - np.asarray(feedback.error_estimate)).astype(np.float32)
        return Feedback(g, feedback.predicted_class.copy(), feedback.confidence.copy(), e)
    y = np.asarray(feedback.predicted_class)
    inv = np.where(y >= 0, g.n_classes - 1 - y, y)
    return Feedback(g, inv.astype(np.int64), feedback.confidence.copy(), feedback.error_estimate)


def shuffle_feedback(feedbacks: list[Feedback], rng: np.random.Generator) -> list[Feedback]:
    """Permute the (label, confidence, error) triples of all signal-carrying
    steps across all episodes; steps without signal stay without."""
    if not feedbacks:
        return []
    g = Granularity(feedbacks[0].granularity)
    cont = g is Granularity.CONTINUOUS
    sig = [np.isfinite(f.error_estimate) if cont else (np.asarray(f.predicted_class) >= 0) for f in feedbacks]
    cls = np.concatenate([np.asarray(f.predicted_class)[m] for f, m in zip(feedbacks, sig)])
    conf = np.concatenate([np.asarray(f.confidence)[m] for f, m in zip(feedbacks, sig)])
    err = np.concatenate([np.asarray(f.error_estimate)[m] for f, m in zip(feedbacks, sig)]) if cont else None
    perm = rng.permutation(len(cls))
    cls, conf = cls[perm], conf[perm]
    err = err[perm] if cont else None
    out, k = [], 0
    for f, m in zip(feedbacks, sig):
        n = int(m.sum())
        pc = np.asarray(f.predicted_class).copy()
        cf = np.asarray(f.confidence).copy()
        ee = None if f.error_estimate is None else np.asarray(f.error_estimate).copy()
        pc[m], cf[m] = cls[k:k + n], conf[k:k + n]
        if cont:
            ee[m] = err[k:k + n]
        out.append(Feedback(g, pc, cf, ee))
        k += n
    return out


def constant_bonus(bonuses: list[np.ndarray], masks: list[np.ndarray]) -> list[np.ndarray]:
    """Replace each masked entry by the mean of all masked entries, per column.

    bonuses and masks are (T, K) arrays (one column per quantity).
    """
    b = np.concatenate(bonuses, axis=0).astype(np.float64)
    m = np.concatenate(masks, axis=0)
    n = m.sum(axis=0)
    mean = np.where(n > 0, (b * m).sum(axis=0) / np.maximum(n, 1), 0.0)
    return [np.where(mk, mean, 0.0).astype(np.float32) for mk in masks]


# --- putting it together ---------------------------------------------------------
@dataclass
class PreparedDemo:
    """A demonstration ready for the buffer: bonus and mask (T, 3), columns QUANTITIES.

    mask[t, j] is True where step t carries a neural signal *and* the
    condition augments quantity j.
    """

    episode: Episode
    bonus: np.ndarray
    mask: np.ndarray
    feedback: Feedback | None = None  # the labels injected, after the label control (None: no signal)
    centred_by: np.ndarray | None = None  # (3,) the mean subtracted by ``centre`` (bonus + centred_by = raw)


class BatchPool:
    """What the label controls draw on for a batch of demonstrations: the batch itself.
    ``shuffled`` permutes its steps, ``constant`` and ``centre`` use its own mean.
    (The online pool, ``online_controls.OnlineControls``, draws on every decoded step seen.)"""

    observes = False  # the batch needs no record of its decoded labels before the control

    def observe(self, feedbacks: list[Feedback | None], prepared: list[PreparedDemo], online: bool = False) -> None:
        pass

    def shuffled(self, feedbacks: list[Feedback], rng: np.random.Generator) -> list[Feedback]:
        return shuffle_feedback(feedbacks, rng)

    def constant(self, bonuses: list[np.ndarray], masks: list[np.ndarray]) -> list[np.ndarray]:
        return constant_bonus(bonuses, masks)

    def centre(self, bonuses: list[np.ndarray], masks: list[np.ndarray], cfg):
        return centre_bonus(bonuses, masks)


def prepare_demonstrations(demos: list[tuple[Episode, Feedback | None]], cfg, rng: np.random.Generator,
                           pool=None) -> list[PreparedDemo]:
    """Apply the label control and compute per-step bonuses for every quantity
    the condition augments (other columns stay 0, masks stay where a signal is).

    The one implementation of the label controls, for demonstrations and online
    feedback alike: ``pool`` is what shuffled, constant and centred labels draw on,
    the batch itself (``BatchPool``, the default) or every decoded step seen so far
    (``online_controls.OnlineControls``, which first records this batch's decoded
    labels). ``cfg`` is an :class:`~neuroloop_nodes.agent.config.AugmentationConfig`.
    """
    pool = BatchPool() if pool is None else pool
    if not demos:  # nothing demonstrated (demos.source: none): no labels to pool, centre or hold constant
        return []
    if cfg.labels in ONLINE_ONLY_LABELS and not pool.observes:
        raise ValueError(f"labels {cfg.labels!r} are a control of online feedback (feedback.mode); "
                         f"demonstrations take one of {list(LABEL_SOURCES)}")
    episodes = [ep for ep, _ in demos]
    feedbacks = [fb for _, fb in demos]
    any_signal = cfg.uses_reward or cfg.uses_priority or cfg.uses_q_column
    decoded = None  # the decoded labels' (bonuses, masks), where the pool records them first
    if pool.observes:  # the decoded labels, before any control, join the pool (this batch included)
        _check_steps(episodes, feedbacks)
        decoded = step_bonuses(feedbacks, cfg) if any_signal else _no_signal(episodes)
        pool.observe(feedbacks, [PreparedDemo(ep, b, m, fb) for ep, b, m, fb in zip(episodes, *decoded, feedbacks)],
                     online=True)
    if not any_signal:
        if pool.observes and cfg.labels == "shuffled":
            pool.shuffled(feedbacks, rng)  # draws nothing used, as online shuffling always did: runs stay identical
        return [PreparedDemo(ep, b, m) for ep, b, m in zip(episodes, *_no_signal(episodes))]
    for i, (ep, fb) in enumerate(zip(episodes, feedbacks)):
        if fb is None and cfg.labels != "oracle":
            raise ValueError(f"demonstration {i}: condition {cfg.condition!r} needs Feedback, got None")
    if cfg.labels == "oracle":
        gran = next((fb.granularity for fb in feedbacks if fb is not None), None)
        if gran is None:
            raise ValueError("oracle labels need the granularity of at least one Feedback")
        feedbacks = [oracle_feedback(ep, gran) for ep in episodes]
    elif cfg.labels == "inverted":
        feedbacks = [invert_feedback(fb) for fb in feedbacks]
    elif cfg.labels == "shuffled":
        feedbacks = pool.shuffled(feedbacks, rng)
    elif cfg.labels == "shuffled_online":
        feedbacks = pool.shuffled(feedbacks, rng, online_only=True)
    if decoded is not None and cfg.labels in ("decoded", "constant", "constant_matched", "episode_mean"):
        bonuses, masks = decoded  # the labels are the decoded ones
    else:
        _check_steps(episodes, feedbacks)
        bonuses, masks = step_bonuses(feedbacks, cfg)
    if cfg.labels == "constant":
        bonuses = pool.constant(bonuses, masks)
    offset = None
    if cfg.labels == "constant_matched":  # the decoded arm's running mean under this centring: centred already
        bonuses, offset = pool.constant_matched(bonuses, masks, cfg)
    elif cfg.centre:
        bonuses, offset = pool.centre(bonuses, masks, cfg)
    if cfg.labels == "episode_mean":
        bonuses = [episode_mean_bonus(b, m) for b, m in zip(bonuses, masks)]
    return [PreparedDemo(ep, b, m, fb, offset) for ep, b, m, fb in zip(episodes, bonuses, masks, feedbacks)]


def episode_mean_bonus(bonus: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Every signal-carrying step of an episode gets the episode's mean bonus, per column: what the
    episode-level verdict alone carries, none of the step-to-step differences."""
    n = mask.sum(axis=0)
    mean = np.where(n > 0, (bonus.astype(np.float64) * mask).sum(axis=0) / np.maximum(n, 1), 0.0)
    return np.where(mask, mean, 0.0).astype(np.float32)


def _no_signal(episodes: list[Episode]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return ([np.zeros((ep.n_steps, 3), np.float32) for ep in episodes],
            [np.zeros((ep.n_steps, 3), bool) for ep in episodes])


def _check_steps(episodes: list[Episode], feedbacks: list[Feedback]) -> None:
    for i, (ep, fb) in enumerate(zip(episodes, feedbacks)):
        T = ep.n_steps
        n = np.shape(fb.predicted_class)[0]
        if n != T or np.shape(fb.confidence) != (T,):
            raise ValueError(f"demonstration {i}: feedback has {n} steps (confidence {np.shape(fb.confidence)}) "
                             f"but the episode has {T}")


def step_bonuses(feedbacks: list[Feedback], cfg) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per-episode (T, 3) bonus and mask arrays (columns QUANTITIES) of the quantities
    the condition uses. Conditions ``bc`` and ``advantage_bc`` put their cloning weight
    (c * mu_bc[y], the Q bonus c * mu_q[y]) in the "q" column, the actor-critic step's (it changes no Q-target: uses_q is False), so
    the compiled replay sampler hands it to the update unchanged."""
    use = {"reward": cfg.uses_reward, "priority": cfg.uses_priority, "q": cfg.uses_q_column}
    mus = {"reward": cfg.mu_reward, "priority": cfg.mu_priority, "q": cfg.bc_weights}
    gate = float(cfg.confidence_gate)
    bonuses, masks = [], []
    for fb in feedbacks:
        cols, mcols = [], []
        keep = np.asarray(fb.confidence, np.float64) >= gate if gate > 0 else True
        for q in QUANTITIES:
            b, m = neural_bonus(fb, mus[q], cfg.binary_mapping, cfg.continuous_mapping)
            m = m & keep & use[q]
            cols.append(np.where(m, b, 0.0).astype(np.float32))
            mcols.append(m)
        bonuses.append(np.stack(cols, axis=1).astype(np.float32))
        masks.append(np.stack(mcols, axis=1))
    return bonuses, masks


def centre_bonus(bonuses: list[np.ndarray], masks: list[np.ndarray],
                 mean: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """(centred bonuses, the mean subtracted): b' = b - mean(b) on every masked entry,
    per column, the mean over all masked entries unless given. A signal without
    information (shuffled, constant) then adds nothing on average, a constant one
    exactly nothing."""
    if mean is None:
        b = np.concatenate(bonuses, axis=0).astype(np.float64)
        m = np.concatenate(masks, axis=0)
        n = m.sum(axis=0)
        mean = np.where(n > 0, (b * m).sum(axis=0) / np.maximum(n, 1), 0.0)
    mean = np.asarray(mean, np.float64)
    return [np.where(mk, bk.astype(np.float64) - mean, 0.0).astype(np.float32) for bk, mk in zip(bonuses, masks)], mean
