"""Demonstrations for injection: from a dataset (decoded) or generated here.

``configured_demonstrations(cfg.demos, env_id, seed)`` returns
``list[tuple[Episode, Feedback]]``:
  source = "dataset"  the cross-fitted decoders of the data side decode the
                      dataset's fNIRS (``decoders.crossfit.decode_demonstrations``);
  source = "expert"   ``expert_demonstrations``: scripted-expert rollouts in
                      the sim, half of them perturbed, with ground-truth
                      labels and a *synthetic* noisy feedback (for tests and
                      smoke runs only; not a decoder's output).
With ``demos.cache_file`` set, decoded demonstrations are cached in a file of
plain arrays (``data.pairs_file``: no pickle, so a shared cache cannot run code) keyed by (dataset path and contents, task, granularity, noise_tau, fitting, normaliser, decoder, seed) and reused by later
runs (decoding cross-fits one MLP per participant).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from neuroloop_nodes.data.pairs_file import PairsFileError, load_pairs, save_pairs
from neuroloop_nodes.sim.expert import action_deviations, expert_action
from neuroloop_nodes.sim.fetch import make_env
from neuroloop_nodes.types import Episode, Feedback, Granularity
from neuroloop_nodes.defaults import ENV_ID, GRANULARITY, MAX_EPISODE_STEPS

__all__ = ["expert_demonstrations", "configured_demonstrations", "subset_demonstrations"]


def expert_demonstrations(n_episodes: int, granularity: Granularity | str = GRANULARITY, seed: int = 0,
                          env_id: str = ENV_ID, max_episode_steps: int = MAX_EPISODE_STEPS,
                          label_noise: float = 0.25) -> list[tuple[Episode, Feedback]]:
    """Roll out the scripted expert; odd episodes perturbed (Gaussian 0.6 on half the steps).

    Labels (Episode.labels): continuous = per-step deviation from the expert,
    min-max normalised over the set; ternary/binary per episode, stamped on
    every step: 0 = success, 1 = failed with accumulated deviation below the
    median of failed episodes, 2 = failed above it (binary: 0 success, 1 not).
    Feedback: the true label, flipped to a random other class with
    probability ``label_noise``, confidence ~ U(0.5, 1).
    """

    g = Granularity(granularity)
    if env_id != "FetchPickAndPlace-v4":
        raise ValueError("expert demonstrations exist for FetchPickAndPlace-v4 only")
    rng = np.random.default_rng([seed, 7])
    env = make_env(env_id, max_episode_steps)
    eps, devs = [], []
    for i in range(n_episodes):
        perturbed = i % 2 == 1

        def policy(o, ag, goal, perturbed=perturbed):
            a = expert_action(o, goal)
            if perturbed and rng.random() < 0.5:
                a = np.clip(a + rng.normal(0.0, 0.6, a.shape), -1, 1)
            return a.astype(np.float32)

        ep = env.rollout(policy, seed=int(rng.integers(2**31 - 1)), source="demonstration", episode_id=i)
        eps.append(ep)
        devs.append(action_deviations(ep.actions, ep.obs[:-1], ep.desired_goal))
    env.close()
    lo, hi = min(d.min() for d in devs), max(d.max() for d in devs)
    acc = np.array([d.sum() for d in devs])
    success = np.array([bool(e.successes[-1]) for e in eps])
    thr = float(np.median(acc[~success])) if (~success).any() else np.inf
    out = []
    for ep, d, a, s in zip(eps, devs, acc, success):
        T = ep.n_steps
        tern = 0 if s else (1 if a <= thr else 2)
        ep.labels = {"continuous": ((d - lo) / max(hi - lo, 1e-9)).astype(np.float32),
                     "ternary": np.full(T, tern, np.int64), "binary": np.full(T, int(not s), np.int64)}
        conf = rng.uniform(0.5, 1.0, T).astype(np.float32)
        if g is Granularity.CONTINUOUS:
            e = np.clip(ep.labels["continuous"] + rng.normal(0, label_noise, T), 0, 1).astype(np.float32)
            out.append((ep, Feedback(g, np.full(T, -1, np.int64), conf, e)))
            continue
        y = ep.labels[g.value].copy()
        flip = rng.random(T) < label_noise
        y[flip] = (y[flip] + rng.integers(1, g.n_classes, flip.sum())) % g.n_classes
        out.append((ep, Feedback(g, y, conf, None)))
    return out


def subset_demonstrations(demos: list, n_episodes: int, seed: int) -> list:
    """``demos.episodes``: ``n_episodes`` of the demonstrations drawn without replacement (0: all), in
    their order. Its own stream of the run's seed, so every arm of a seed gets the same episodes and the
    other streams are untouched (issue 36: how much the labels add as demonstrations get fewer)."""
    if n_episodes <= 0 or n_episodes >= len(demos):
        return list(demos)
    keep = np.sort(np.random.default_rng([int(seed), 31]).permutation(len(demos))[:n_episodes])
    return [demos[i] for i in keep]


def configured_demonstrations(demo_cfg, env_id: str, max_episode_steps: int, seed: int = 0) -> list[tuple[Episode, Feedback]]:
    """Demonstrations as configured by a :class:`~neuroloop_nodes.agent.config.DemoConfig`."""
    if demo_cfg.source == "none":
        return []
    if demo_cfg.source == "expert":
        return expert_demonstrations(demo_cfg.n_expert_episodes, demo_cfg.granularity, seed, env_id, max_episode_steps)
    if not demo_cfg.dataset_dir:
        raise ValueError("demos.source = dataset needs demos.dataset_dir")
    # lazy: data.loader loads pandas; importing this module does not
    from neuroloop_nodes.data.loader import dataset_fingerprint

    key = {"dataset_dir": str(Path(demo_cfg.dataset_dir).resolve()), "task": demo_cfg.task,
           "granularity": demo_cfg.granularity, "noise_tau": demo_cfg.noise_tau, "seed": seed,
           "dataset": dataset_fingerprint(demo_cfg.dataset_dir)}  # a regenerated dataset is not the cached one
    if demo_cfg.fitting != "crossfit":  # old caches (crossfit) keep their key
        key["fitting"] = demo_cfg.fitting
    if demo_cfg.normaliser != "none":
        key["normaliser"] = demo_cfg.normaliser
    if demo_cfg.decoder != "mlp":
        key["decoder"] = demo_cfg.decoder

    cache = Path(demo_cfg.cache_file) if demo_cfg.cache_file else None
    if cache is not None and cache.is_file():
        try:
            got, demos = load_pairs(cache)
        except PairsFileError as exc:  # e.g. a pickle cache of an earlier version: decoded again, not unpickled
            print(f"demos: {exc}; decoding again and replacing it", file=sys.stderr)
        else:
            if got != key:
                raise ValueError(f"{cache}: cached demonstrations were decoded with {got}, this run needs {key}")
            return demos
    # lazy: data.features loads pandas; importing this module does not
    from neuroloop_nodes.data.features import NormaliserSpec
    # lazy: decoders.crossfit loads sklearn and scipy; importing this module does not
    from neuroloop_nodes.decoders.crossfit import decode_demonstrations

    demos = decode_demonstrations(demo_cfg.dataset_dir, demo_cfg.task, demo_cfg.granularity,
                                  noise_tau=demo_cfg.noise_tau, seed=seed, fitting=demo_cfg.fitting,
                                  normaliser=NormaliserSpec(demo_cfg.normaliser), decoder=demo_cfg.decoder)
    if cache is not None:
        save_pairs(cache, demos, key)
    return demos
