# One window of prefrontal fNIRS (4 s = 21 samples at 5.2 Hz by default),
# as the replay node streams it and the decoder consumes it.

# stamp = when this window was published, on the loop clock (the publishing
# node's clock: system time, or /clock with use_sim_time), like every other
# message of the loop; frame_id "fnirs".
std_msgs/Header header

# Time of the window's last sample on the fNIRS recording clock (the
# dataset's, offset-corrected to the task clock; for a simulated
# participant's window, that of the recorded window it replays).
# sample_times are relative to this time.
builtin_interfaces/Time recording_stamp

# Interaction tasks (the paper's terms).
uint8 TASK_PASSIVE=0   # condition RW: the participant watched the robot
uint8 TASK_ACTIVE=1    # condition RP: the participant teleoperated the robot

string participant          # 3-digit participant id, e.g. "002"
uint8 interaction_task      # TASK_PASSIVE or TASK_ACTIVE
uint32 window_index         # running index within this stream (0, 1, ...)
int64 episode_id            # task episode of the window's last sample (simulated participant, live:
                            # the online episode it reacts to); -1 if unknown
int32 step_index            # step within that episode; -1 if unknown
uint8 SOURCE_RECORDING=0    # replayed from a dataset or bag, aligned to a demonstration episode
uint8 SOURCE_PARTICIPANT=1  # simulated participant: a recorded window chosen for an online action's label
uint8 SOURCE_LIVE=2         # a live stream (LSL); episode_id / step_index name the online step it reacts to
uint8 source

string[] channel_names      # e.g. L_O_DSI, L_D_DSI, L_O_DSphi, ... (n_channels)
uint32 n_samples            # rows of the raw window
float32[] samples           # raw window, row-major, n_samples x n_channels
float32[] sample_times      # seconds of each sample relative to recording_stamp (<= 0)
float32[] features          # feature vector of the window (48 by default)
string feature_spec_id      # identifies how `features` was computed; decoders check it

# Ground truth, for evaluation and oracle controls only (never used by decoders).
bool labels_known
uint8 binary_label          # 0 = optimal, 1 = not optimal
uint8 ternary_label         # 0 = optimal, 1 = suboptimal, 2 = not optimal
float32 continuous_label    # action error vs near-optimal policies, in [0, 1]

bool synthetic              # true when generated, not recorded from a person
