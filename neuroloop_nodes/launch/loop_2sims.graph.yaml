# The NeuroLoop graph with two sims feeding one learner (more acting where the learner has cores
# to spare). `NEUROLOOP_GRAPH=loop_2sims ./nl up`, or `./nl launch neuroloop_nodes loop_2sims
# params_file:=...`. The second sim runs in namespace /sim_1 with its own seed stream; its training
# topics are remapped to the shared ones, its joint states and scene poses stay under /sim_1, and
# only the first sim serves evaluations. Episode ids interleave (sim_index + n_sims * k), so the
# learner and the simulated participant tell every episode apart.
arguments:
  params_file:
    default: $(share neuroloop_nodes)/config/loop.yaml
    description: ROS parameters file (one YAML per run, keyed by node name)
nodes:
  - {package: neuroloop_nodes, executable: recorder, name: recorder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: learner, name: learner, params_file: $(arg params_file), required: true,
     parameters: {n_sims: 2}}
  - {package: neuroloop_nodes, executable: decoder, name: decoder, params_file: $(arg params_file)}
  - {package: neuroloop_nodes, executable: sim, name: sim, params_file: $(arg params_file),
     parameters: {n_sims: 2, sim_index: 0}}
  - {package: neuroloop_nodes, executable: sim, name: sim, namespace: /sim_1, params_file: $(arg params_file),
     params_section: sim, parameters: {n_sims: 2, sim_index: 1},
     remappings: {episodes: /episodes, policy_weights: /policy_weights, learner_status: /learner_status}}
  - {package: neuroloop_nodes, executable: fnirs_replay, name: fnirs_replay, params_file: $(arg params_file)}
