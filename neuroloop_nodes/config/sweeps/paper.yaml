# The full NEURO-LOOP study (Santaniello et al.) plus the controls the paper lacked, at the paper's
# settings: DDPG + HER + PER, actor 3x256 / critic 3x512, batch 256, the paper's update schedule
# (10 gradient steps every 20 episodes), ~4.3 M env steps per trial, evaluation every 10k steps on
# 25 fixed episodes, 5 seeds.
#   python -m neuroloop_nodes.experiments.sweep_cli cost --preset paper --measure     # projected cost
#   python -m neuroloop_nodes.experiments.sweep_cli run --preset paper --ray auto      # on a Ray cluster
# With the real fNIRS2RL data, replace `dataset:` by  dataset: {dir: /path/to/fNIRS2RL}
name: paper
description: >
  Full study: 6 conditions x 3 granularities x 3 interaction tasks (main), decoder-noise ablation,
  finetune-threshold ablation, beta ablation, label controls (oracle, shuffled, inverted, constant),
  and a replicated Baseline per task for the run-to-run noise floor; 5 seeds, ~4.3 M env steps each.
seeds: 5
base:
  total_steps: 4300000
  torch_threads: 1
  checkpoint_every_steps: 200000
  schedule: {unit: episodes, every: 20, gradient_steps: 10}
  eval: {every_steps: 10000, n_episodes: 25}
dataset:
  synthetic: {n_passive: 15, n_active: 13, seed: 0}   # the full-size synthetic set (28 simulated participants)
decode_seed: 0
defaults: {granularity: ternary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  main:
    condition: [none, baseline, prioritization, reward, q_augmentation, all]
    granularity: [binary, ternary, continuous]
    task: [passive, active, pooled]
  noise:
    condition: [q_augmentation, all]
    task: [passive, active]
    noise_tau: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
  finetune:
    condition: [baseline, q_augmentation, all]
    finetune_threshold: [0.0, 0.2, 0.4, 0.6, 0.8]
  beta:
    condition: [q_augmentation, all]
    beta: [0.25, 0.5, 1.0, 2.0]
  controls:
    condition: [q_augmentation, all]
    task: [passive, active]
    labels: [decoded, oracle, shuffled, inverted, constant]
noise_floor:
  condition: baseline
  task: [passive, active, pooled]
  replicates: 1
  seed_offset: 1000
