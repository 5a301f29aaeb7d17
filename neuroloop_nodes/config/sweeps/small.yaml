# Small preset: the whole pipeline end to end on a 2-core machine in about 20 minutes.
# Synthetic data, 3 seeds, a 20k-step budget: a smoke-scale study, not the paper's.
#   python -m neuroloop_nodes.experiments.sweep_cli run --preset small --report-dir docs/results/small
name: small
description: >
  Smoke-scale study on SYNTHETIC data (3 seeds, 20k env steps per trial, small networks, HER schedule):
  pure online, Baseline, Q-Augmentation and All (ternary) on the passive and pooled tasks, a two-point
  noise and finetune-threshold ablation, and a replicated Baseline for the noise floor.
seeds: [0, 1, 2]
base:
  total_steps: 20000
  torch_threads: 1
  checkpoint_every_steps: 5000
  ddpg: {actor_hidden: [64, 64, 64], critic_hidden: [64, 64, 64], batch_size: 128}
  schedule: {unit: steps, every: 100, gradient_steps: 20}
  replay: {capacity: 100000, beta_anneal_updates: 4000}
  eval: {every_steps: 2000, n_episodes: 10}
dataset:
  # 4 + 4 simulated participants, 1.5-2 min each (the active task alone has too few successful
  # episodes at this size for leave-one-participant-out ternary decoders, so small uses passive + pooled)
  synthetic: {n_passive: 4, n_active: 4, session_minutes_min: 1.5, session_minutes_max: 2.0,
              active_episode_steps: 60, seed: 0}
decode_seed: 0
defaults: {granularity: ternary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  main: {condition: [none, baseline, q_augmentation, all], task: [passive, pooled]}
  noise: {condition: q_augmentation, noise_tau: [0.0, 0.3]}
  finetune: {condition: [baseline, q_augmentation], finetune_threshold: [0.0, 0.1]}
noise_floor: {condition: baseline, task: passive, replicates: 1, seed_offset: 1000}
