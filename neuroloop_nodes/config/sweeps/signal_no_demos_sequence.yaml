# The sequence decoder without demonstrations (issues 41 item 4 and 36): signal_no_demos's centred
# online Q bonus with participant 005's windows decoded by its calibration-session sequence decoder
# (closed_loop.decoder: watch_sequence, decoders/sequence.py; held-out online window r 0.455 against the
# bundle's 0.376, docs/results/decoders/online.csv). Without demonstrations perfect labels lead the robot
# alone and the shuffled control (docs/results/signal/no_demos/), so here a decoder's share of that lead
# can be read: pair its runs with signal_no_demos's by seed (the oracle arm reads no decoder).
#   ./nl sweep run --preset signal_no_demos_sequence --workers 2
#   .venv/bin/python docs/results/signal/no_demos/make.py --runs runs/sweeps/signal_no_demos/trials \
#       --runs runs/sweeps/signal_no_demos_sequence/trials
# Cost: the decoder once (about 20 CPU-s), then 150,000 env steps per trial; on a 2-core Zen 2 EPYC about
# 17 min per trial per core.
name: signal_no_demos_sequence
description: >
  Without demonstrations: the causal participant 005's centred verdicts decoded by its calibration-session
  sequence decoder (and the same verdicts shuffled among online steps) as a Q bonus, at 0.1 gradient steps
  per env step, 150,000 env steps each.
seeds: [2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
tensorboard: off
base:
  total_steps: 150000
  torch_threads: 1
  schedule: {unit: episodes, every: 2, gradient_steps: 10}
  eval: {every_steps: 5000, stop_at_success: 0.9}
  demos: {fitting: calibrated, decoder: lda}
  augmentation: {online_centre: true}
dataset:
  synthetic: {response: causal}
closed_loop: {participant: "005", participant_model: causal, credit: response, decoder: watch_sequence}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  sequence_nodemo_u0.1:
    condition: q_augmentation
    labels: constant
    online_feedback: [decoded, shuffled_online]
    set: {demos.source: none, augmentation.q_bonus_on_relabelled: false, augmentation.centre: true,
          augmentation.online_centring: online}
