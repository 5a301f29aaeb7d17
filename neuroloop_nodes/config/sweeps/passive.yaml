# Medium preset: the paper's headline comparison on the passive task, at the paper's settings
# (networks, batch, the paper's update schedule, evaluation), cut to 1 M env steps and 3 seeds:
# long enough for Baseline to pass 0.5 success in the paper (~500k steps), short enough for one
# machine overnight.  python -m neuroloop_nodes.experiments.sweep_cli cost --preset passive --measure
name: passive
description: >
  Passive task, all six conditions, ternary and continuous decoders, 3 seeds, 1 M env steps per trial
  (paper schedule), plus a replicated Baseline for the noise floor. Overnight on a 2-core machine.
seeds: 3
base:
  total_steps: 1000000
  torch_threads: 1
  checkpoint_every_steps: 100000
  schedule: {unit: episodes, every: 20, gradient_steps: 10}
  eval: {every_steps: 10000, n_episodes: 25}
dataset:
  synthetic: {n_passive: 15, n_active: 13, seed: 0}
decode_seed: 0
defaults: {granularity: ternary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  main:
    condition: [none, baseline, prioritization, reward, q_augmentation, all]
    granularity: [ternary, continuous]
noise_floor: {condition: baseline, replicates: 1, seed_offset: 1000}
