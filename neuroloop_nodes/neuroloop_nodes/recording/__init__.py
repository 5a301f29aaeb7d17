"""Recording: MCAP bags in rosbag2 layout, ROS-free.

- ``bag.BagWriter(path, chunk_size=, compression=, flush_interval_s=, ...)``:
  ``add_topic(name, type, offered_qos_profiles, type_hash)``,
  ``write(topic, cdr_bytes, log_time_ns, publish_time_ns)``, ``tick()``,
  ``flush()``, ``close()``; crash-safe (see ``bag``).
- ``reader.BagReader(path)``: ``scan()``, ``topics``, ``complete``,
  ``messages(topics)``; streams, so a bag whose writer died opens too.
- ``recover.recover(path)``: completes such a bag (summary, footer, metadata.yaml).
- ``metadata``: metadata.yaml v9 (``BagInfo``, ``TopicInfo``); ``qos``:
  ``QosSpec`` in rosbag2's spelling; ``msgdefs``: full ros2msg definitions
  and RIHS01 hashes from the ament index; ``player.Playback``: the replay
  schedule the ``bag_player`` node drives.
"""
