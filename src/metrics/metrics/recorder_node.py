"""The recorder node: writes the run's topics to a rosbag2 bag with rosbags.

Foundation stage: parameters are declared and the typestore is built from the project's .msg files (so a
broken message definition fails at start); writing lands with the node-graph work.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from metrics.bag import MESSAGE_TYPES, project_typestore
from metrics.node_main import run_node
from metrics.parameters import declare


class RecorderNode(Node):
    """Will subscribe every topic of the graph and write them to ``bag_path``."""

    def __init__(self) -> None:
        super().__init__('recorder')
        self.bag_path = declare(self, 'bag_path', 'bag', 'output bag directory (must not exist)')
        self.typestore = project_typestore()
        self.get_logger().info(f'recorder ready: {len(MESSAGE_TYPES)} project message types registered')


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
