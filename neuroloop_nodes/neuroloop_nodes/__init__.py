"""NeuroLoop: a simulated fNIRS brain-computer-interface loop for robot learning.

The core (data, decoders, agent, sim, recording, experiments) imports without
rclpy; only ``neuroloop_nodes.nodes`` needs ROS 2.
"""

__version__ = "0.1.0"
