"""The scorer node: S_t / S_f (Eq. 12) online from /table/state and /controller/command.

Foundation stage: parameters and topics are declared; the scoring lands with the node-graph work.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile

from metrics.node_main import run_node
from shake_table_msgs.msg import ControllerCommand, Score, TableState


class ScorerNode(Node):
    """Subscribes the state and command topics; publishes /metrics/score."""

    def __init__(self) -> None:
        super().__init__('scorer')
        qos = QoSProfile(depth=100)
        self.pub = self.create_publisher(Score, '/metrics/score', qos)
        self.create_subscription(TableState, '/table/state', lambda _m: None, qos)
        self.create_subscription(ControllerCommand, '/controller/command', lambda _m: None, qos)
        self.get_logger().info('scorer ready')


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run_node(ScorerNode, args)


if __name__ == '__main__':
    sys.exit(main())
