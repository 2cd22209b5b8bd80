"""The table_plant node: owns the experiment clock.

Foundation stage: the node declares its parameters and the topics of the graph and logs that it is ready; the
1 kHz stepping of the plant core lands with the node-graph work (see README).
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile

from metrics.node_main import run_node
from metrics.parameters import declare
from shake_table_msgs.msg import ControllerCommand, StructureDisturbance, TableState


class TablePlantNode(Node):
    """Publishes /table/state; subscribes /controller/command and /structure/disturbance."""

    def __init__(self) -> None:
        super().__init__('table_plant')
        self.rate_hz = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 1.0, 10000.0)
        self.mode = declare(self, 'mode', 'nde', 'bare table disturbed by u_d, or a mounted structure',
                            choices=('nde', 'mounted'))
        self.stroke = declare(self, 'stroke', 0.3, 'stroke limit [m]', 0.001, 2.0)
        qos = QoSProfile(depth=100)
        self.state_pub = self.create_publisher(TableState, '/table/state', qos)
        self.create_subscription(ControllerCommand, '/controller/command', lambda _m: None, qos)
        self.create_subscription(StructureDisturbance, '/structure/disturbance', lambda _m: None, qos)
        self.get_logger().info(f'table_plant ready: mode={self.mode}, {self.rate_hz:g} Hz')


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run_node(TablePlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
