"""Defaults that more than one layer states, each written once (issue 38: one default per field).

The learner's evaluation and exploration settings appear in the agent's configuration, in the
sim's (which acts and evaluates for the graph) and in the functions both call; they read these
names, so a change here reaches every one of them.
"""

EVAL_EPISODES = 25  # episodes per evaluation
EVAL_SEED = 1_000_000  # evaluation episode i is env.reset(seed=EVAL_SEED + i): far from every training seed
EXPLORATION_NOISE_EPS = 0.2  # Gaussian exploration std, in units of max_action
EXPLORATION_RANDOM_EPS = 0.3  # probability of a uniformly random action
ENV_ID = "FetchPickAndPlace-v4"  # the task (Fetch Pick-and-Place, gymnasium-robotics)
MAX_EPISODE_STEPS = 50  # env steps per episode
