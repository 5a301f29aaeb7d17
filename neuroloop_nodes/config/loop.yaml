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
    granularity: continuous        # decoder (must match the artifact), learner, fnirs_replay (simulated participant);
                                   # continuous: the decoded per-step action error, the online feedback that helps
                                   # (docs/results/live; binary: where Q-Augmentation's effect was measured,
                                   # docs/results/effect)
    interaction_task: passive      # fnirs_replay (which recordings), learner (reported)
    # Online feedback, one setting for the whole loop (fnirs_replay, learner): not off, the simulated
    # participant watches the robot's own episodes and the learner holds each for its windows, decoded and
    # credited to the steps the response covers (the learner's feedback.credit, feedback.wait_s). The mode
    # is the label control those steps get: decoded, or a control (shuffled, constant, oracle,
    # shuffled_online, constant_matched, episode_mean); "off" (quoted: YAML reads off as false) for none.
    feedback.mode: decoded
fnirs_replay:
  ros__parameters:
    source: dataset
    dataset_dir: ""            # filled in by ./nl up
    participants: all          # replayed: every participant's demonstrations (519 episodes in the default set)
    rate_factor: 100.0         # 100x the recorded pace
    participant: "005"         # the simulated participant who watches the robot (the live study's)
    participant_stride_steps: 10
    participant_model: causal  # generator v3's participant: its modelled response depends only on what it has
                               # seen (./nl up then generates and replays generator v3's data, data/synthetic_v3);
                               # recorded: the label-locked windows of a v2 dataset
    haemodynamic_delay_s: 5.0  # recording time (0.05 s of wall time at 100x)
decoder:
  ros__parameters:
    decoder: per_participant   # one model per participant, so none decodes a window it was trained on
    # recorded windows: the other participants + the first 30 % of this one's session (fitting, member_decoder);
    # the simulated participant's windows: its calibration-session sequence decoder (online_decoder=sequence,
    # decoders/routed.py; online window r 0.455 against the bundle's 0.376, docs/results/decoders), fitted
    # once by ./nl up's prepare step. The decoder's typed section (decoders/per_participant.py BundleSpec and
    # prepare's DefaultRunDecoder): fitting crossfit|calibrated, calibration_fraction, member_decoder
    # mlp|lda, online_decoder bundle|sequence, calibration_episodes
    decoder_params:
      fitting: calibrated
      member_decoder: lda
      online_decoder: sequence
    artifact: ""               # filled in by ./nl up
    noise_tau: 0.0
sim:
  ros__parameters:
    max_inflight_episodes: 32      # the sim pauses this many episodes ahead of the learner (bounded staleness): it
                                   # must cover what is on its way, the online feedback's 0.5 s wait included (12 held
                                   # the sim to 325 of its ~900 steps/s on a Zen 2 EPYC, issue 40; 200 held ~8 s of lead)
    joint_state_every_steps: 10
learner:
  ros__parameters:
    run_dir: runs/loop
    resume: false
    total_steps: 200000            # env steps, the 25,950 injected ones included (a cap: the run ends at 0.9)
    schedule.every: 4
    torch_threads: 1
    # bf16 gradient steps where the CPU multiplies bfloat16 natively (AVX512-BF16, AMX), fp32 elsewhere; the
    # run's summary.md says which ran. The learner is the loop's bound: on a Zen 5 EPYC online to 0.9 took
    # 137 s against 198.8 s in fp32, both at 130,000 env steps (docs/results/bench/nl_up_precision_zen5_20261224.json)
    ddpg.precision: auto
    # Baseline: the neural feedback is decoded, matched and shown (summary, report page) but not applied.
    # With its mean matched to its controls' (issue 36, docs/results/signal/matched), decoded online
    # feedback has not been shown to help: the committed lead (docs/results/live, signal) was the negative
    # mean the committed centring left it. q_augmentation with the keys below applies it.
    augmentation.condition: baseline
    finetune_threshold: 0.0
    evaluation: background         # a frozen copy of the policy in the learner's own env, in a thread: neither the
                                   # sim's exploring nor the learning waits for the 25 episodes (service: the sim's)
    eval.every_steps: 5000
    eval.stop_at_success: 0.9
    replay.capacity: 200000
    # The closed loop (feedback.mode in /**): the simulated participant's windows about the robot's own
    # episodes are decoded and matched to each step's action error, credited to the steps the response
    # covers; with augmentation.condition q_augmentation they are applied centred by the online steps' own
    # running mean (online_centring: online, no mean left; all_steps is the committed rule, whose negative
    # mean was the live study's 15.4k lead) and on kept goals only.
    feedback.credit: response
    feedback.wait_s: 0.5
    augmentation.online_centre: true
    augmentation.online_centring: online
    augmentation.q_bonus_on_relabelled: false
    tick_budget_s: 0.05            # learn at most this long per tick, then read the topics again
    status_period_s: 0.2           # the sim's flow control counts on it
    log_feedback: true
recorder:
  ros__parameters:
    output_dir: bags/run
