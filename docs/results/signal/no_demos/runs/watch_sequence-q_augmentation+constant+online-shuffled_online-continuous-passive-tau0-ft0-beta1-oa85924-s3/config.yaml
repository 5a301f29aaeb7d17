profile: neuroloop
env_id: FetchPickAndPlace-v4
max_episode_steps: 50
total_steps: 150000
seed: 3
torch_threads: 1
checkpoint_every_steps: 100000
save_replay: true
ddpg:
  actor_hidden:
  - 256
  - 256
  - 256
  critic_hidden:
  - 512
  - 512
  - 512
  actor_lr: 0.001
  critic_lr: 0.001
  gamma: 0.98
  polyak: 0.95
  batch_size: 256
  action_l2: 1.0
  clip_target: true
  noise_eps: 0.2
  random_eps: 0.3
  clip_obs: 5.0
  norm_eps: 0.01
  precision: fp32
schedule:
  unit: episodes
  every: 2
  gradient_steps: 10
  warmup_transitions: 0
  overlap: false
  collectors: 1
  updates_during_injection: true
replay:
  capacity: 1000000
  her_k: 4
  prioritized: true
  alpha: 0.6
  beta0: 0.4
  beta_anneal_updates: 50000
  priority_eps: 1.0e-06
  priority_floor: 0.001
  priority_mode: td
  keep_demonstrations: true
augmentation:
  condition: q_augmentation
  labels: constant
  mu_reward:
  - 0.0
  - -0.5
  - -1.0
  mu_priority:
  - 1.0
  - -0.1
  - -1.0
  mu_q:
  - 1.0
  - -0.1
  - -1.0
  beta_reward: 1.0
  beta_priority: 1.0
  beta_q: 1.0
  binary_mapping: index
  continuous_mapping: reference
  q_bonus_on_relabelled: false
  q_bonus_in_clip: false
  mu_bc:
  - 1.0
  - 0.0
  - 0.0
  beta_bc: 1.0
  bc_q_filter: true
  bc_decay_steps: 0
  centre: true
  confidence_gate: 0.0
  online_labels: shuffled_online
  online_centre: true
  online_centring: online
  online_window_episodes: 100
  beta_label_model: 1.0
  label_model_hidden:
  - 256
  - 256
  label_model_demos: false
  label_model_fit: update_batch
  label_model_decay_steps: 0
demos:
  source: none
  dataset_dir: ''
  cache_file: ''
  task: passive
  granularity: continuous
  noise_tau: 0.0
  n_expert_episodes: 100
  episodes: 0
  finetune_threshold: 0.0
  fitting: calibrated
  normaliser: none
  decoder: lda
eval:
  every_steps: 5000
  n_episodes: 25
  seed: 1000000
  stop_at_success: 0.9
