"""Runs MuJoCo Fetch Pick-and-Place with the latest policy and publishes episodes.

Skeleton: declares its typed parameters and endpoints; the loop issue fills in
the behaviour over the ROS-free core.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node

from neuroloop_msgs.msg import Episode
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.qos import *  # noqa: F403


@dataclass
class SimNodeConfig(ConfigSection):
    env_id: str = "FetchPickAndPlace-v4"
    seed: int = 0
    publish_clock: bool = False
    max_episodes: int = 0

    def validate(self) -> None:
        if self.max_episodes < 0: raise ConfigError(f"parameter 'max_episodes' must be >= 0, got {self.max_episodes}")


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim")
        self.config = declare_config(self, SimNodeConfig)
        pubs = {'episodes': (Episode, TOPIC_EPISODES, TRAINING_DATA)}
        self.pubs = {k: self.create_publisher(t, topic, q) for k, (t, topic, q) in pubs.items()}
        self.get_logger().info(f"ready: {self.config.to_dict()}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(SimNode, args))


if __name__ == "__main__":
    main()
