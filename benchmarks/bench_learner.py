"""Learner throughput vs stable-baselines3 DDPG + HerReplayBuffer, side by side in one process.

    python benchmarks/bench_learner.py [--steps-her 3000] [--steps-paper 6000] [--threads 0] [--json OUT]

Both learners train on FetchPickAndPlace-v4 with identical settings: actor
and critic 3x256, batch 256, Adam 1e-3, gamma 0.98, tau 0.05, HER future
k = 4, one env, Gaussian action noise 0.2, and the same update-to-data ratio:
  her    40 gradient steps per 100 env steps (HER paper)
  paper  10 gradient steps per 20 episodes = per 1000 env steps (Santaniello et al.)
Ours is timed in fp32 (the default), sequential (the default loop: collect,
then update) and with ``schedule.overlap`` (the due update cycles train in a
second thread while the next cycle's episodes are collected with the frozen
policy; same number of updates per env step), with overlap and two envs collecting
that cycle in parallel threads (``schedule.collectors: 2``; MuJoCo releases the GIL in
mj_step), and in bf16 (``ddpg.precision =
bf16``) only where the CPU multiplies bfloat16 natively (AMX / AVX512-BF16,
agent/cpu.py; what ``precision: auto`` picks), unless --bf16-anyway. SB3 runs
fp32, sequential.
Throughput = env steps per second of wall time, gradient updates included,
after a warm-up (the buffer holds data, the first cycles are done). Ours runs
with its defaults otherwise (prioritised replay on, one soft target update per
cycle as in the HER paper; SB3 does one per gradient step, its design).

Also printed: one PER sample + priority update for a batch of 256 from a full
1M-transition buffer, and the raw sim's env steps per second (random actions;
through our FetchEnv and through gymnasium.make with its wrappers), which
bound every learner's throughput.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "neuroloop_nodes"))

ENV_ID = "FetchPickAndPlace-v4"
HIDDEN = [256, 256, 256]
SCHEDULES = {"her": dict(unit="steps", every=100, gradient_steps=40),
             "paper": dict(unit="episodes", every=20, gradient_steps=10)}


def bench_ours(schedule: str, steps: int, warmup: int, seed: int = 0, precision: str = "fp32",
               overlap: bool = False, collectors: int = 1) -> dict:
    from concurrent.futures import ThreadPoolExecutor

    from neuroloop_nodes.agent.config import LearnerConfig
    from neuroloop_nodes.agent.learner import EnvSpec, Learner
    from neuroloop_nodes.sim.fetch import make_env

    cfg = LearnerConfig.from_dict(dict(
        env_id=ENV_ID, seed=seed,
        ddpg=dict(actor_hidden=HIDDEN, critic_hidden=HIDDEN, batch_size=256, precision=precision),
        schedule=dict(SCHEDULES[schedule], overlap=overlap, collectors=collectors), replay=dict(capacity=1_000_000),
        augmentation=dict(condition="none")))
    envs = [make_env(ENV_ID) for _ in range(collectors)]
    env = envs[0]
    L = Learner(cfg, EnvSpec.from_env(env))
    for k, e in enumerate(envs):
        e.reset(seed=seed + k)
    pool = ThreadPoolExecutor(1)
    collect = ThreadPoolExecutor(collectors)
    per_cycle = L.schedule.episodes_per_cycle(cfg.max_episode_steps)

    def iteration():
        if not overlap:  # sequential: the trainer's default loop
            L.add_episode(env.rollout(L.policy(True)))
            L.maybe_update()
            return
        # pipelined: what Trainer._pipelined_cycle does
        due = L.due_cycles()
        policy = L.snapshot_policy(True)
        if collectors > 1:  # as Trainer._collect_parallel (which keeps episode order)
            policies = [L.agent.frozen_policy(np.random.default_rng(s)) for s in L.rng.integers(0, 2**63, collectors)]
        fut = pool.submit(L.run_cycles, due) if due else None
        if collectors > 1:
            parts = [collect.submit(lambda k: [envs[k].rollout(policies[k]) for _ in range(k, per_cycle, collectors)], k)
                     for k in range(collectors)]
            eps = [ep for f in parts for ep in f.result()]
        else:
            eps = [env.rollout(policy) for _ in range(per_cycle)]
        if fut is not None:
            fut.result()
        for ep in eps:
            L.add_episode(ep)

    while L.env_steps < warmup:
        iteration()
    s0, u0, t0 = L.env_steps, L.updates, time.perf_counter()
    while L.env_steps - s0 < steps:
        iteration()
    dt = time.perf_counter() - t0
    pool.shutdown()
    collect.shutdown()
    return {"steps": L.env_steps - s0, "updates": L.updates - u0, "seconds": dt, "steps_per_s": (L.env_steps - s0) / dt}


def bench_sb3(schedule: str, steps: int, warmup: int, seed: int = 0) -> dict:
    import gymnasium
    import gymnasium_robotics
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    gymnasium.register_envs(gymnasium_robotics)
    env = gymnasium.make(ENV_ID, max_episode_steps=50)
    train_freq = (100, "step") if schedule == "her" else (20, "episode")
    grad = SCHEDULES[schedule]["gradient_steps"]
    model = DDPG("MultiInputPolicy", env, learning_rate=1e-3, buffer_size=1_000_000, learning_starts=100,
                 batch_size=256, tau=0.05, gamma=0.98, train_freq=train_freq, gradient_steps=grad,
                 action_noise=NormalActionNoise(np.zeros(4), 0.2 * np.ones(4)),
                 replay_buffer_class=HerReplayBuffer,
                 replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                 policy_kwargs=dict(net_arch=HIDDEN), seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=warmup)
    n0 = model.num_timesteps
    u0 = model._n_updates
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    n = model.num_timesteps - n0
    return {"steps": n, "updates": model._n_updates - u0, "seconds": dt, "steps_per_s": n / dt}


def bench_per(batch: int = 256, capacity: int = 1_000_000, iters: int = 300) -> dict:
    """One PER sample + priority update from a full buffer: the compiled sum tree (the default) and the
    numpy one, interleaved on the same buffer; cpprb's C++ PrioritizedReplayBuffer too if installed."""
    from neuroloop_nodes.agent import sumtree
    from neuroloop_nodes.agent.config import AugmentationConfig, ReplayConfig
    from neuroloop_nodes.agent.replay import HerReplayBuffer, buffer_options
    from neuroloop_nodes.types import Episode

    def reward(ag, g):
        return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)

    rng = np.random.default_rng(0)
    buf = HerReplayBuffer(capacity, 50, 25, 3, 4, reward, **buffer_options(
        ReplayConfig(), AugmentationConfig(), prioritized=True, keep_demonstrations=False, q_bonus_on_relabelled=False))
    t0 = time.perf_counter()
    ep = Episode(obs=rng.normal(size=(51, 25)).astype(np.float32), achieved_goal=rng.normal(size=(51, 3)).astype(np.float32),
                 desired_goal=np.zeros(3, np.float32), actions=rng.uniform(-1, 1, (50, 4)).astype(np.float32),
                 rewards=-np.ones(50, np.float32), successes=np.zeros(50, bool))
    for _ in range(buf.n_slots):
        buf.add_episode(ep)
    fill_s = time.perf_counter() - t0
    compiled = sumtree.compiled_kernels()
    variants = {"compiled": compiled, "numpy": None} if compiled is not None else {"numpy": None}
    times = {k: ([], []) for k in variants}
    for _ in range(20):
        b = buf.sample(batch, rng, 0.5)
        buf.update_priorities(b.index, rng.random(batch))
    block = 25  # interleaved in blocks, not call by call: the numpy code's sweeps would evict the tree's
    # hot upper levels before every compiled call, which no training loop does (the median is a warm call)
    try:
        for i in range(0, iters, block):
            for name, kern in variants.items():
                sumtree._KERNELS[:] = [kern]
                for _ in range(block):
                    t0 = time.perf_counter()
                    b = buf.sample(batch, rng, 0.5)
                    t1 = time.perf_counter()
                    buf.update_priorities(b.index, rng.random(batch))
                    t2 = time.perf_counter()
                    times[name][0].append(t1 - t0)
                    times[name][1].append(t2 - t1)
    finally:
        sumtree._KERNELS[:] = [compiled]
    res = {"transitions": buf.n_transitions, "buffer_MiB": buf.nbytes / 2**20, "fill_s": fill_s}
    for name, (ts, tu) in times.items():
        res[f"{name}_sample_ms"] = 1e3 * float(np.median(ts))
        res[f"{name}_update_ms"] = 1e3 * float(np.median(tu))
        res[f"{name}_sample_plus_update_ms"] = 1e3 * float(np.median(np.add(ts, tu)))
    res["sample_plus_update_ms"] = res[f"{next(iter(variants))}_sample_plus_update_ms"]
    try:  # the well-kept C++ option, priorities only (it owns its storage, so HER would need a copy)
        import cpprb

        rb = cpprb.PrioritizedReplayBuffer(capacity, {"i": {"dtype": np.int64}}, alpha=1.0)
        rb.add(i=np.arange(capacity), priorities=rng.random(capacity))
        ts = []
        for _ in range(iters):
            t0 = time.perf_counter()
            s = rb.sample(batch, beta=0.5)
            rb.update_priorities(s["indexes"], rng.random(batch))
            ts.append(time.perf_counter() - t0)
        res["cpprb_tree_only_sample_plus_update_ms"] = 1e3 * float(np.median(ts))
    except ImportError:
        pass
    return res


