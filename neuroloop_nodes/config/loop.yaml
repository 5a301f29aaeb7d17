# Parameters of one NeuroLoop run, keyed by node name (ROS 2 parameters file).
fnirs_replay:
  ros__parameters:
    interaction_task: passive
    rate_factor: 1.0
decoder:
  ros__parameters:
    decoder: mlp
    granularity: ternary
    noise_tau: 0.0
sim:
  ros__parameters:
    env_id: FetchPickAndPlace-v4
    seed: 0
learner:
  ros__parameters:
    augmentation: q_augmentation
    granularity: ternary
    interaction_task: passive
    finetune_threshold: 0.0
    beta: 1.0
recorder:
  ros__parameters:
    output_dir: bags/run
