# A use of the labels where the mean cannot act (issue 36 item 6; docs/results/signal/label_model/): a
# small network fitted to the centred online Q bonus of signal_matched (the participant's decoded verdict
# on each step, kept goals only) pulls the actor towards the actions it predicts are judged better
# (augmentation.condition: label_model; no Q-target, reward or priority change). Constant labels of any
# mean fit a flat model, so only the labels' dependence on the action reaches the robot. Against the same
# labels shuffled among online steps, the constant with the decoded arm's mean, and perfect labels (the
# true action error). The Baseline is signal_matched's baseline_u0.1 (same base, same CPU, paired by seed).
# label_model_own fits the model on a batch of its own (augmentation.label_model_fit: own_batch);
# label_model and label_model_strong on the update's kept-goal rows (the rule as first run, 5ab9601);
# label_model_own_decay pulls 5x as hard at first and lets go over the first 50,000 online env steps.
#   ./nl sweep run --preset signal_label_model --workers 2
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_label_model/trials \
#       --runs docs/results/signal/matched/runs --out docs/results/signal/label_model
# Cost: each trial to 0.9 (about 75k-150k env steps); on a 2-core Zen 2 EPYC 10-20 min per trial per core.
name: signal_label_model
description: >
  A model of the causal participant 005's centred decoded verdicts pulls the actor towards the actions it
  predicts are judged better, against the same labels shuffled among online steps, a constant with the
  decoded mean, and perfect labels, at 0.1 gradient steps per env step; each to 0.9.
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
  label_model_own_u0.1:
    condition: label_model
    labels: constant
    online_feedback: [decoded, shuffled_online, constant_matched, oracle]
    set: {augmentation.centre: true, augmentation.online_centring: online, augmentation.label_model_fit: own_batch}
  label_model_u0.1:
    condition: label_model
    labels: constant
    online_feedback: [decoded, shuffled_online, constant_matched, oracle]
    set: {augmentation.centre: true, augmentation.online_centring: online}
  label_model_strong_u0.1:
    condition: label_model
    labels: constant
    online_feedback: [decoded, oracle]
    set: {augmentation.centre: true, augmentation.online_centring: online, augmentation.beta_label_model: 5.0}
  label_model_own_decay_u0.1:
    condition: label_model
    labels: constant
    online_feedback: [decoded, shuffled_online, constant_matched, oracle]
    set: {augmentation.centre: true, augmentation.online_centring: online, augmentation.label_model_fit: own_batch,
          augmentation.beta_label_model: 5.0, augmentation.label_model_decay_steps: 50000}
