# The sequence decoder in the learning loop (issue 41; decoders/sequence.py): signal_watch with the
# calibration-session decoder reading each window beside the 3 before it in its episode
# (closed_loop.decoder: watch_sequence; pooled online window r 0.455 at the loop's 5-s delay against
# 0.436 window by window and 0.375 for signal_matched's bundle, docs/results/decoders/online.csv).
# Pair its decoded arm with signal_watch's and signal_matched's by seed.
#   ./nl sweep run --preset signal_watch_sequence --workers 2
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_watch_sequence/trials \
#       --runs docs/results/signal/matched/runs --out DIR
# Cost: the decoder once (about 20 CPU-s), then each trial to 0.9; on a 2-core Zen 2 EPYC 8-15 min per trial per core.
name: signal_watch_sequence
description: >
  Mean-matched online feedback (decoded, shuffled among online steps, the decoded arm's running mean) from the
  causal participant 005 decoded by its calibration-session sequence decoder, at 0.1 gradient steps per env step.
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
closed_loop: {participant: "005", participant_model: causal, credit: response, decoder: watch_sequence}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  watch_sequence_u0.1:
    condition: q_augmentation
    labels: constant
    online_feedback: [decoded, shuffled_online, constant_matched]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online}
