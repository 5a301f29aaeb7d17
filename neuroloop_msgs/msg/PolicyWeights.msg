# The actor's parameters, published by the learner (transient-local, so a
# late-joining sim/robot gets the latest version at once).

std_msgs/Header header
uint32 version                  # increments with every publish; 0 = untrained
uint64 env_steps                # learner env steps (online + injected) at publish time

string architecture             # JSON: layer sizes, activation, obs/goal/action dims
string[] parameter_names        # state_dict keys, in order
uint32[] parameter_sizes        # number of elements of each parameter
string parameter_shapes         # JSON list of shapes, same order
float32[] parameters            # all parameters, concatenated in that order

# Observation/goal normaliser the actor expects (x - mean) / std, clipped.
float32[] obs_mean
float32[] obs_std
float32[] goal_mean
float32[] goal_std
float32 clip_range
