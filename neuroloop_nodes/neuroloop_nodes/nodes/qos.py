"""QoS per topic, in one place (documented in README: training data reliable,
visualisation best-effort, policy weights and status transient-local)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Windows, feedback and episodes are training data: reliable, and transient-local so a
# consumer that matches late (discovery takes up to ~3 s) or restarts still gets the
# last 1000 messages instead of losing them.
TRAINING_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                           reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Latest value matters, late joiners need it at once.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Robot state for visualisation: newest wins, losses are fine.
VISUALISATION = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                           reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

TOPIC_WINDOWS = "fnirs/windows"
TOPIC_FEEDBACK = "neural_feedback"
TOPIC_EPISODES = "episodes"
TOPIC_DEMONSTRATIONS = "demonstrations"
TOPIC_WEIGHTS = "policy_weights"
TOPIC_STATUS = "learner_status"
TOPIC_JOINTS = "joint_states"
TOPIC_SCENE_POSES = "scene_poses"  # geometry_msgs/PoseArray: [object, goal] in the world frame (visualisation)
SERVICE_EVALUATE = "evaluate"


# What each of the graph's own publishers declares, by topic (relative name). The recorder
# fills in history and depth from here, which DDS discovery does not carry
# (recording/qos_profiles.py with_declared_history).
DECLARED = {
    TOPIC_WINDOWS: TRAINING_DATA,
    TOPIC_FEEDBACK: TRAINING_DATA,
    TOPIC_EPISODES: TRAINING_DATA,
    TOPIC_DEMONSTRATIONS: TRAINING_DATA,
    TOPIC_WEIGHTS: LATCHED,
    TOPIC_STATUS: LATCHED,
    TOPIC_JOINTS: VISUALISATION,
    TOPIC_SCENE_POSES: VISUALISATION,
}