def bench_update(batch: int = 256, iters: int = 60) -> dict:
    """One DDPG gradient step (critic + actor) at the benchmark's networks, against this core's matmul
    rate: how close to compute-bound the update is (its FLOPs counted from the layer shapes)."""
    from neuroloop_nodes.agent.config import AugmentationConfig, DDPGConfig
    from neuroloop_nodes.agent.ddpg import DDPG
    from neuroloop_nodes.agent.replay import Batch

    obs, goal, act = 25, 3, 4
    agent = DDPG(obs, goal, act, 1.0, DDPGConfig.from_dict(dict(actor_hidden=HIDDEN, critic_hidden=HIDDEN,
                                                                 batch_size=batch)),
                 AugmentationConfig.from_dict(dict(condition="baseline")))
    r = np.random.default_rng(0)
    f32 = np.float32
    b = Batch(obs=r.normal(size=(batch, obs)).astype(f32), goal=r.normal(size=(batch, goal)).astype(f32),
              action=r.uniform(-1, 1, (batch, act)).astype(f32), reward=-np.ones(batch, f32),
              next_obs=r.normal(size=(batch, obs)).astype(f32), weight=np.ones(batch, f32), index=np.arange(batch),
              relabelled=np.zeros(batch, bool), q_bonus=np.zeros(batch, f32), q_mask=np.zeros(batch, bool),
              next_goal_reached=np.zeros(batch, bool))
    for _ in range(10):
        agent.update(b)
    ts = []
    for _ in range(iters):
        t0 = time.perf_counter()
        agent.update(b)
        ts.append(time.perf_counter() - t0)
    upd = float(np.median(ts))

    def flops(sizes):
        return sum(2 * batch * i * o for i, o in zip(sizes[:-1], sizes[1:]))

    fa, fc = flops([obs + goal, *HIDDEN, act]), flops([obs + goal + act, *HIDDEN, 1])
    # target: actor + critic forward; critic step: forward + backward (2x); actor step: actor and
    # critic forward, backward through both (input gradients of the critic, weight gradients of the actor)
    total = (fa + fc) + 3 * fc + (fa + fc) + (2 * fc + 2 * fa)
    peak = _matmul_gflops(batch, HIDDEN[0], HIDDEN[0])
    return {"update_ms": 1e3 * upd, "mflop_per_update": total / 1e6, "update_gflops": total / upd / 1e9,
            "matmul_gflops": peak, "fraction_of_matmul_rate": total / upd / 1e9 / peak,
            **update_breakdown(agent, b, total, peak, [obs + goal, obs + goal + act, *HIDDEN], [act, 1], batch)}


