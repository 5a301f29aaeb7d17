"""Preallocated episode replay with HER relabelling and transition-level PER.

Layout: episodes are stored whole in a ring of ``n_slots = capacity //
max_episode_steps`` slots of float32 arrays (FIFO: the oldest episode is
overwritten). Transition (slot, t) has the flat index ``slot * T + t``,
which is also its leaf in the sum tree. Episodes longer than T (e.g. long
teleoperated demonstrations) are split into chunks of at most T steps, each
chunk keeping the episode's desired goal; shorter ones leave their padding
leaves at priority 0, so they are never sampled.

Sampling (HER "future", composed with PER):
  1. draw B transitions from the sum tree, stratified, P(i) = p_i / sum p
     (with ``prioritized=False`` every stored transition has p = 1, unless
     the prioritization augmentation gives it a neural priority);
  2. with probability ``future_p = 1 - 1/(1+k)`` replace the goal by the
     achieved goal of a uniformly chosen later step t' in [t+1, L];
  3. recompute every reward from (achieved_goal[t+1], goal) with the env's
     ``compute_reward``; add the neural reward bonus only to transitions
     that kept their original goal (``relabelled`` is False);
  4. importance-sampling weights w_i = (N P(i))^-beta / max_batch w.
The TD error of a (possibly relabelled) sample updates the priority of its
transition (slot, t): priority belongs to the transition, the goal is a
sampling-time choice. Priorities p_i = augment_priority(|delta| + eps) **
alpha; new transitions get the largest base priority seen so far.

``priority_mode="episode_static"`` is the reference's scheme instead: the
caller passes each step's |TD error| when the episode is stored; every leaf
of the episode gets max_t p_t / L, so an episode is drawn with probability
proportional to its largest step priority and its step uniformly; the
priorities are never updated and the IS weights are 1.
``keep_demonstrations`` skips demonstration slots when the ring wraps, so
only online episodes are overwritten. ``q_bonus_on_relabelled`` lets the Q
bonus reach hindsight-relabelled samples too (the reference).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from neuroloop_nodes.agent.augmentation import augment_priority, augment_reward
from neuroloop_nodes.agent.sumtree import SumTree, compiled_kernels
from neuroloop_nodes.types import Episode

__all__ = ["SumTree", "HerReplayBuffer", "Batch", "check_episode"]


def check_episode(ep: Episode, obs_dim: int, goal_dim: int, action_dim: int, where: str = "episode") -> None:
    """Raise ValueError naming the field of ``ep`` whose shape or values are wrong."""
    if not isinstance(ep, Episode):
        raise ValueError(f"{where}: expected an Episode, got {type(ep).__name__}")
    ep.validate(where, obs_dim, goal_dim, action_dim)


@dataclass
class Batch:
    obs: np.ndarray  # (B, obs_dim)
    goal: np.ndarray  # (B, goal_dim), relabelled where relabelled
    action: np.ndarray  # (B, action_dim)
    reward: np.ndarray  # (B,) recomputed, neural bonus added where allowed
    next_obs: np.ndarray  # (B, obs_dim)
    weight: np.ndarray  # (B,) importance-sampling weights (1 for uniform)
    index: np.ndarray  # (B,) transition leaves, for update_priorities
    relabelled: np.ndarray  # (B,) bool
    q_bonus: np.ndarray  # (B,) neural Q bonus
    q_mask: np.ndarray  # (B,) bool: apply q_bonus (signal, Q augmented, goal not relabelled)
    next_goal_reached: np.ndarray  # (B,) bool: env reward of (ag[t+1], goal) == 0


SOURCES = {"online": 0, "demonstration": 1, "evaluation": 2}


def buffer_options(replay, augmentation, **changes) -> dict:
    """HerReplayBuffer's settings from a ReplayConfig and an AugmentationConfig (``changes`` replace some)."""
    r, a = replay, augmentation
    return {"her_k": r.her_k, "prioritized": r.prioritized, "alpha": r.alpha, "priority_eps": r.priority_eps,
            "priority_floor": r.priority_floor, "beta_priority": a.beta_priority, "beta_reward": a.beta_reward,
            "priority_mode": r.priority_mode, "keep_demonstrations": r.keep_demonstrations,
            "q_bonus_on_relabelled": a.q_bonus_on_relabelled, **changes}


