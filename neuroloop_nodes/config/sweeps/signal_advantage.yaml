# A use of the labels whose information can act with the mean matched (issue 36 item 6;
# docs/results/signal/advantage/): the centred online Q bonus of signal_matched becomes an advantage
# weight on cloning the robot's own online actions the participant judged better than usual
# (augmentation.condition: advantage_bc; Q-filtered, no Q-target change), against the same weights on
# random online steps (shuffled_online: the same amount of cloning, no step information) and the ceiling
# of perfect labels. The Baseline is signal_matched's baseline_u0.1 (same base, same CPU, paired by seed).
#   ./nl sweep run --preset signal_advantage --workers 2
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_advantage/trials \
#       --runs docs/results/signal/matched/runs --out docs/results/signal/advantage
# Cost: each trial to 0.9 (about 75k-150k env steps); on a 2-core Zen 2 EPYC 8-15 min per trial per core.
name: signal_advantage
description: >
  Advantage-weighted cloning of the robot's own online actions by the centred decoded bonus of the causal
  participant 005, against the same weights shuffled among online steps and oracle weights, at 0.1
  gradient steps per env step; each to 0.9.
seeds: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
tensorboard: off
base:
  total_steps: 300000
  torch_threads: 1
  schedule: {unit: episodes, every: 2, gradient_steps: 10}
  eval: {every_steps: 5000, stop_at_success: 0.9}
  demos: {fitting: calibrated, decoder: lda}
  augmentation: {online_centre: true}
dataset:
  synthetic: {response: causal}
closed_loop: {participant: "005", participant_model: causal, credit: response}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  advantage_u0.1:
    condition: advantage_bc
    labels: constant
    online_feedback: [decoded, shuffled_online, oracle]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online}