MATMUL_OPS = ("aten::mm", "aten::addmm", "aten::bmm")


def _matmul_gflops(m: int, k: int, n: int, iters: int = 500) -> float:
    """One thread's rate for an (m x k) @ (k x n) product, after a warm-up."""
    x, w = torch.randn(m, k), torch.randn(k, n)
    for _ in range(20):
        x @ w
    t0 = time.perf_counter()
    for _ in range(iters):
        x @ w
    return 2 * m * k * n / ((time.perf_counter() - t0) / iters) / 1e9


def update_breakdown(agent, b, flop: float, peak: float, ins: list[int], outs: list[int], batch: int) -> dict:
    """Why the update is below the matmul rate: the share of its time in matmul kernels (torch.profiler),
    the rate those kernels reach inside it, and the rate of each layer shape alone (a narrow input or
    output layer multiplies far below the 256x256 rate)."""
    from torch.profiler import ProfilerActivity, profile

    n = 20
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n):
            agent.update(b)
    ev = prof.key_averages()
    total_us = sum(e.self_cpu_time_total for e in ev)
    mm_us = sum(e.self_cpu_time_total for e in ev if e.key in MATMUL_OPS)
    top = sorted(((e.key, e.self_cpu_time_total / total_us) for e in ev), key=lambda kv: -kv[1])[:8]
    h = HIDDEN[0]
    shapes = {f"{i}->{h}": (batch, i, h) for i in ins} | {f"{h}->{h}": (batch, h, h)} | \
             {f"{h}->{o}": (batch, h, o) for o in outs}
    rates = {name: _matmul_gflops(*shape) / peak for name, shape in shapes.items()}
    return {"matmul_share_of_update": mm_us / total_us,
            "matmul_fraction_inside_update": flop * n / (mm_us / 1e6) / 1e9 / peak,
            "top_ops_share": dict(top), "layer_shape_fraction_of_matmul_rate": rates}