class HerReplayBuffer:
    """Episode storage + HER relabelling + sum-tree prioritised sampling."""

    def __init__(
        self,
        capacity: int,
        max_episode_steps: int,
        obs_dim: int,
        goal_dim: int,
        action_dim: int,
        compute_reward: Callable[[np.ndarray, np.ndarray], np.ndarray],
        *,  # the settings of ReplayConfig and AugmentationConfig (buffer_options): no defaults here, so
        her_k: int,  # none can differ from the config's
        prioritized: bool,
        alpha: float,
        priority_eps: float,
        priority_floor: float,
        beta_priority: float,
        beta_reward: float,
        priority_mode: str,
        keep_demonstrations: bool,
        q_bonus_on_relabelled: bool,
    ) -> None:
        if priority_mode not in ("td", "episode_static"):
            raise ValueError(f"priority_mode must be 'td' or 'episode_static', got {priority_mode!r}")
        T = int(max_episode_steps)
        self.T = T
        self.n_slots = int(capacity) // T
        if self.n_slots < 1:
            raise ValueError(f"replay capacity {capacity} is smaller than one episode ({T} steps)")
        self.capacity = self.n_slots * T
        self.obs_dim, self.goal_dim, self.action_dim = obs_dim, goal_dim, action_dim
        self.compute_reward = compute_reward
        self.future_p = 1.0 - 1.0 / (1.0 + her_k)
        self.prioritized = prioritized
        self.alpha = alpha
        self.priority_eps = priority_eps
        self.priority_floor = priority_floor
        self.beta_priority = beta_priority
        self.beta_reward = beta_reward
        self.priority_mode = priority_mode
        self.keep_demonstrations = keep_demonstrations
        self.q_bonus_on_relabelled = q_bonus_on_relabelled

        S = self.n_slots
        self.obs = np.zeros((S, T + 1, obs_dim), np.float32)
        self.ag = np.zeros((S, T + 1, goal_dim), np.float32)
        self.goal = np.zeros((S, goal_dim), np.float32)
        self.actions = np.zeros((S, T, action_dim), np.float32)
        self.bonus = np.zeros((S, T, 3), np.float32)  # columns: reward, priority, q
        self.mask = np.zeros((S, T, 3), bool)
        self.length = np.zeros(S, np.int32)
        self.source = np.zeros(S, np.int8)
        self.tree = SumTree(self.capacity)
        self.max_priority = 1.0  # largest base priority (|delta| + eps) seen
        self.next_slot = 0
        self.n_episodes_stored = 0  # slots in use
        self.n_transitions = 0
        self.total_added = 0  # transitions ever added

    # -- storage ----------------------------------------------------------------
    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.obs, self.ag, self.goal, self.actions, self.bonus, self.mask,
                                      self.length, self.source, self.tree.tree))

    def __len__(self) -> int:
        return self.n_transitions

    @property
    def static_priorities(self) -> bool:
        return self.prioritized and self.priority_mode == "episode_static"

    def add_episode(self, ep: Episode, bonus: np.ndarray | None = None, mask: np.ndarray | None = None,
                    source: str | None = None, where: str = "episode",
                    base_priority: np.ndarray | None = None) -> None:
        """Store an episode (split into chunks of at most T steps).

        base_priority: per-step |TD error| at insertion; required (and only
        used) with priority_mode="episode_static".
        """
        check_episode(ep, self.obs_dim, self.goal_dim, self.action_dim, where)
        L = ep.n_steps
        if self.static_priorities:
            if base_priority is None or np.shape(base_priority) != (L,):
                raise ValueError(f"{where}: priority_mode 'episode_static' needs a base priority per step, shape ({L},), "
                                 f"got {None if base_priority is None else np.shape(base_priority)}")
            base_priority = np.asarray(base_priority, np.float64)
        if bonus is None:
            bonus = np.zeros((L, 3), np.float32)
        if mask is None:
            mask = np.zeros((L, 3), bool)
        if np.shape(bonus) != (L, 3) or np.shape(mask) != (L, 3):
            raise ValueError(f"{where}: bonus and mask must have shape ({L}, 3), got {np.shape(bonus)} and {np.shape(mask)}")
        src = SOURCES[source or ep.source] if (source or ep.source) in SOURCES else 0
        for start in range(0, L, self.T):
            stop = min(start + self.T, L)
            base = None if base_priority is None else base_priority[start:stop]
            self._write_slot(ep, start, stop, bonus[start:stop], mask[start:stop], src, base)

    def _free_slot(self) -> int:
        """The slot to write next: the ring's next one, skipping kept demonstrations."""
        s = self.next_slot
        if not self.keep_demonstrations:
            return s
        demo = SOURCES["demonstration"]
        for _ in range(self.n_slots):
            if self.length[s] == 0 or self.source[s] != demo:
                return s
            s = (s + 1) % self.n_slots
        raise ValueError(f"replay buffer of {self.n_slots} episode slots is full of demonstrations and "
                         "replay.keep_demonstrations is on: raise replay.capacity")

    def _write_slot(self, ep: Episode, start: int, stop: int, bonus, mask, src: int, base=None) -> None:
        s, n, T = self._free_slot(), stop - start, self.T
        if self.length[s] > 0:
            self.n_transitions -= int(self.length[s])
        else:
            self.n_episodes_stored += 1
        self.obs[s, : n + 1] = ep.obs[start : stop + 1]
        self.ag[s, : n + 1] = ep.achieved_goal[start : stop + 1]
        self.obs[s, n + 1 :] = 0
        self.ag[s, n + 1 :] = 0
        self.goal[s] = ep.desired_goal
        self.actions[s, :n] = ep.actions[start:stop]
        self.actions[s, n:] = 0
        self.bonus[s, :n] = bonus
        self.bonus[s, n:] = 0
        self.mask[s, :n] = mask
        self.mask[s, n:] = False
        self.length[s] = n
        self.source[s] = src
        leaves = s * T + np.arange(T)
        pri = np.zeros(T)
        if self.static_priorities:
            p = augment_priority(base + self.priority_eps, bonus[:, 1], mask[:, 1], self.beta_priority,
                                 self.priority_floor) ** self.alpha
            pri[:n] = p.max() / n
        else:
            pri[:n] = self._priority(np.full(n, self.max_priority if self.prioritized else 1.0), bonus[:, 1], mask[:, 1])
        self.tree.update(leaves, pri)
        self.n_transitions += n
        self.total_added += n
        self.next_slot = (s + 1) % self.n_slots

    def _priority(self, base: np.ndarray, bonus: np.ndarray, mask: np.ndarray) -> np.ndarray:
        p = augment_priority(base, bonus, mask, self.beta_priority, self.priority_floor)
        return p**self.alpha if self.prioritized else p

    # -- sampling -----------------------------------------------------------------
    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 1.0,
               future_p: float | None = None) -> Batch:
        """A batch; ``future_p`` overrides the relabelling probability (0: every sample keeps its goal)."""
        future_p = self.future_p if future_p is None else future_p
        if self.n_transitions == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        T = self.T
        kernels = compiled_kernels()
        if self.tree.total <= 0:
            raise ValueError("cannot sample from an empty SumTree")
        if kernels is not None:
            u_strat, u_relabel, u_future = rng.random(batch_size), rng.random(batch_size), rng.random(batch_size)
            leaves, p_leaf, obs, next_obs, ag_next, goal, action, b_r, b_q, m_r, m_q, relabel = kernels[2](
                self.tree.tree, self.tree.size, self.tree.depth, u_strat, self.obs, self.ag, self.goal, self.actions,
                self.bonus, self.mask, self.length, T, u_relabel, u_future, future_p)
        else:
            leaves = self.tree.sample(batch_size, rng)
            u_relabel, u_future = rng.random(batch_size), rng.random(batch_size)
            p_leaf = self.tree.get(leaves)
            slot, t = np.divmod(leaves, T)
            L = self.length[slot]
            obs, next_obs, ag_next = self.obs[slot, t], self.obs[slot, t + 1], self.ag[slot, t + 1]
            action = self.actions[slot, t]
            goal = self.goal[slot].copy()
            relabel = u_relabel < future_p
            future_t = t + 1 + np.floor(u_future * (L - t)).astype(np.int64)
            goal[relabel] = self.ag[slot[relabel], future_t[relabel]]
            b_r, b_q = self.bonus[slot, t, 0], self.bonus[slot, t, 2]
            m_r, m_q = self.mask[slot, t, 0], self.mask[slot, t, 2]
        env_reward = np.asarray(self.compute_reward(ag_next, goal), np.float32)
        keep = ~relabel
        reward = augment_reward(env_reward, b_r, m_r & keep, self.beta_reward)
        if self.static_priorities:
            w = np.ones(batch_size, np.float32)
        else:
            p = p_leaf / self.tree.total
            w = (self.n_transitions * p) ** (-beta)
            w = (w / w.max()).astype(np.float32)
        q_mask = m_q if self.q_bonus_on_relabelled else m_q & keep
        return Batch(
            obs=obs, goal=goal, action=action, reward=reward, next_obs=next_obs, weight=w,
            index=leaves, relabelled=relabel, q_bonus=b_q, q_mask=q_mask,
            next_goal_reached=env_reward == 0,
        )

    def update_priorities(self, index: np.ndarray, td_abs: np.ndarray) -> None:
        """Priorities from TD errors (no-op for uniform replay and static priorities)."""
        if not self.prioritized or self.static_priorities:
            return
        index = np.asarray(index, np.int64)
        td_abs = np.asarray(td_abs, np.float64)
        kernels = compiled_kernels()
        if kernels is not None and index.ndim == td_abs.ndim == 1 and index.shape == td_abs.shape:
            if index.size and (index.min() < 0 or index.max() >= self.capacity):
                raise IndexError(f"replay index out of range [0, {self.capacity})")
            values, top = kernels[3](td_abs, index, self.T, self.bonus, self.mask, self.priority_eps,
                                     self.beta_priority, self.priority_floor)
            if not np.isfinite(top):
                raise ValueError("TD errors for priorities must be finite")
            self.max_priority = max(self.max_priority, top)
            kernels[1](self.tree.tree, self.tree.size, index, values**self.alpha)
            return
        base = np.abs(td_abs) + self.priority_eps
        self.max_priority = max(self.max_priority, float(base.max()))
        slot, t = np.divmod(index, self.T)
        self.tree.update(index, self._priority(base, self.bonus[slot, t, 1], self.mask[slot, t, 1]))

    # -- checkpointing ------------------------------------------------------------------
    _ARRAYS = ("obs", "ag", "goal", "actions", "bonus", "mask", "length", "source")

    def state_dict(self) -> dict:
        used = self.n_episodes_stored  # slots [0, used) are filled (ring fills in order)
        d = {name: getattr(self, name)[:used].copy() for name in self._ARRAYS}
        d.update(
            leaves=self.tree.tree[self.tree.size : self.tree.size + self.capacity].copy(),
            max_priority=self.max_priority, next_slot=self.next_slot, n_episodes_stored=used,
            n_transitions=self.n_transitions, total_added=self.total_added,
            shape=(self.n_slots, self.T, self.obs_dim, self.goal_dim, self.action_dim),
        )
        return d

    def load_state_dict(self, d: dict) -> None:
        shape = (self.n_slots, self.T, self.obs_dim, self.goal_dim, self.action_dim)
        if tuple(d["shape"]) != shape:
            raise ValueError(f"replay buffer state has shape (slots, T, obs, goal, action) = {tuple(d['shape'])}, "
                             f"this buffer {shape}")
        used = int(d["n_episodes_stored"])
        for name in self._ARRAYS:
            getattr(self, name)[:] = 0
            getattr(self, name)[:used] = d[name]
        self.tree.tree[:] = 0
        self.tree.tree[self.tree.size : self.tree.size + self.capacity] = d["leaves"]
        # rebuild internal nodes bottom-up
        for level in range(self.tree.depth - 1, -1, -1):
            lo, hi = 1 << level, 1 << (level + 1)
            self.tree.tree[lo:hi] = self.tree.tree[2 * lo : 2 * hi : 2] + self.tree.tree[2 * lo + 1 : 2 * hi : 2]
        self.max_priority = float(d["max_priority"])
        self.next_slot = int(d["next_slot"])
        self.n_episodes_stored = used
        self.n_transitions = int(d["n_transitions"])
        self.total_added = int(d["total_added"])
