# Parameters of one NeuroLoop run, keyed by node name (a ROS 2 parameters file).
# `./nl up` fills in dataset_dir and artifact (generating synthetic data and
# training a decoder when none is given) and launches loop.graph.yaml with it.
# Every key is a typed, validated parameter; see each node's *Config class.
fnirs_replay:
  ros__parameters:
    source: dataset
    dataset_dir: ""            # filled in by ./nl up
    interaction_task: passive
    participants: "001"        # replayed; the decoder is trained on the others
    rate_factor: 100.0         # 100x the recorded pace
    simulated_participant: true
    participant: "001"
    participant_granularity: ternary
    participant_stride_steps: 10
    haemodynamic_delay_s: 5.0  # recording time (0.05 s of wall time at 100x)
decoder:
  ros__parameters:
    decoder: mlp
    artifact: ""               # filled in by ./nl up
    granularity: ternary
    noise_tau: 0.0
    seed: 0
sim:
  ros__parameters:
    env_id: FetchPickAndPlace-v4
    seed: 0
    max_inflight_episodes: 200
    joint_state_every_steps: 10
learner:
  ros__parameters:
    run_dir: runs/loop
    resume: false
    total_steps: 100000
    seed: 0
    torch_threads: 1
    augmentation.condition: q_augmentation
    demos.granularity: ternary
    demos.finetune_threshold: 0.0
    eval.every_steps: 10000
    replay.capacity: 200000
    online_feedback: true
    online_feedback_wait_s: 0.5
    log_feedback: true
recorder:
  ros__parameters:
    output_dir: bags/run