def bench_sim(steps: int = 3000) -> dict:
    import gymnasium
    import gymnasium_robotics

    from neuroloop_nodes.sim.fetch import make_env

    out = {}
    env = make_env(ENV_ID)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(steps):
        *_, trunc = env.step(acts[i])
        if trunc:
            env.reset()
    out["fetchenv_steps_per_s"] = steps / (time.perf_counter() - t0)
    gymnasium.register_envs(gymnasium_robotics)
    genv = gymnasium.make(ENV_ID, max_episode_steps=50)
    genv.reset(seed=0)
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, term, trunc, _ = genv.step(acts[i])
        if term or trunc:
            genv.reset()
    out["gymnasium_make_steps_per_s"] = steps / (time.perf_counter() - t0)
    import mujoco

    class TimedMujoco:  # times mj_step inside FetchEnv.step: the physics share of the same episodes
        def __init__(self, mj):
            self.mj, self.seconds = mj, 0.0

        def mj_step(self, *args, **kw):
            t = time.perf_counter()
            self.mj.mj_step(*args, **kw)
            self.seconds += time.perf_counter() - t

        def __getattr__(self, name):
            return getattr(self.mj, name)

    env._mj = timed = TimedMujoco(mujoco)
    env.reset(seed=0)
    for i in range(steps):
        *_, trunc = env.step(acts[i])
        if trunc:
            env.reset()
    dt = timed.seconds
    out["physics_only_steps_per_s"] = steps / dt
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps-her", type=int, default=3000, help="timed env steps at the HER schedule")
    p.add_argument("--steps-paper", type=int, default=6000, help="timed env steps at the paper's schedule")
    p.add_argument("--warmup", type=int, default=1000)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch default)")
    p.add_argument("--skip-sb3", action="store_true")
    p.add_argument("--json", help="write the results here too")
    p.add_argument("--bf16-anyway", action="store_true", help="time bf16 even where it is emulated")
    a = p.parse_args(argv)
    torch.set_flush_denormal(True)
    if a.threads:
        torch.set_num_threads(a.threads)
    from machine import describe, machine_info, write_json

    res = {"machine": machine_info(), "torch_threads": torch.get_num_threads(), "net": HIDDEN, "batch": 256}
    print(describe(res["machine"]), flush=True)
    print(f"torch {torch.__version__}, {res['torch_threads']} threads, actor/critic {HIDDEN}, batch 256", flush=True)
    res["sim"] = bench_sim()
    print("raw sim:", json.dumps({k: round(v) for k, v in res["sim"].items()}), flush=True)
    res["update"] = bench_update()
    u = res["update"]
    print(f"one update (3x{HIDDEN[0]}, batch 256): {u['update_ms']:.1f} ms = {u['update_gflops']:.1f} GFLOP/s, "
          f"{100 * u['fraction_of_matmul_rate']:.0f} % of this core's {HIDDEN[0]}x{HIDDEN[0]} matmul rate "
          f"({u['matmul_gflops']:.1f} GFLOP/s)", flush=True)
    print(f"  why: {100 * u['matmul_share_of_update']:.0f} % of the update's op time is in matmul kernels, which run "
          f"at {100 * u['matmul_fraction_inside_update']:.0f} % of the 256x256 rate inside it; the rest is "
          + ", ".join(f"{k.replace('aten::', '')} {100 * v:.1f} %" for k, v in u["top_ops_share"].items()
                      if k not in MATMUL_OPS)
          + "; each layer shape alone: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in
                                                    u["layer_shape_fraction_of_matmul_rate"].items()), flush=True)
    res["per"] = bench_per()
    print("PER 1M, batch 256:", json.dumps({k: round(v, 3) for k, v in res["per"].items()}), flush=True)
    from neuroloop_nodes.agent.cpu import bf16_problem

    why = bf16_problem()
    variants = [("fp32", False, 1), ("fp32", True, 1), ("fp32", True, 2)]
    if why and not a.bf16_anyway:
        print(f"bf16 variants skipped: {why} (--bf16-anyway times them)", flush=True)
        res["bf16_skipped"] = why
    else:
        variants += [("bf16", False, 1), ("bf16", True, 1)]
    res["precision_auto"] = "fp32" if why else "bf16"
    for sched, steps in (("her", a.steps_her), ("paper", a.steps_paper)):
        row = {}
        if not a.skip_sb3:
            sb3 = bench_sb3(sched, steps, a.warmup)
            print(f"[{sched}] sb3 fp32                : {sb3['steps_per_s']:7.1f} env steps/s ({sb3['updates']} updates in {sb3['seconds']:.1f} s)", flush=True)
            row["sb3"] = sb3
        for prec, overlap, collectors in variants:
            name = f"{prec}{'+overlap' if overlap else ''}{f'+{collectors}envs' if collectors > 1 else ''}"
            ours = bench_ours(sched, steps, a.warmup, precision=prec, overlap=overlap, collectors=collectors)
            row[f"ours_{name}"] = ours
            msg = (f"[{sched}] ours {name:19s}: {ours['steps_per_s']:7.1f} env steps/s "
                   f"({ours['updates']} updates in {ours['seconds']:.1f} s)")
            if "sb3" in row:
                row[f"speedup_{name}"] = ours["steps_per_s"] / row["sb3"]["steps_per_s"]
                msg += f"  -> {row[f'speedup_{name}']:.2f}x SB3"
            print(msg, flush=True)
        res[sched] = row
    write_json(a.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
