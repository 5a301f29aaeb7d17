rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 18487202348
  starting_time:
    nanoseconds_since_epoch: 1797453484405116641
  message_count: 2527
  topics_with_message_count:
  - topic_metadata:
      name: /demonstrations
      type: neuroloop_msgs/msg/Episode
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_855829c611f94fae5496e3c36c5c14a4fd2813f3afdf56c2f8274cbfdaafaf3b
    message_count: 23
  - topic_metadata:
      name: /fnirs/windows
      type: neuroloop_msgs/msg/FnirsWindow
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_c3d517214abbe3405ea7adaba65835423264990825fb92f998a82aa6c51355db
    message_count: 1049
  - topic_metadata:
      name: /learner_status
      type: neuroloop_msgs/msg/LearnerStatus
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_40d35a9a4c259063cbc1ff82b8008478d74a7b02bcd617a9a29d47a797d316ae
    message_count: 8
  - topic_metadata:
      name: /policy_weights
      type: neuroloop_msgs/msg/PolicyWeights
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_dffcbbeb62cc582d973b822ae0eaa5487558303451cee7e6eb4f351bb92a2874
    message_count: 2
  - topic_metadata:
      name: /neural_feedback
      type: neuroloop_msgs/msg/NeuralFeedback
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_7cb3d673adac8407db406d78295975930144a79c2a40671725e37af43d0035c0
    message_count: 1049
  - topic_metadata:
      name: /episodes
      type: neuroloop_msgs/msg/Episode
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_855829c611f94fae5496e3c36c5c14a4fd2813f3afdf56c2f8274cbfdaafaf3b
    message_count: 36
  - topic_metadata:
      name: /joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 180
  - topic_metadata:
      name: /scene_poses
      type: geometry_msgs/msg/PoseArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 5
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0
    message_count: 180
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_loop_0.mcap
  files:
  - path: sample_loop_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797453484405116641
    duration:
      nanoseconds: 18487202348
    message_count: 2527
  custom_data:
    neuroloop_recorder: '{"chunk_size": 65536, "compression": "zstd", "depth": 1000,
      "discovery_period_s": 0.5, "exclude": "^/(rosout|parameter_events)$", "flush_interval_s":
      0.5, "fsync": false, "keep_empty": false, "metadata_interval_s": 1.0, "output_dir":
      "bags/sample_loop", "overwrite": false, "progress_period_s": 5.0, "regex": "",
      "topics": "all"}'
    qos_history_depth: 'of the graph''s own topics: as their publishers declare them
      (nodes/qos.py); DDS discovery does not carry them'
  ros_distro: jazzy
