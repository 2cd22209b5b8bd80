"""The numerical_structure node: answers each table state with the disturbance u_d = f_d / k0b (Eq. 5).

Foundation stage: parameters and topics are declared; the per-step answer lands with the node-graph work.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile

from metrics.node_main import run_node
from metrics.parameters import declare
from shake_table_msgs.msg import StructureDisturbance, TableState


class NumericalStructureNode(Node):
    """Subscribes /table/state; publishes /structure/disturbance."""

    def __init__(self) -> None:
        super().__init__('numerical_structure')
        self.structure = declare(self, 'structure', 'nonlinear', 'spring law', choices=('linear', 'nonlinear'))
        self.m1 = declare(self, 'm1', 200.0, 'structure mass [kg]', 1e-3, 1e6)
        self.c1 = declare(self, 'c1', 54.54, 'structure damping [N s/m]', 0.0, 1e9)
        self.k1 = declare(self, 'k1', 37.18e3, 'structure initial stiffness [N/m]', 1e-3, 1e12)
        self.k0b = declare(self, 'k0b', 313.38e3, 'bare-table equivalent stiffness for u_d = f_d / k0b [N/m]',
                           1e-3, 1e12)
        qos = QoSProfile(depth=100)
        self.pub = self.create_publisher(StructureDisturbance, '/structure/disturbance', qos)
        self.create_subscription(TableState, '/table/state', lambda _m: None, qos)
        self.get_logger().info(f'numerical_structure ready: {self.structure} SDOF, m1={self.m1:g} kg')


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run_node(NumericalStructureNode, args)


if __name__ == '__main__':
    sys.exit(main())
