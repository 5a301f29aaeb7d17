"""Decodes fNIRS windows into class + confidence with a pluggable decoder.

Skeleton: declares its typed parameters and endpoints; the loop issue fills in
the behaviour over the ROS-free core.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node

from neuroloop_msgs.msg import NeuralFeedback
from neuroloop_nodes.configbase import ConfigError, ConfigSection
from neuroloop_nodes.nodes.common import declare_config, run_node
from neuroloop_nodes.nodes.qos import *  # noqa: F403


@dataclass
class DecoderNodeConfig(ConfigSection):
    decoder: str = "mlp"
    artifact: str = ""
    granularity: str = "ternary"
    noise_tau: float = 0.0
    seed: int = 0

    def validate(self) -> None:
        if not 0.0 <= self.noise_tau <= 1.0: raise ConfigError(f"parameter 'noise_tau' must be in [0, 1], got {self.noise_tau}")
        if self.granularity not in ('binary', 'ternary', 'continuous'): raise ConfigError(f"parameter 'granularity' must be binary, ternary or continuous, got {self.granularity!r}")


class DecoderNode(Node):
    def __init__(self) -> None:
        super().__init__("decoder")
        self.config = declare_config(self, DecoderNodeConfig)
        pubs = {'feedback': (NeuralFeedback, TOPIC_FEEDBACK, TRAINING_DATA)}
        self.pubs = {k: self.create_publisher(t, topic, q) for k, (t, topic, q) in pubs.items()}
        self.get_logger().info(f"ready: {self.config.to_dict()}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(DecoderNode, args))


if __name__ == "__main__":
    main()
