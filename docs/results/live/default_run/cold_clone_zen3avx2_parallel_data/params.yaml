/**:
  ros__parameters:
    env_id: FetchPickAndPlace-v4
    max_episode_steps: 50
    seed: 0
    granularity: continuous
    interaction_task: passive
fnirs_replay:
  ros__parameters:
    source: dataset
    dataset_dir: data/synthetic_v3
    participants: all
    rate_factor: 100.0
    simulated_participant: true
    participant: '005'
    participant_stride_steps: 10
    participant_model: causal
    haemodynamic_delay_s: 5.0
decoder:
  ros__parameters:
    decoder: per_participant
    decoder_params: fitting=calibrated,member_decoder=lda
    artifact: data/decoders/synthetic_v3-34f5aed8_passive_continuous_calibrated30pct_lda_per_participant
    noise_tau: 0.0
sim:
  ros__parameters:
    max_inflight_episodes: 12
    joint_state_every_steps: 10
learner:
  ros__parameters:
    run_dir: runs/loop_20261222_133624
    resume: false
    total_steps: 200000
    schedule.every: 4
    torch_threads: 1
    augmentation.condition: q_augmentation
    finetune_threshold: 0.0
    eval.every_steps: 5000
    eval.stop_at_success: 0.9
    replay.capacity: 200000
    online_feedback: true
    online_credit: response
    augmentation.online_centre: true
    augmentation.q_bonus_on_relabelled: false
    online_feedback_wait_s: 0.5
    tick_budget_s: 0.05
    status_period_s: 0.2
    log_feedback: true
recorder:
  ros__parameters:
    output_dir: bags/run_20261222_133624
