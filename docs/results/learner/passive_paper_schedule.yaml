# Long run of issue 4: Baseline vs Q-Augmentation on the synthetic passive data,
# the paper's update schedule (10 gradient steps + 1 soft target update per 20 episodes).
# Run by docs/results/learner/run_long.sh; condition/granularity set there with --set.
env_id: FetchPickAndPlace-v4
total_steps: 500000
seed: 0
torch_threads: 1
checkpoint_every_steps: 50000
schedule: {unit: episodes, every: 20, gradient_steps: 10}
demos:
  source: dataset
  dataset_dir: runs/learner/synth_full
  cache_file: runs/learner/demos_passive_continuous_s0.pkl  # run_long.sh: one per seed (decoders are seeded)
  task: passive
  granularity: continuous
  finetune_threshold: 0.0
eval: {every_steps: 10000, n_episodes: 25, seed: 1000000}
