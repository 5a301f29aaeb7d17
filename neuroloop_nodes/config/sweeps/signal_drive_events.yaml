# What the participant's signal carries (issue 36 item 5): the causal participant 005 reacting to the task
# events alone (no action error), decoded online feedback under the online centring at 0.1 against the
# mean-matched controls; the Baseline is signal_matched's (no participant in it): make.py takes both
# sweeps' runs,
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_matched/trials --runs runs/sweeps/signal_drive_events/trials --out DIR
# The rest of this header is signal_matched's (issue 36; docs/results/signal/README.md): online feedback
# whose bonus is centred by the online steps' own running mean (augmentation.online_centring: online),
# so that decoded, shuffled and constant online feedback all average about 0, against the controls whose
# mean matches decoded feedback's and the Baseline at every update rate, every arm instrumented alike
# (TensorBoard off). The committed rule (online_centring: all_steps) runs too, with its own mean-matched
# control, so the share of the committed lead that was the mean is measured.
#   ./nl sweep run --preset signal_matched --workers 2
#   docs/results/signal/matched/drive.sh      (seed by seed, two arms at a time, resumable)
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_matched/trials --out DIR
# The closed loop and its decoder are signal_online's: generator v3's causal participant 005, a
# per-participant calibrated-LDA bundle decoding the continuous action error, response credit.
# Update rates: 10 gradient steps every 4, 2 or 1 online episodes (0.05, 0.1, 0.2 per env step).
# Cost: each trial to 0.9 (about 75k-150k env steps); on a 2-core Zen 2 EPYC 8-15 min per trial per core.
name: signal_drive_events
description: >
  Mean-matched online feedback (online centring) from the causal participant 005 reacting to the events
  only (grasp, lift, drop, success, failure; no action error): decoded, shuffled among online steps and the
  decoded arm's running mean, at 0.1 gradient steps per env step; each to 0.9.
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
closed_loop: {participant: "005", participant_model: causal, credit: response, participant_drive: events}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  matched_u0.1:
    condition: q_augmentation
    labels: constant
    online_feedback: [decoded, shuffled_online, constant_matched]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online}
