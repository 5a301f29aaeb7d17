# Periodic status of the learner.

std_msgs/Header header

uint8 PHASE_WAITING=0           # waiting for data or inputs
uint8 PHASE_ONLINE=1            # learning from online episodes
uint8 PHASE_INJECTING=2         # injecting demonstrations with their neural signal
uint8 PHASE_EVALUATING=3
uint8 PHASE_DONE=4
uint8 phase

string augmentation             # baseline | prioritization | reward | q_augmentation | all | control name
string granularity              # binary | ternary | continuous
string interaction_task         # passive | active | pooled
float32 finetune_threshold

uint64 env_steps                # online env steps
uint64 injected_steps           # demonstration steps injected
uint64 episodes
uint64 updates                  # gradient steps
uint32 policy_version

float32 last_eval_success       # NaN before the first evaluation
float32 last_eval_return
uint64 last_eval_env_steps

uint64 feedback_applied         # transitions that received neural feedback
uint64 feedback_missing         # transitions that should have had feedback but got none
uint64 messages_rejected        # malformed / out-of-range inputs dropped
float32 env_steps_per_second
