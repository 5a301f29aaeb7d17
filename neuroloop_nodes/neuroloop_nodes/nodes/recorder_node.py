"""Records the graph's topics to MCAP in rosbag2 layout.

Skeleton: declares its typed parameters and endpoints; the loop issue fills in
the behaviour over the ROS-free core.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node


from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.qos import *  # noqa: F403


@dataclass
class RecorderNodeConfig(ConfigSection):
    output_dir: str = "bags/run"
    topics: str = "all"

    def validate(self) -> None:
        if not self.output_dir: raise ConfigError("parameter 'output_dir' must not be empty")


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        self.config = declare_config(self, RecorderNodeConfig)
        pubs = {}
        self.pubs = {k: self.create_publisher(t, topic, q) for k, (t, topic, q) in pubs.items()}
        self.get_logger().info(f"ready: {self.config.to_dict()}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(RecorderNode, args))


if __name__ == "__main__":
    main()
