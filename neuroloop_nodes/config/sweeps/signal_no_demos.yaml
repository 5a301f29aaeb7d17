# What the labels are worth where demonstrations do not already say it (issue 36 item 6). With the
# expert's 25,950 demonstrated steps in the buffer, no use of the labels tried beat the Baseline, perfect
# labels included (docs/results/signal/label_model/): a verdict on the robot's action says, for this
# robot, what the demonstrations already say. Here nothing is demonstrated: the Baseline is the robot
# alone (condition none: DDPG + HER + prioritised replay), and the participant's verdicts are the only
# guide beyond the task's sparse reward. Two uses, each with perfect labels (the true action error), the
# decoded ones, and the two mean-matched controls (shuffled among online steps; the decoded arm's own
# running mean): the label model pulling the actor (augmentation.condition: label_model, own batch) and
# the centred Q bonus on the online steps (q_augmentation, the matched rule of signal_matched).
# demos.source: none is the one `set` key a sweep factor allows (experiments/sweep.py _resolve).
#   ./nl sweep run --preset signal_no_demos --workers 2
#   .venv/bin/python docs/results/signal/make.py --runs runs/sweeps/signal_no_demos/trials \
#       --out docs/results/signal/no_demos
# Cost: each trial runs its whole budget (150,000 env steps: without demonstrations the robot alone is at
# 0.00 there); on a 2-core Zen 2 EPYC about 25 min per trial per core.
name: signal_no_demos
description: >
  Without demonstrations: the causal participant 005's centred verdicts on the robot's online actions,
  decoded or perfect, as a label model pulling the actor or as a Q bonus, against mean-matched controls
  and the robot alone, at 0.1 gradient steps per env step, 150,000 env steps each.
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
closed_loop: {participant: "005", participant_model: causal, credit: response}
decode_seed: 0
defaults: {granularity: continuous, task: passive, noise_tau: 0.0, finetune_threshold: 0.0, beta: 1.0, labels: decoded}
studies:
  alone_u0.1:
    condition: none
  label_model_nodemo_u0.1:
    condition: label_model
    labels: constant
    online_feedback: [oracle, decoded, shuffled_online, constant_matched]
    set: {demos.source: none, augmentation.centre: true, augmentation.online_centring: online,
          augmentation.label_model_fit: own_batch}
  matched_nodemo_u0.1:
    condition: q_augmentation
    labels: constant
    online_feedback: [oracle, decoded, shuffled_online, constant_matched]
    set: {demos.source: none, augmentation.q_bonus_on_relabelled: false, augmentation.centre: true,
          augmentation.online_centring: online}
