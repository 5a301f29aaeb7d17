/**:
  ros__parameters:
    env_id: FetchPickAndPlace-v4
    max_episode_steps: 50
    seed: 1
    granularity: binary
    interaction_task: passive
fnirs_replay:
  ros__parameters:
    source: dataset
    dataset_dir: data/synthetic
    participants: all
    rate_factor: 100.0
    simulated_participant: true
    participant: '001'
    participant_stride_steps: 10
    haemodynamic_delay_s: 5.0
decoder:
  ros__parameters:
    decoder: per_participant
    decoder_params: fitting=calibrated
    artifact: data/decoders/synthetic-42d5a36a_passive_binary_calibrated30pct_mlp_per_participant
    noise_tau: 0.0
sim:
  ros__parameters:
    max_inflight_episodes: 200
    joint_state_every_steps: 10
learner:
  ros__parameters:
    run_dir: runs/loop_20261217_072734
    resume: false
    total_steps: 130000
    schedule.every: 4
    torch_threads: 1
    augmentation.condition: q_augmentation
    finetune_threshold: 0.0
    eval.every_steps: 10000
    replay.capacity: 200000
    online_feedback: false
    online_feedback_wait_s: 0.5
    log_feedback: true
recorder:
  ros__parameters:
    output_dir: bags/run_20261217_072734
