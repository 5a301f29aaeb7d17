"""The learner core: DDPG + HER/PER replay + neural augmentation, driven incrementally.

A ROS learner node (or the in-process trainer) drives it like this::

    learner = Learner(cfg, EnvSpec.from_env(env))
    learner.inject_demonstrations(demos)      # list[(Episode, Feedback | None)]
    learner.add_episode(episode)              # each online episode as it arrives
    n = learner.maybe_update()                # runs the update schedule when due
    state = learner.actor_state()             # flat float32 actor + normaliser, to publish
    result = learner.evaluate(eval_env)       # deterministic, own seed set
    learner.save(path); learner = Learner.load(path, cfg, spec)

Step counting: ``env_steps`` counts online and injected transitions (the
paper's x-axis); the update schedule counts online data only.
"""

from __future__ import annotations

import pickle
import re
import time
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from numpy import dtypes

from neuroloop_nodes.agent.applied import AppliedTally, SignalTally, injection_summary
from neuroloop_nodes.agent.augmentation import prepare_demonstrations
from neuroloop_nodes.agent.online_controls import OnlineControls
from neuroloop_nodes.agent.config import ConfigError, LearnerConfig, upgrade_config_dict
from neuroloop_nodes.agent.demos import subset_demonstrations
from neuroloop_nodes.agent.ddpg import DDPG, numpy_policy
from neuroloop_nodes.agent.policy_evaluation import EvalResult, evaluate
from neuroloop_nodes.agent.networks import Actor
from neuroloop_nodes.agent.replay import HerReplayBuffer, buffer_options, check_episode
from neuroloop_nodes.agent.schedule import UpdateSchedule
from neuroloop_nodes.fileio import CHECKPOINT_TYPES, atomic_write
from neuroloop_nodes.sim.fetch import make_env
from neuroloop_nodes.types import DecodeResult, Episode, Feedback, Granularity, InteractionTask
from neuroloop_nodes.defaults import EXPLORATION_NOISE_EPS, EXPLORATION_RANDOM_EPS, MAX_EPISODE_STEPS

__all__ = ["EnvSpec", "ActorState", "Learner", "actor_from_state", "CHECKPOINT_FORMAT"]

CHECKPOINT_FORMAT = "neuroloop-learner-v1"


@dataclass
class EnvSpec:
    """What the learner needs to know about the env (no simulator required)."""

    env_id: str
    obs_dim: int
    goal_dim: int
    action_dim: int
    max_action: float
    compute_reward: Callable[[np.ndarray, np.ndarray], np.ndarray]

    @classmethod
    def from_env(cls, env) -> "EnvSpec":
        return cls(env.env_id, env.obs_dim, env.goal_dim, env.action_dim, env.max_action, env.compute_reward)

    @classmethod
    def for_env_id(cls, env_id: str, max_episode_steps: int = MAX_EPISODE_STEPS) -> "EnvSpec":
        """Spec of a Fetch env by id (builds the env once to read its spaces; the
        reward function keeps a reference to it)."""

        return cls.from_env(make_env(env_id, max_episode_steps))


@dataclass
class ActorState:
    """Everything a remote actor needs to run the policy (see ``actor_from_state``)."""

    version: int  # increments after every update cycle
    env_steps: int
    params: np.ndarray  # flat float32, in Actor.parameters() order
    hidden: tuple[int, ...]
    obs_dim: int
    goal_dim: int
    action_dim: int
    max_action: float
    obs_mean: np.ndarray
    obs_std: np.ndarray
    goal_mean: np.ndarray
    goal_std: np.ndarray
    clip: float


def actor_from_state(state: ActorState, rng: np.random.Generator | None = None,
                     noise_eps: float = EXPLORATION_NOISE_EPS, random_eps: float = EXPLORATION_RANDOM_EPS
                     ) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """policy(obs, achieved_goal, goal) -> action from an ActorState: deterministic, or
    exploring like the learner (Gaussian noise_eps + random_eps uniform) when rng is given."""
    actor = Actor(state.obs_dim + state.goal_dim, state.action_dim, tuple(state.hidden), state.max_action)
    torch.nn.utils.vector_to_parameters(torch.from_numpy(np.asarray(state.params, np.float32).copy()), actor.parameters())
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
              for m in actor.net if isinstance(m, torch.nn.Linear)]
    norms = (state.obs_mean, state.obs_std, state.goal_mean, state.goal_std, state.clip)
    return numpy_policy(layers, norms, state.max_action, rng, noise_eps, random_eps)

