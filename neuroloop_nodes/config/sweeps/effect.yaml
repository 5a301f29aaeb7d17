# The effect preset (issue "The effect, shown"): does neural feedback speed up learning, and is it the
# information in the signal that does it? Passive task, paper settings and schedule, binary labels,
# our learner's defaults (profile neuroloop) and the calibrated shrinkage-LDA decoder, as the measured
# runs on the default data (docs/results/effect/README.md, generator v2); profile: reference and
# demos.fitting: crossfit give the generator-v1 study's definitions (docs/results/effect/generator_v1).
#   python -m neuroloop_nodes.experiments.sweep_cli run --preset effect --report-dir docs/results/effect/full
# Cost: 18 trials x 1.1M env steps; at 130-230 env steps/s per core on the 2-core developer machine,
# 80-140 min per trial, so 12-21 h with 2 workers; use --ray on a cluster.
name: effect
description: >
  Baseline, Q-Augmentation with decoded (calibrated LDA decoder), oracle and shuffled labels, All, and
  pure online (none); passive task, binary granularity, paper schedule, 1.1 M env steps, 5 seeds for
  Baseline and decoded Q-Augmentation, 2 for the controls.
seeds: [0, 1, 2, 3, 4]
base:
  profile: neuroloop
  total_steps: 1100000
  torch_threads: 1
  checkpoint_every_steps: 100000
  schedule: {unit: episodes, every: 20, gradient_steps: 10}
  eval: {every_steps: 10000, n_episodes: 25}
  demos: {fitting: calibrated, decoder: lda}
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
