# One episode of robot transitions, batched so one message carries T steps
# (keeps the message rate far below rclpy's ceiling).

std_msgs/Header header          # stamp = when it was published, on the loop clock (online: the episode's end)

uint8 SOURCE_ONLINE=0           # collected by the sim/robot with the current policy
uint8 SOURCE_DEMONSTRATION=1    # a recorded demonstration (from the dataset)
uint8 SOURCE_EVALUATION=2       # a deterministic evaluation rollout

int64 episode_id                # unique within its source
uint8 source
uint32 policy_version           # PolicyWeights.version that acted (0 = none/scripted)
string participant              # demonstrations: whose session it comes from
uint32 sequence_index           # position in a finite stream (demonstrations: 0 .. sequence_length-1)
uint32 sequence_length          # size of that stream; 0 = open-ended (online episodes)

uint32 n_steps                  # T
uint32 obs_dim                  # 25 for Fetch
uint32 goal_dim                 # 3
uint32 action_dim               # 4
float32[] observations          # (T+1) x obs_dim, row-major, final observation included
float32[] achieved_goals        # (T+1) x goal_dim
float32[] desired_goal          # goal_dim (constant within a Fetch episode)
float32[] actions               # T x action_dim, in [-1, 1]
float32[] rewards               # T, the environment's sparse reward
bool[] successes                # T, info["is_success"] after each step
float64[] step_times            # T, seconds: demonstrations on the task clock; online: the loop clock
                                # when each action was chosen (live windows are matched to them)
int64[] window_indices          # T (demonstrations): FnirsWindow.window_index whose feedback belongs
                                # to each step, -1 = none; empty for online episodes (their windows
                                # name the step instead: FnirsWindow.episode_id / step_index)