def checkpoint_safe_globals() -> list:
    """What a checkpoint may hold beyond tensors and builtins: numpy arrays, scalars and dtypes,
    and the episodes and feedback waiting in a session's backlog (plain dataclasses)."""



    np_core = np._core if hasattr(np, "_core") else np.core
    return [*CHECKPOINT_TYPES, np_core.multiarray._reconstruct, np_core.multiarray.scalar, np.ndarray, np.dtype,
            *[getattr(dtypes, n) for n in dir(dtypes) if n.endswith("DType")],
            Episode, Feedback, DecodeResult, Granularity, InteractionTask,
            # checkpoints written before DecodeResult replaced it hold the matcher's old Decoded
            (DecodeResult, "neuroloop_nodes.loop.matcher.Decoded"), bytes, bytearray, set, frozenset, complex]


class Learner:
    def __init__(self, cfg: LearnerConfig, spec: EnvSpec) -> None:
        self.cfg = cfg
        self.spec = spec
        if cfg.torch_threads:
            torch.set_num_threads(cfg.torch_threads)
        torch.set_flush_denormal(True)
        self.rng = np.random.default_rng(cfg.seed)  # exploration
        self.sample_rng = np.random.default_rng([cfg.seed, 2])  # replay sampling and HER relabelling
        self.label_rng = np.random.default_rng([cfg.seed, 3])  # the label model's own batches (label_model only)
        self.demo_rng = np.random.default_rng([cfg.seed, 1])  # label controls (shuffle)
        # label controls across online episodes (augmentation.py)
        self.online_controls = OnlineControls(cfg.augmentation.online_window_episodes)
        self.online_augmentation = cfg.feedback.online_augmentation(cfg.augmentation)  # made once
        self.agent = DDPG(spec.obs_dim, spec.goal_dim, spec.action_dim, spec.max_action, cfg.ddpg,
                          cfg.augmentation, seed=cfg.seed)
        r, a = cfg.replay, cfg.augmentation
        self.buffer = HerReplayBuffer(
            r.capacity, cfg.max_episode_steps, spec.obs_dim, spec.goal_dim, spec.action_dim, spec.compute_reward,
            **buffer_options(r, a))
        self.env_steps = 0  # online + injected transitions
        self.online_steps = 0
        self.injected_steps = 0
        self.episodes = 0  # online episodes
        self.updates = 0  # gradient steps
        self.version = 0  # update cycles
        self.schedule = UpdateSchedule(cfg.schedule)  # when update cycles fall due (agent/schedule.py)
        self._cycles_owed = self._steps_left = 0  # train_within's: due cycles not run yet, a cut cycle's steps
        self.last_metrics: dict = {}
        # what the injection applied: label balanced accuracy, mean bonus (agent/applied.py)
        self.injection: dict = {}
        self.signal = SignalTally()  # running mean bonus and label accuracy applied (TensorBoard)
        self.applied = AppliedTally()  # what online steps were given (applied.json)

    # -- acting ------------------------------------------------------------------------------
    def act(self, obs: np.ndarray, goal: np.ndarray, explore: bool = True) -> np.ndarray:
        return self.agent.act(obs, goal, self.rng if explore else None)

    def policy(self, explore: bool = True) -> Callable:
        """policy(obs, achieved_goal, goal) for FetchEnv.rollout."""
        return lambda o, ag, g: self.act(o, g, explore)

    # -- data -----------------------------------------------------------------------------------
    def _normalise_from(self, ep: Episode) -> None:
        T = ep.n_steps
        goals = np.concatenate([np.repeat(ep.desired_goal[None], T, axis=0), ep.achieved_goal[1:]], axis=0)
        self.agent.update_normalisers(ep.obs, goals)

    def _base_priority(self, ep: Episode) -> np.ndarray | None:
        """Per-step |TD error| under the current networks (episode_static priorities only)."""
        if not self.buffer.static_priorities:
            return None
        goal = np.repeat(ep.desired_goal[None], ep.n_steps, 0).astype(np.float32)
        reward = np.asarray(self.spec.compute_reward(ep.achieved_goal[1:], goal), np.float32)
        return self.agent.td_errors(ep.obs[:-1].astype(np.float32), goal, ep.actions.astype(np.float32),
                                    ep.obs[1:].astype(np.float32), reward)

    def _check(self, ep: Episode, where: str) -> None:
        check_episode(ep, self.spec.obs_dim, self.spec.goal_dim, self.spec.action_dim, where)

    def add_episode(self, episode: Episode, feedback: Feedback | None = None) -> None:
        """Store one online episode (optionally with live neural feedback) and count its steps."""
        self._check(episode, f"episode {episode.episode_id}")
        bonus = mask = None
        if feedback is not None:
            aug = self.online_augmentation
            prep = self.online_controls.prepare(episode, feedback, aug, self.demo_rng)
            bonus, mask = prep.bonus, prep.mask
            self.signal.observe(prep, aug.labels)
            self.applied.observe(prep, aug.labels)
        self.buffer.add_episode(episode, bonus, mask, source="online", base_priority=self._base_priority(episode))
        self._normalise_from(episode)
        T = episode.n_steps
        self.env_steps += T
        self.online_steps += T
        self.episodes += 1
        self.schedule.add_online(T)

    def inject_demonstrations(self, demos: list[tuple[Episode, Feedback | None]]) -> int:
        """Store demonstration episodes with their neural signal; returns transitions added."""
        if not self.cfg.augmentation.injects:
            return 0
        demos = subset_demonstrations(demos, self.cfg.demos.episodes, self.cfg.seed)
        for i, item in enumerate(demos):
            if not (isinstance(item, tuple) and len(item) == 2):
                raise ValueError(f"demonstration {i}: expected an (Episode, Feedback | None) tuple, got {type(item).__name__}")
            self._check(item[0], f"demonstration {i} (episode {getattr(item[0], 'episode_id', '?')})")
        prepared = prepare_demonstrations(demos, self.cfg.augmentation, self.demo_rng)
        self.online_controls.observe([fb for _, fb in demos], prepared)
        self.injection = injection_summary(prepared, self.cfg.augmentation)
        for p in prepared:
            self.signal.observe(p, self.cfg.augmentation.labels)
        s = self.cfg.schedule
        n = 0
        aug = self.cfg.augmentation
        fit_demos = not aug.uses_label_model or aug.label_model_demos  # else the model hears only online verdicts
        for i, p in enumerate(prepared):
            mask = p.mask if fit_demos else p.mask & np.array([True, True, False])
            self.buffer.add_episode(p.episode, p.bonus, mask, source="demonstration", where=f"demonstration {i}",
                                    base_priority=self._base_priority(p.episode))
            self._normalise_from(p.episode)
            T = p.episode.n_steps
            n += T
            self.env_steps += T
            self.injected_steps += T
            for _ in range(self.schedule.add_injected(T, self._past_warmup())):
                self.update(s.gradient_steps)
        return n

    # -- learning ---------------------------------------------------------------------------------
    @property
    def is_beta(self) -> float:
        r = self.cfg.replay
        return r.beta0 + (1.0 - r.beta0) * min(1.0, self.updates / r.beta_anneal_updates)

    @property
    def bc_scale(self) -> float:
        """Condition bc: the cloning term's share, 1 falling linearly to 0 over the first
        ``augmentation.bc_decay_steps`` online env steps (0 = no decay): clone while the policy is
        worse than the demonstrations, then let the critic alone refine it."""
        n = self.cfg.augmentation.bc_decay_steps
        return 1.0 if n <= 0 else max(0.0, 1.0 - self.online_steps / n)

    @property
    def _own_label_batch(self) -> bool:
        a = self.cfg.augmentation
        return a.uses_label_model and a.label_model_fit == "own_batch"

    def update(self, n_steps: int) -> int:
        """n gradient steps, then one soft target update (one cycle)."""
        self._begin_cycle()
        for _ in range(n_steps):
            self._gradient_step()
        self._end_cycle()
        return n_steps

    def _begin_cycle(self) -> None:
        self.agent.bc_scale = self.bc_scale
        n = self.cfg.augmentation.label_model_decay_steps  # the label model's pull, likewise
        self.agent.label_model_scale = 1.0 if n <= 0 else max(0.0, 1.0 - self.online_steps / n)

    def _gradient_step(self) -> None:
        B = self.cfg.ddpg.batch_size
        batch = self.buffer.sample(B, self.sample_rng, self.is_beta)
        label_batch = self.buffer.sample(B, self.label_rng, future_p=0.0) if self._own_label_batch else None
        td_abs, self.last_metrics = self.agent.update(batch, label_batch)
        self.buffer.update_priorities(batch.index, td_abs)
        self.updates += 1

    def _end_cycle(self) -> None:
        self.agent.soft_update_targets()
        self.version += 1

    owes_cycles = property(lambda self: bool(self._cycles_owed or self._steps_left))  # train_within's, for its next call

    def train_within(self, deadline: float | None) -> int:
        """The live loop's training: the due cycles a gradient step at a time until ``deadline`` (time.monotonic;
        None: all), so the node reads its topics between steps; a cut cycle goes on at the next call (target
        update and version at its last step). Same steps in the same order as maybe_update; returns cycles done."""
        self._cycles_owed += self.due_cycles()
        done = 0
        while self._cycles_owed or self._steps_left:
            if not self._steps_left:
                self._cycles_owed -= 1
                self._steps_left = self.cfg.schedule.gradient_steps
                self._begin_cycle()
            self._gradient_step()
            self._steps_left -= 1
            if not self._steps_left:
                self._end_cycle()
                done += 1
            if deadline is not None and time.monotonic() > deadline:
                break
        return done

    def due_cycles(self) -> int:
        """Take the update cycles that are due off the schedule; returns how many
        must run (cycles while the buffer is below warm-up are dropped)."""
        return self.schedule.take_due(self._past_warmup())

    def _past_warmup(self) -> bool:
        return len(self.buffer) >= max(self.cfg.schedule.warmup_transitions, 1)

    # the schedule's counters under the checkpoint's names (checkpoints before agent/schedule.py load)
    _pending = property(lambda self: self.schedule.pending, lambda self, v: setattr(self.schedule, "pending", v))
    _pending_injected = property(lambda self: self.schedule.pending_injected,
                                 lambda self, v: setattr(self.schedule, "pending_injected", v))

    def run_cycles(self, n_cycles: int) -> int:
        """n update cycles (gradient_steps each, then a target update); returns gradient steps."""
        return sum(self.update(self.cfg.schedule.gradient_steps) for _ in range(n_cycles))

    def maybe_update(self) -> int:
        """Run every update cycle that is due; returns the gradient steps done."""
        return self.run_cycles(self.due_cycles())

    def snapshot_policy(self, explore: bool = True) -> Callable:
        """A policy frozen at the current actor and normalisers (safe to run while
        ``run_cycles`` trains in another thread); exploration draws on ``self.rng``."""
        return self.agent.frozen_policy(self.rng if explore else None)

    # -- evaluation / publishing ---------------------------------------------------------------------
    def evaluate(self, env, n_episodes: int | None = None, seed: int | None = None, should_stop=None) -> EvalResult:
        e = self.cfg.eval
        return evaluate(self.policy(explore=False), env, n_episodes or e.n_episodes, e.seed if seed is None else seed,
                        should_stop)

    def actor_state(self) -> ActorState:
        a = self.agent
        return ActorState(
            version=self.version, env_steps=self.env_steps, params=a.actor_parameters_flat(),
            hidden=tuple(self.cfg.ddpg.actor_hidden), obs_dim=a.obs_dim, goal_dim=a.goal_dim,
            action_dim=a.action_dim, max_action=a.max_action, obs_mean=a.o_norm.mean.copy(),
            obs_std=a.o_norm.std.copy(), goal_mean=a.g_norm.mean.copy(), goal_std=a.g_norm.std.copy(),
            clip=a.o_norm.clip)

    def applied_summary(self) -> dict:
        """What this run applied to its online steps (not what it was configured to apply): the label
        control, the centring rule, the Q bonus's mean and SD over the online signal-carrying entries
        and the labels' agreement with the truth. Online steps without feedback count as none."""
        a = self.online_augmentation
        fed = self.applied.n > 0  # feedback that carried a bonus (a Baseline shown feedback applies none)
        return {"online_labels": a.labels if fed else "none",
                "centring": (a.online_centring if a.centre else "off") if fed else "none",
                "online_episodes": self.episodes, "online_steps": self.online_steps, **self.applied.summary(),
                **self.agent.label_model_summary()}

    # -- checkpoints ------------------------------------------------------------------------------------
    def state_dict(self, include_replay: bool = True) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "config": self.cfg.to_dict(),
            "env_id": self.spec.env_id,
            "dims": (self.spec.obs_dim, self.spec.goal_dim, self.spec.action_dim),
            "agent": self.agent.state_dict(),
            "replay": self.buffer.state_dict() if include_replay else None,
            "rng": self.rng.bit_generator.state,
            "sample_rng": self.sample_rng.bit_generator.state,
            **({"label_rng": self.label_rng.bit_generator.state} if self._own_label_batch else {}),
            "demo_rng": self.demo_rng.bit_generator.state,
            "online_controls": self.online_controls.state_dict(),
            "signal": self.signal.state_dict(),
            "applied": self.applied.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "counters": {**{k: getattr(self, k) for k in
                            ("env_steps", "online_steps", "injected_steps", "episodes", "updates", "version", "_pending",
                             "_pending_injected")},
                         # train_within's owed cycles count as due again (a cut cycle runs whole after a resume)
                         "_pending": self._pending + (self._cycles_owed + bool(self._steps_left)) * self.cfg.schedule.every},
        }

    def load_state_dict(self, d: dict, strict_config: bool = True) -> None:
        if not isinstance(d, dict) or d.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"not a NeuroLoop learner checkpoint (format {d.get('format') if isinstance(d, dict) else None!r})")
        if strict_config:
            # a checkpoint written before a setting existed ran with that setting's default
            saved = _with_defaults(upgrade_config_dict(dict(d["config"])), LearnerConfig().to_dict())
            diff = config_differences(saved, self.cfg.to_dict(), LearnerConfig.RESUMABLE_KEYS)
            if diff:
                raise ConfigError("checkpoint was written with a different configuration: "
                                  + "; ".join(f"{k}: checkpoint {a!r} vs now {b!r}" for k, a, b in diff))
        dims = (self.spec.obs_dim, self.spec.goal_dim, self.spec.action_dim)
        if tuple(d["dims"]) != dims:
            raise ConfigError(f"checkpoint is for (obs, goal, action) dims {tuple(d['dims'])}, this env has {dims}")
        self.agent.load_state_dict(d["agent"])
        if d.get("replay") is not None:
            self.buffer.load_state_dict(d["replay"])
        self.rng.bit_generator.state = d["rng"]
        self.sample_rng.bit_generator.state = d["sample_rng"]
        if "label_rng" in d:  # only label_model's own batches draw from it
            self.label_rng.bit_generator.state = d["label_rng"]
        self.demo_rng.bit_generator.state = d["demo_rng"]
        if d.get("online_controls") is not None:  # checkpoints before issue 12 have none
            self.online_controls.load_state_dict(d["online_controls"])
        if d.get("signal") is not None:  # checkpoints before the TensorBoard scalars have none
            self.signal.load_state_dict(d["signal"])
        if d.get("applied") is not None:  # checkpoints before applied.json have none
            self.applied.load_state_dict(d["applied"])
        torch.set_rng_state(d["torch_rng"])
        for k, v in d["counters"].items():
            setattr(self, k, int(v))

    def save(self, path: str | Path, include_replay: bool | None = None, extra: dict | None = None) -> Path:
        """Atomic write (tmp file + rename): an interrupted save never leaves a broken checkpoint.

        Networks, optimisers, normalisers, RNG states, counters and (unless
        include_replay / cfg.save_replay is False) the replay buffer. Without
        the buffer a resumed run is valid but not bit-identical.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        d = self.state_dict(self.cfg.save_replay if include_replay is None else include_replay)
        d["extra"] = extra or {}

        return atomic_write(path, lambda fh: torch.save(d, fh))  # fsynced; a failed write leaves the last one

    @staticmethod
    def read_checkpoint(path: str | Path) -> dict:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"checkpoint not found: {path}")

        # weights_only: torch's restricted unpickler builds tensors, containers and the types below
        # only, so a checkpoint someone shared cannot run code as it loads
        try:
            with torch.serialization.safe_globals(checkpoint_safe_globals()), warnings.catch_warnings():
                # torch warns about a plain pickle's protocol before refusing it: the refusal says it all
                warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
                d = torch.load(path, map_location="cpu", weights_only=True)
        except pickle.UnpicklingError as exc:
            found = re.search(r"(?:Unsupported global: GLOBAL|unsupported GLOBAL) (\S+)", str(exc))
            if found is None:
                with open(path, "rb") as fh:
                    plain = fh.read(2)[:1] == b"\x80" and not zipfile.is_zipfile(path)
                if plain:  # torch writes zip archives; a bare pickle is someone else's and may run code
                    raise ValueError(f"{path}: not loaded: a plain pickle, not a torch checkpoint (torch writes a zip "
                                     "archive); a pickle can run code as it loads, so NeuroLoop reads none") from exc
                raise ValueError(f"{path}: not a readable checkpoint (truncated or not a checkpoint)") from exc
            raise ValueError(f"{path}: not loaded: it holds {found.group(1)}, which a checkpoint may not (a "
                             "checkpoint holds tensors, numpy arrays, numbers, strings and NeuroLoop's episodes; "
                             "anything else could run code as it loads)") from exc
        except Exception as exc:  # noqa: BLE001 - a broken file of any kind
            if "central directory" in str(exc):  # miniz's words for a zip archive cut short
                raise ValueError(f"{path}: not a readable checkpoint: a torch archive cut short or damaged (copy it "
                                 "again, or use the one the run wrote before)") from exc
            raise ValueError(f"{path}: not a readable checkpoint ({exc})") from exc
        return d

    @staticmethod
    def read_learner_checkpoint(path: str | Path) -> dict:
        """``read_checkpoint``, and the file must be a learner's: its format and its config, so a torch file
        of another program is one sentence here, not a KeyError later."""
        d = Learner.read_checkpoint(path)
        if not isinstance(d, dict) or d.get("format") != CHECKPOINT_FORMAT or not isinstance(d.get("config"), dict):
            got = f"format {d.get('format')!r}" if isinstance(d, dict) else f"a {type(d).__name__}"
            raise ValueError(f"{path}: a torch file but not a NeuroLoop learner checkpoint ({got}; expected format "
                             f"{CHECKPOINT_FORMAT!r} with its config, as ./nl learn train or the learner node writes)")
        return d

    @classmethod
    def load(cls, path: str | Path, cfg: LearnerConfig, spec: EnvSpec) -> "Learner":
        d = cls.read_learner_checkpoint(path)
        learner = cls(cfg, spec)
        try:
            learner.load_state_dict(d)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from exc
        return learner


def _with_defaults(saved: dict, defaults: dict) -> dict:
    """``saved`` with the keys it lacks taken from ``defaults``, recursively."""
    out = dict(saved)
    for k, v in defaults.items():
        if k not in out:
            out[k] = v
        elif isinstance(v, dict) and isinstance(out[k], dict):
            out[k] = _with_defaults(out[k], v)
    return out


def config_differences(a: dict, b: dict, ignore: tuple[str, ...] = (), prefix: str = "") -> list[tuple[str, object, object]]:
    """Dotted keys whose values differ between two config dicts."""
    out = []
    for k in sorted(set(a) | set(b)):
        key = prefix + k
        if key in ignore:
            continue
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_differences(va, vb, ignore, key + ".")
        elif va != vb:
            out.append((key, va, vb))
    return out
