# The NeuroLoop graph, described once. Read by launch/loop.launch.py
# (`ros2 launch neuroloop_nodes loop.launch.py` on a full ROS 2 install) and by
# `./nl launch neuroloop_nodes loop` in the pip-only environment.
# Substitutions: $(arg NAME), $(share PACKAGE), $(env VAR).
arguments:
  params_file:
    default: $(share neuroloop_nodes)/config/loop.yaml
    description: ROS parameters file (one YAML per run, keyed by node name)
nodes:
  - {package: neuroloop_nodes, executable: recorder, name: recorder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: learner, name: learner, params_file: $(arg params_file), required: true}
  - {package: neuroloop_nodes, executable: decoder, name: decoder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: sim, name: sim, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: fnirs_replay, name: fnirs_replay, params_file: $(arg params_file)}
