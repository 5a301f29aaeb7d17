"""Streams prerecorded fNIRS windows (and demonstrations) from a dataset or a bag.

Skeleton: declares its typed parameters and endpoints; the loop issue fills in
the behaviour over the ROS-free core.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node

from neuroloop_msgs.msg import Episode, FnirsWindow
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.qos import *  # noqa: F403


@dataclass
class FnirsReplayNodeConfig(ConfigSection):
    dataset_dir: str = ""
    interaction_task: str = "passive"
    participants: str = "all"
    rate_factor: float = 1.0
    loop: bool = False

    def validate(self) -> None:
        if self.rate_factor <= 0: raise ConfigError(f"parameter 'rate_factor' must be > 0, got {self.rate_factor}")
        if self.interaction_task not in ('passive', 'active', 'pooled'): raise ConfigError(f"parameter 'interaction_task' must be passive, active or pooled, got {self.interaction_task!r}")


class FnirsReplayNode(Node):
    def __init__(self) -> None:
        super().__init__("fnirs_replay")
        self.config = declare_config(self, FnirsReplayNodeConfig)
        pubs = {'windows': (FnirsWindow, TOPIC_WINDOWS, TRAINING_DATA), 'demos': (Episode, TOPIC_DEMONSTRATIONS, TRAINING_DATA)}
        self.pubs = {k: self.create_publisher(t, topic, q) for k, (t, topic, q) in pubs.items()}
        self.get_logger().info(f"ready: {self.config.to_dict()}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(FnirsReplayNode, args))


if __name__ == "__main__":
    main()
