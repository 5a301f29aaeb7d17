# The signal preset (issue "The neural signal earns its place"; docs/results/signal/README.md): the
# strongest Baseline an update-rate sweep finds on the default data, and the neural method measured
# against it with the controls that isolate what the labels carry. Passive task, binary labels, the
# calibrated shrinkage-LDA decoder, every run to 0.9 eval success (evaluated every 5k env steps).
#   python -m neuroloop_nodes.experiments.sweep_cli run --preset signal
# The committed study ran each trial with docs/results/signal/run.sh (the same settings; its
# demonstrations decoded once per seed where this preset decodes once, decode_seed 0).
# Cost: 12 schedule trials + 16 method trials; at 0.1 updates per env step about 10-16 min per
# trial per core (AMD EPYC), at 0.01 about 25 min: roughly 7 CPU-hours, 3.5 h with 2 workers.
name: signal
description: >
  Baseline at 0.01, 0.05, 0.1 and 0.2 gradient steps per env step (3 seeds each, 5 at the tuned
  0.1), and condition bc (decoded labels weight a Q-filtered behaviour-cloning term on the
  demonstrations) at the tuned schedule with decoded (5 seeds), shuffled, constant and oracle labels
  (3 seeds each); passive task, binary granularity, calibrated LDA, each run to 0.9.
seeds: [1, 2, 3, 4, 5]
base:
  profile: neuroloop
  total_steps: 400000
  torch_threads: 1
  checkpoint_every_steps: 100000
  schedule: {unit: episodes, every: 2, gradient_steps: 10}
  eval: {every_steps: 5000, n_episodes: 25, stop_at_success: 0.9}
  demos: {fitting: calibrated, decoder: lda}
dataset:
  synthetic: {n_passive: 15, n_active: 13, seed: 0}
decode_seed: 0
defaults: {granularity: binary, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  utd_0.01:
    condition: baseline
    seeds: [1, 2, 3]
    set: {schedule.every: 20, total_steps: 1200000}
  utd_0.05:
    condition: baseline
    seeds: [1, 2, 3]
    set: {schedule.every: 4, total_steps: 600000}
  utd_0.2:
    condition: baseline
    seeds: [1, 2, 3]
    set: {schedule.every: 1}
  tuned:  # 0.1 gradient steps per env step; the committed utd.csv's tuned schedule by CPU time is 0.05 (0.1 by the noisier session clock), so the README measured the method at both
    condition: [baseline, bc]
  controls:
    condition: bc
    labels: [shuffled, constant, oracle]
    seeds: [1, 2, 3]
