# Parameters of one NeuroLoop run, keyed by node name (a ROS 2 parameters file).
# `./nl up` fills in dataset_dir and artifact (generating synthetic data and
# training a decoder when none is given) and launches loop.graph.yaml with it.
# Every key is a typed, validated, described parameter (see each node's *Config
# class, or ask a running node: its parameters carry their descriptions).
/**:
  ros__parameters:
    # Loop-wide settings, given once: ROS applies this section to every node,
    # and each node uses those it has (the same name everywhere).
    env_id: FetchPickAndPlace-v4   # sim, learner
    max_episode_steps: 50          # sim, learner
    seed: 0                        # sim, learner, decoder (noise), fnirs_replay (simulated participant)
    granularity: binary            # decoder (must match the artifact), learner, fnirs_replay (simulated participant);
                                   # binary: where Q-Augmentation's effect was measured (docs/results/effect)
    interaction_task: passive      # fnirs_replay (which recordings), learner (reported)
fnirs_replay:
  ros__parameters:
    source: dataset
    dataset_dir: ""            # filled in by ./nl up
    participants: all          # replayed: every participant's demonstrations (519 episodes in the default set)
    rate_factor: 100.0         # 100x the recorded pace
    simulated_participant: true
    participant: "001"
    participant_stride_steps: 10
    participant_model: recorded # causal: generator v3's participant, whose modelled response depends only on
                               # what it has seen (needs a v3 dataset: NEUROLOOP_DATASET=data/synthetic_v3 after
                               # ./nl decoders generate data/synthetic_v3 --preset v3; docs/results/live)
    haemodynamic_delay_s: 5.0  # recording time (0.05 s of wall time at 100x)
decoder:
  ros__parameters:
    decoder: per_participant   # one model per participant, so none decodes a window it was trained on
    decoder_params: "fitting=calibrated"  # the other participants + the first 30 % of this one's session
                               # (./nl up's prepare step reads: fitting crossfit|calibrated, calibration_fraction,
                               # member_decoder mlp|lda)
    artifact: ""               # filled in by ./nl up
    noise_tau: 0.0
sim:
  ros__parameters:
    max_inflight_episodes: 200
    joint_state_every_steps: 10
learner:
  ros__parameters:
    run_dir: runs/loop
    resume: false
    total_steps: 130000            # env steps, the 25,950 injected ones included
    schedule.every: 4
    torch_threads: 1
    augmentation.condition: q_augmentation
    finetune_threshold: 0.0
    eval.every_steps: 10000
    replay.capacity: 200000
    # The simulated participant's windows are decoded and scored (summary: balanced accuracy) but not
    # applied to the robot's own episodes: applied, at the decoder's balanced accuracy of 0.66 they
    # slowed learning (0.44 at 130k on 2 seeds, against 0.68-0.84 on 3 seeds without; docs/results/effect).
    online_feedback: false
    online_feedback_wait_s: 0.5
    log_feedback: true
recorder:
  ros__parameters:
    output_dir: bags/run
