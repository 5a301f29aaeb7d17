# Section 5 of the signal study (docs/results/signal/README.md): the neural signal as online feedback
# about the robot's own actions, against the tuned Baseline, with the controls that isolate what the
# labels carry. The closed loop of loop/inprocess.py in each trial: generator v3's causal participant
# 005 watches every online episode, a per-participant calibrated-LDA bundle decodes the continuous
# action error of their windows, and each window credits the steps it reacts to (response credit).
#   ./nl sweep run --preset signal_online --workers 2
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_online/trials
# The committed runs were made one by one with docs/results/live/run.sh (GRANULARITY=continuous
# PARTICIPANT=005, the same settings; there each run decoded its own demonstrations, here the sweep
# decodes them once; with the demonstrations' bonus held at 0, labels constant and centred, that
# decoding changes nothing the learner sees).
# Arms: the tuned Baseline (0.05 gradient steps per env step: docs/results/signal/utd.csv, the shortest
# median CPU time to 0.9), and Q-Augmentation whose demonstrations carry no bonus (constant labels,
# centred: exactly 0) and whose online episodes get the decoded, shuffled or constant error, centred
# by its running mean.
# Cost: 4 arms x 14 seeds, each to 0.9 (about 130k-145k env steps): 5-10 min per trial per core on the
# 2-core AMD EPYC with AVX-512 + BF16 of the committed runs, about 5 h with 2 workers; the utd_*
# studies (the Baseline's update-rate sweep, added for the AVX2 replicate) about 1 h more on a Zen 3.
name: signal_online
description: >
  Online feedback from the causal participant 005 (decoded, shuffled and constant continuous error,
  centred) on Q-Augmentation at the tuned schedule, against the tuned Baseline; 14 seeds, each to 0.9.
seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
base:
  total_steps: 300000
  torch_threads: 1
  schedule: {unit: episodes, every: 4, gradient_steps: 10}
  eval: {every_steps: 5000, stop_at_success: 0.9}
  demos: {fitting: calibrated, decoder: lda}
  augmentation: {online_centre: true}
dataset:
  synthetic: {response: causal}  # generator v3 (the causal participant needs its physiology)
closed_loop: {participant: "005", participant_model: causal, credit: response}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  tuned_baseline:
    condition: baseline
  online:
    condition: q_augmentation
    labels: constant
    online_feedback: [decoded, shuffled, constant]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true}
  # The update-rate sweep of the Baseline on the replicate's CPU (docs/results/signal/replicate_avx2):
  # 0.05 is tuned_baseline above; 0.1, 0.2 and 0.01 gradient steps per env step here.
  utd_0.1:
    condition: baseline
    seeds: [2, 3, 4, 5]
    set: {schedule.every: 2}
  utd_0.2:
    condition: baseline
    seeds: [2, 3, 4]
    set: {schedule.every: 1}
  utd_0.01:
    condition: baseline
    seeds: [2, 3, 4]
    set: {schedule.every: 20, total_steps: 1200000}
