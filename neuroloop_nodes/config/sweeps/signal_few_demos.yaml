# What the labels add when the demonstrations are few (issue 36 item 6). With all 519 of the dataset's
# demonstrated episodes no use of the labels beat the Baseline, perfect labels included
# (docs/results/signal/label_model/); with none, perfect labels lifted success at 150k from 0.03 to 0.29
# (docs/results/signal/no_demos/). Between the two: every arm, the Baseline included, injects the same
# seeded draw of 50 demonstrated episodes (demos.episodes, agent/demos.py subset_demonstrations), and the
# centred online Q bonus on kept goals (the matched rule of signal_matched, mean 0) uses perfect, decoded
# or shuffled-among-online-steps verdicts of the causal participant 005.
#   ./nl sweep run --preset signal_few_demos --workers 2
#   .venv/bin/python docs/results/signal/no_demos/make.py --runs runs/sweeps/signal_few_demos/trials \
#       --out docs/results/signal/few_demos
# Cost: up to 150,000 env steps per trial (it stops at 0.9); on a 2-core Zen 2 EPYC about 17 min per trial per core.
name: signal_few_demos
description: >
  Fifty demonstrated episodes for every arm: the causal participant 005's centred verdicts on the robot's
  online actions, perfect, decoded or shuffled among online steps, as a Q bonus, against the Baseline with
  the same demonstrations, at 0.1 gradient steps per env step, up to 150,000 env steps each.
seeds: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
tensorboard: off
base:
  total_steps: 150000
  torch_threads: 1
  schedule: {unit: episodes, every: 2, gradient_steps: 10}
  eval: {every_steps: 5000, stop_at_success: 0.9}
  demos: {fitting: calibrated, decoder: lda, episodes: 50}
  augmentation: {online_centre: true}
dataset:
  synthetic: {response: causal}
closed_loop: {participant: "005", participant_model: causal, credit: response}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  baseline_few_u0.1:
    condition: baseline
  matched_few_u0.1:
    condition: q_augmentation
    labels: constant
    online_feedback: [oracle, decoded, shuffled_online]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online}
