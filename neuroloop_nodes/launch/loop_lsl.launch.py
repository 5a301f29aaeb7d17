"""`ros2 launch neuroloop_nodes loop_lsl.launch.py [params_file:=...]` on a full ROS 2 install (the live LSL path; params_file with config/lsl.yaml merged in).

Reads the same graph description as `./nl launch neuroloop_nodes loop_lsl`
(loop_lsl.graph.yaml next to this file), so both start the same nodes.
"""

from pathlib import Path

from neuroloop_nodes.tools.ros2_launch import launch_description


def generate_launch_description():
    return launch_description(Path(__file__).with_name("loop_lsl.graph.yaml"))
