# The effect preset (issue "The effect, shown"): does neural feedback speed up learning, and is it the
# information in the signal that does it? Passive task, paper settings and schedule, binary labels,
# the reference profile's definitions of the Q bonus (see docs/results/parity/README.md for why),
# long enough for Baseline to pass 0.9 success (about 930k env steps on the synthetic set).
#   python -m neuroloop_nodes.experiments.cli run --preset effect --report-dir docs/results/effect
# Cost: 18 trials x 1.1M env steps; about 80 min per trial on one core of the 2-core developer
# machine (230 env steps/s at this schedule), so about 12 h with 2 workers; use --ray on a cluster.
name: effect
description: >
  Baseline, Q-Augmentation with decoded (cross-fitted decoder), oracle and shuffled labels, All, and
  pure online (none); passive task, binary granularity, paper schedule, 1.1 M env steps, 5 seeds for
  Baseline and decoded Q-Augmentation, 2 for the controls.
seeds: [0, 1, 2, 3, 4]
base:
  profile: reference
  total_steps: 1100000
  torch_threads: 1
  checkpoint_every_steps: 100000
  schedule: {unit: episodes, every: 20, gradient_steps: 10}
  eval: {every_steps: 10000, n_episodes: 25}
dataset:
  synthetic: {n_passive: 15, n_active: 13, seed: 0}
decode_seed: 0
defaults: {granularity: binary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  main:
    condition: [baseline, q_augmentation]
  controls:
    condition: q_augmentation
    labels: [oracle, shuffled]
    seeds: [0, 1]
  others:
    condition: [all, none]
    seeds: [0, 1]
