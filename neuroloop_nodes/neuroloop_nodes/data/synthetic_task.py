"""Synthetic dataset, task side: real Fetch rollouts by the scripted expert (``cfg``: a ``data.synthetic.SyntheticConfig``).

Episodes rolled out in ``FetchPickAndPlace-v4`` by the scripted
expert (``sim.expert``). Passive (RW), ``passive_policy: mixed`` (the default,
the paper's description): a near-optimal policy forced to execute a mix of
optimal and suboptimal actions within every episode, about half each. Which
steps are forced is a two-state Markov chain (mistakes come in bursts of
about 4 steps, a wrong push rather than a one-step twitch) whose stationary
share follows a slow per-session level: logit-normal around the participant's
own share, drifting with a time constant of ``share_timescale_s`` across
episodes; a forced action is pulled towards a wrong direction by more the
worse the level. So outcomes spread continuously over episodes (no two
populations) and neighbouring episodes resemble each other, which is what a
haemodynamic response that lags by 5 s can follow. ``passive_policy: bimodal``
is generator v1 (whole episodes near-optimal or perturbed, in runs); with
``SyntheticConfig.v1()`` it reproduces the v1 dataset the early committed
results used, bit for bit. Active (RP): teleoperation-like control, i.e. a
slower, lagged, noisy version of the expert with per-participant skill, long
episodes, mostly suboptimal. Steps are paced at about 9.4 Hz with jitter and
pauses between episodes. Labels follow ``data.labels``.
"""

from __future__ import annotations

import numpy as np

from neuroloop_nodes.defaults import MISTAKE_STRENGTH
from neuroloop_nodes.sim.expert import action_deviations, expert_action
from neuroloop_nodes.sim.fetch import import_gymnasium_robotics


def make_env(max_steps: int):
    # gymnasium only where an env is built
    import gymnasium as gym

    gym.register_envs(import_gymnasium_robotics())  # without its Adroit notice
    return gym.make("FetchPickAndPlace-v4", max_episode_steps=max_steps)


def rollout(env, rng: np.random.Generator, seed: int, steps: int, mode: str, skill: float,
             level: np.ndarray | None = None, level_noise: float = 0.0,
             mistake_strength: float = MISTAKE_STRENGTH) -> dict:
    """One episode; mode 'good' | 'perturbed' (passive v1) | 'mixed' (passive; level = per-step
    share of forced suboptimal steps) | 'teleop' (active)."""
    o, _ = env.reset(seed=seed)
    forced = False
    states, ach, acts, opt, rews, succ = [o["observation"]], [o["achieved_goal"]], [], [], [], []
    goal = o["desired_goal"].copy()
    prev = np.zeros(4)
    ou = np.zeros(4)
    bad_dir = rng.uniform(-1, 1, 4)
    for t in range(steps):
        a_star = expert_action(o["observation"], goal).astype(np.float64)
        if mode == "good":
            a = a_star + rng.normal(0, 0.05, 4)
        elif mode == "mixed":
            # two-state chain: bursts of ~4 forced steps; stationary share = level[t]
            lv = float(level[t])
            forced = rng.random() < (0.75 if forced else min(1.0, 0.25 * lv / max(1.0 - lv, 1e-3)))
            if forced:
                if rng.random() < 0.25:
                    bad_dir = rng.uniform(-1, 1, 4)
                pull = min(1.0, mistake_strength * (0.4 + 0.5 * lv))  # the worse the level, the further off
                a = (1 - pull) * a_star + pull * bad_dir + rng.normal(0, 0.1, 4)
            else:
                a = a_star + rng.normal(0, 0.05 + level_noise * lv, 4)
        elif mode == "perturbed":
            # deliberate mistakes in bursts: push a wrong direction, or jitter
            if rng.random() < 0.15:
                bad_dir = rng.uniform(-1, 1, 4)
            a = 0.35 * a_star + 0.65 * bad_dir + rng.normal(0, 0.2, 4) if rng.random() < 0.7 else a_star
        else:  # teleop: lagged, slower, noisy copy of the expert
            ou = 0.8 * ou + rng.normal(0, 0.35 * (1.5 - skill), 4)
            target = skill * a_star
            a = 0.6 * prev + 0.4 * target + ou
            if rng.random() < 0.03:
                a[3] = -a[3]  # gripper slip of the operator
        a = np.clip(a, -1, 1)
        prev = a
        o, r, _, _, info = env.step(a.astype(np.float32))
        states.append(o["observation"])
        ach.append(o["achieved_goal"])
        acts.append(a.astype(np.float32))
        opt.append(a_star.astype(np.float32))
        rews.append(float(r))
        succ.append(bool(info["is_success"]))
    states = np.asarray(states, np.float64)
    acts = np.asarray(acts, np.float64)
    dev = action_deviations(acts, states[:-1], goal)
    return dict(seed=seed, states=states, ach=np.asarray(ach), goal=goal, acts=acts, opt=np.asarray(opt),
                rewards=np.asarray(rews), success=np.asarray(succ), dev=dev, mode=mode)


def session_rollouts(env, rng, cond: str, minutes: float, cfg, seed_base: int):
    """Episodes until the session's duration is filled; returns episodes and per-step task times (rel. s)."""
    steps = cfg.passive_episode_steps if cond == "RW" else cfg.active_episode_steps
    skill = float(rng.uniform(0.45, 0.9))
    eps, t = [], float(rng.uniform(3.0, 6.0))  # first step a few s after the fNIRS start
    mode = "good" if rng.random() < 0.5 else "perturbed"
    mixed = cond == "RW" and cfg.passive_policy == "mixed"
    if mixed:  # this participant's share, and the slow level's state (logit units)
        centre = np.log(cfg.suboptimal_share / (1 - cfg.suboptimal_share)) + rng.normal(0, cfg.participant_share_sd)
        z = rng.normal(0, cfg.share_sd)
    while t < minutes * 60.0:
        if cond == "RW" and not mixed:
            if rng.random() > 0.75:  # runs of episodes in one mode; stationary share 1/2
                mode = "perturbed" if mode == "good" else "good"
        dts = None
        level = None
        if mixed:
            dts = cfg.step_period_s * (1 + 0.05 * rng.standard_normal(steps + 1)).clip(0.5, 2.0)
            level = np.empty(steps)
            for k in range(steps):  # Ornstein-Uhlenbeck in logit space, exact over each step
                rho = np.exp(-dts[k + 1] / cfg.share_timescale_s)
                z = rho * z + np.sqrt(1 - rho * rho) * cfg.share_sd * rng.standard_normal()
                level[k] = 1.0 / (1.0 + np.exp(-(centre + z)))
        run_mode = ("mixed" if mixed else mode) if cond == "RW" else "teleop"
        ep = rollout(env, rng, seed_base + len(eps), steps, run_mode, skill, level, cfg.level_noise,
                      cfg.mistake_strength)
        if dts is None:
            dts = cfg.step_period_s * (1 + 0.05 * rng.standard_normal(steps + 1)).clip(0.5, 2.0)
        ep["times_rel"] = t + np.cumsum(dts) - dts[0]  # index 0 = reset
        pause = rng.uniform(1.0, 2.5)
        t = float(ep["times_rel"][-1] + pause)  # pause before the next reset
        if mixed:  # the level drifts on through the pause
            rho = np.exp(-pause / cfg.share_timescale_s)
            z = rho * z + np.sqrt(1 - rho * rho) * cfg.share_sd * rng.standard_normal()
            ep["level"] = level
        eps.append(ep)
    return eps
