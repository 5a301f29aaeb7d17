"""A launch_ros LaunchDescription from a graph description (full ROS 2 installs only).

The launch files (launch/loop.launch.py, launch/loop_lsl.launch.py) call this with their graph,
so `ros2 launch` starts the same nodes as `./nl launch`.
"""

from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from neuroloop_nodes.tools.graph import load_graph


def launch_description(graph: Path) -> LaunchDescription:

    GRAPH = Path(graph)
    doc = yaml.safe_load(GRAPH.read_text())
    share = lambda pkg: get_package_share_directory(pkg)  # noqa: E731
    # Launch arguments are resolved by the launch system; our loader gets their placeholders.
    placeholders = {k: f"__ARG_{k}__" for k in doc.get("arguments", {})}
    _, specs = load_graph(GRAPH, placeholders, share)
    actions = [
        DeclareLaunchArgument(k, default_value=str(v.get("default", "")).replace(
            "$(share neuroloop_nodes)", share("neuroloop_nodes")), description=v.get("description", ""))
        for k, v in doc.get("arguments", {}).items()
    ]
    for spec in specs:
        params = []
        if spec.params_file:
            pf = spec.params_file
            for k, ph in placeholders.items():
                if ph in pf:
                    pf = LaunchConfiguration(k)
            params.append(pf)
        if spec.parameters:
            params.append(spec.parameters)
        node = Node(package=spec.package, executable=spec.executable, name=spec.name, namespace=spec.namespace or None,
                    parameters=params, remappings=list(spec.remappings.items()), output="screen")
        actions.append(node)
        if spec.required:
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason=f"{spec.name} exited"))])))
    return LaunchDescription(actions)
