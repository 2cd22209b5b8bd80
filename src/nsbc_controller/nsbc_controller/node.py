"""The nsbc_controller node: answers each table state with the command for the next step (Eq. 14).

Foundation stage: parameters and topics are declared; the per-step answer lands with the node-graph work.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile

from metrics.node_main import run_node
from metrics.parameters import declare
from shake_table_msgs.msg import ControllerCommand, TableState


class NSBCControllerNode(Node):
    """Subscribes /table/state; publishes /controller/command."""

    def __init__(self) -> None:
        super().__init__('nsbc_controller')
        self.controller = declare(self, 'controller', 'nsbc', 'control law', choices=('ibc', 'nsbc'))
        self.record = declare(self, 'record', '', 'reference record file ("" = built-in synthetic motion)')
        self.amplitude = declare(self, 'amplitude', 1.0, 'record scale, 1.0 = 100 %', 1e-3, 10.0)
        self.model_delay = declare(self, 'model_delay', 0.004, 'model delay tau_bar of the table [s]', 0.0, 0.1)
        qos = QoSProfile(depth=100)
        self.pub = self.create_publisher(ControllerCommand, '/controller/command', qos)
        self.create_subscription(TableState, '/table/state', lambda _m: None, qos)
        self.get_logger().info(f'nsbc_controller ready: {self.controller.upper()}')


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run_node(NSBCControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
