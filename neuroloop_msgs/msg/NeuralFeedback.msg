# The decoder's reading of one FnirsWindow: how good was the robot's action.

# stamp = when this feedback was published, on the loop clock (the decoder's
# clock); the decoded window is window_index (its FnirsWindow.header.stamp
# says when it was published, its recording_stamp where it lies in the recording).
std_msgs/Header header

uint8 GRANULARITY_BINARY=0      # classes 0 = optimal, 1 = not optimal
uint8 GRANULARITY_TERNARY=1     # classes 0 = optimal, 1 = suboptimal, 2 = not optimal
uint8 GRANULARITY_CONTINUOUS=2  # error_estimate carries the signal; predicted_class = -1

uint32 window_index             # FnirsWindow.window_index this decodes
string participant              # copied from the window
int64 episode_id                # copied from the window (-1 if unknown)
int32 step_index                # copied from the window (-1 if unknown)

uint8 granularity
int8 predicted_class            # class index, or -1 for the continuous granularity
float32 confidence              # calibrated, in [0, 1]
float32[] class_probabilities   # one per class (empty for continuous)
float32 error_estimate          # regressor output in [0, 1]; NaN for classifiers

string decoder_id               # registry name + artifact id of the decoder
float32 decode_latency_ms       # window received -> feedback published
bool noise_applied              # true if decoder-noise injection flipped this label
