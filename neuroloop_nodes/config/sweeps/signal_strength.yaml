# Does the online Q bonus carry perfect labels' information when it is strong enough to matter? (issue 36
# item 6). Under the mean-matched (online) centring of signal_matched, oracle feedback at beta 1 on kept
# goals was no faster than the Baseline or constant_matched (docs/results/signal/matched/): its bonus
# (SD 0.34 per step, on 20 % of a step's samples) is small beside Q values in [-50, 0]. Here the same rule
# with the bonus 4x (mu_q 4x: the bonus itself scales), and at 1x with the bonus on every sample of a
# signal-carrying step (hindsight goals included, the reference's reach). Oracle first: a use whose
# ceiling does not beat its no-information control has nothing for a decoder to pass on. Every other part
# of a trial is signal_matched's.
# strong_b4 is NOT a stronger bonus: beta_q multiplies the whole masked target, y' = (y + b) * beta
# (augment_q_target, the reference's definition), so at 4 the bootstrapped targets of signal-carrying steps
# grow 4x per backup; kept as the run that showed it (oracle seed 2: 0.04 success at 150k env steps).
#   ./nl sweep run --preset signal_strength --workers 2 --only oracle
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_strength/trials --out DIR
name: signal_strength
description: >
  The mean-matched online Q bonus of the causal participant 005 made stronger (mu_q 4x, or on hindsight
  goals too; and beta_q 4, which scales the target, not the bonus): oracle, decoded and constant_matched
  at 0.1 gradient steps per env step; each to 0.9.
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
  strong_b4:
    condition: q_augmentation
    labels: constant
    beta: 4.0
    online_feedback: [oracle, decoded, constant_matched]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online}
  strong_mu4:
    condition: q_augmentation
    labels: constant
    online_feedback: [oracle, decoded, constant_matched]
    set: {augmentation.q_bonus_on_relabelled: false, augmentation.centre: true, augmentation.online_centring: online,
          augmentation.mu_q: [4.0, -0.4, -4.0]}
  relabelled_b1:
    condition: q_augmentation
    labels: constant
    online_feedback: [oracle, decoded, constant_matched]
    set: {augmentation.q_bonus_on_relabelled: true, augmentation.centre: true, augmentation.online_centring: online}
