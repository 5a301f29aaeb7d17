# The labels as replay priorities (issue 36 item 6): the online steps' centred bonus raises the replay
# priority of the steps judged better than the robot's usual and lowers the others' (p' = p + b, floored;
# agent/augmentation.py augment_priority). Priorities change which transitions are sampled, not the
# targets, so a bonus whose mean is matched cannot bias the critic the way a Q-target bonus does; oracle
# first (a use whose ceiling does not beat its no-information control has nothing for a decoder to pass
# on). Every other part of a trial is signal_matched's (mean-matched online centring, 0.1 gradient steps
# per env step).
#   ./nl sweep run --preset signal_priority --workers 2 --only oracle
name: signal_priority
description: >
  The mean-matched online feedback of the causal participant 005 as replay priorities: oracle, decoded
  and constant_matched at 0.1 gradient steps per env step; each to 0.9.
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
  priority_u0.1:
    condition: prioritization
    labels: constant
    online_feedback: [oracle, decoded, constant_matched]
    set: {augmentation.centre: true, augmentation.online_centring: online}
