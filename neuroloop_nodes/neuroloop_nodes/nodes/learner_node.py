"""DDPG + HER + PER with neural augmentation behind topics.

Skeleton: declares its typed parameters and endpoints; the loop issue fills in
the behaviour over the ROS-free core.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node

from neuroloop_msgs.msg import LearnerStatus, PolicyWeights
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.qos import *  # noqa: F403


@dataclass
class LearnerNodeConfig(ConfigSection):
    augmentation: str = "q_augmentation"
    granularity: str = "ternary"
    interaction_task: str = "passive"
    finetune_threshold: float = 0.0
    beta: float = 1.0
    checkpoint_dir: str = ""
    status_period_s: float = 1.0

    def validate(self) -> None:
        if not 0.0 <= self.finetune_threshold <= 1.0: raise ConfigError(f"parameter 'finetune_threshold' must be in [0, 1], got {self.finetune_threshold}")
        if self.status_period_s <= 0: raise ConfigError(f"parameter 'status_period_s' must be > 0, got {self.status_period_s}")


class LearnerNode(Node):
    def __init__(self) -> None:
        super().__init__("learner")
        self.config = declare_config(self, LearnerNodeConfig)
        pubs = {'weights': (PolicyWeights, TOPIC_WEIGHTS, LATCHED), 'status': (LearnerStatus, TOPIC_STATUS, LATCHED)}
        self.pubs = {k: self.create_publisher(t, topic, q) for k, (t, topic, q) in pubs.items()}
        self.get_logger().info(f"ready: {self.config.to_dict()}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(LearnerNode, args))


if __name__ == "__main__":
    main()
