# The NeuroLoop graph with a live LSL source: loop.graph.yaml plus the LSL player (a stand-in
# for a device), for a parameters file with config/lsl.yaml merged in (NEUROLOOP_SOURCE=lsl ./nl up).
# Read by `./nl launch neuroloop_nodes loop_lsl` and `ros2 launch neuroloop_nodes loop_lsl.launch.py`.
# Substitutions: $(arg NAME), $(share PACKAGE), $(env VAR).
arguments:
  params_file:
    default: $(share neuroloop_nodes)/config/loop.yaml
    description: ROS parameters file with config/lsl.yaml merged in (neuroloop-prepare --overlay)
nodes:
  - {package: neuroloop_nodes, executable: recorder, name: recorder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: learner, name: learner, params_file: $(arg params_file), required: true}
  - {package: neuroloop_nodes, executable: decoder, name: decoder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: sim, name: sim, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: fnirs_replay, name: fnirs_replay, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: lsl_player, name: lsl_player, params_file: $(arg params_file)}
