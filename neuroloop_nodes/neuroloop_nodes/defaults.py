"""Defaults that more than one layer states, each written once (issue 38: one default per field).

The learner's evaluation and exploration settings appear in the agent's configuration, in the
sim's (which acts and evaluates for the graph) and in the functions both call; the loop-wide
choices (interaction task, granularity, decoder) in the nodes' parameters, the learner's and the
functions they reach; the synthetic participants' physiology in the generator's configuration and
the model it drives. They read these names, so a change here reaches every one of them. Plain
values only (this module imports nothing from the package): a name that is one of an enum's values
says which (types.py), and tests/test_defaults.py checks that it is.
"""

EVAL_EPISODES = 25  # episodes per evaluation
EVAL_SEED = 1_000_000  # evaluation episode i is env.reset(seed=EVAL_SEED + i): far from every training seed
EXPLORATION_NOISE_EPS = 0.2  # Gaussian exploration std, in units of max_action
EXPLORATION_RANDOM_EPS = 0.3  # probability of a uniformly random action
ENV_ID = "FetchPickAndPlace-v4"  # the task (Fetch Pick-and-Place, gymnasium-robotics)
MAX_EPISODE_STEPS = 50  # env steps per episode
# The online feedback's credit rule, as the graph's learner and the in-process closed loop apply it
# (loop/matcher.py): which steps a window's verdict credits, and how far one response spreads.
CREDIT_RULE = "response"  # response (the steps near the one the window reacts to) | forward_fill
RESPONSE_SPREAD_STEPS = 10  # credit response: steps on either side of the named step that share its verdict
FEEDBACK_WAIT_S = 1.0  # the graph's learner: an online episode waits this long (wall time) for its windows
FEEDBACK_TIMEOUT_S = 5.0  # the matcher's: a demonstration waits this long after its last window for missing feedback
# The simulated participant (sources/participant.py): a window every this many steps of an online
# episode, reacting to the step this long before its end (the haemodynamic delay the decoders are fitted at).
PARTICIPANT_STRIDE_STEPS = 10
PARTICIPANT = "001"  # who watches, or whose session streams, where none is named: the datasets' first
HAEMODYNAMIC_DELAY_S = 5.0
# A participant's calibration session (sources/calibration.py): scripted robot episodes each one watches.
CALIBRATION_EPISODES = 200
# what the causal one reacts to (a types.PARTICIPANT_DRIVES value): the action error and the task events
PARTICIPANT_DRIVE = "both"
# The loop-wide choices: which recordings, which labels, which decoder, how the demonstrations are decoded.
INTERACTION_TASK = "passive"  # the recordings' interaction task (a types.InteractionTask value): watching the robot
GRANULARITY = "ternary"  # the decoder's output granularity (a types.Granularity value)
DECODER = "mlp"  # the registered decoder where none is named: the paper's MLP
FITTING = "crossfit"  # the demonstrations' decoding: each participant by a model trained on the others
LABELS = "decoded"  # the labels the learner applies (agent/config.py's LABEL_SOURCES): the decoded ones, no control
# The replay of a dataset's sessions (sources/recorded.py): whose, and how a step finds its window: the
# nearest within this lag (recording time), else none, as the offline decoding of the demonstrations does.
PARTICIPANTS = "all"  # "all" or comma-separated ids
MAX_LAG_S = 0.5
# The synthetic participants' model (data/synthetic.py's configuration and the functions it calls). Their
# samples come at the fNIRS2RL recordings' mean rate (bursts of 7), the rate the windows' uniform grid is cut
# at (data/features.py: 21 samples, the paper's 4 s).
FNIRS_SAMPLE_RATE_HZ = 5.2  # fNIRS samples per second
HRF_PEAK_S = 5.0  # mean seconds from a step to its haemodynamic response's peak (a participant's: N(this, 0.5))
LABEL_STRENGTH = 1.8  # label-dependent amplitude / noise std of the modelled fNIRS (tuned: data/synthetic.py)
MISTAKE_STRENGTH = 1.0  # mixed policy: how far a forced step is pulled towards the wrong direction (x 0.4-0.9)
# The offline datasets' windows (decoders, the calibration session, the closed loop's demonstrations): a
# labelled window every this many fNIRS samples (about 1 s at 5.2 Hz).
WINDOW_STRIDE_SAMPLES = 5
# Fitting "calibrated" (decoders/crossfit.py): the first this share of the participant's own session joins
# the other participants' windows, repeated this many times, as a lab's calibration block would.
CALIBRATION_SESSION_FRACTION = 0.3
CALIBRATION_WEIGHT = 3
# A per-participant bundle's members (decoders/per_participant.py, ./nl up's decoder): fitted "calibrated".
BUNDLE_FITTING = "calibrated"
# The windows' label-free per-session feature normalisation (data/features.py; a NormaliserSpec kind): none.
NORMALISER = "none"
# A recording's NIRS stream in an XDF file by name: empty takes the file's one stream of type NIRS.
XDF_STREAM = ""
