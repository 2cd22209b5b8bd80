"""The numerical_structure node: answers each table state with the disturbance u_d = f_d / k0b (Eq. 5).

The table velocity the structure needs is estimated from the measured displacement and acceleration by the
Eq. 6 fusion, as on a real table where velocity is not measured.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.springs import TrilinearParameters
from numerical_structure.velocity import VelocityFusion
from shake_table_graph.answering import answer_table_states
from shake_table_graph.parameters import declare, declare_fields
from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import DISTURBANCE_TOPIC, stamp_now
from shake_table_msgs.msg import StructureDisturbance, TableState
from shake_table_paper.values import TABLE_K0, VELOCITY_SWITCHING_HZ


def declare_structure(node: Node) -> StructureParameters:
    """Declare the structure parameters (shared by the plant's mounted mode and the structure node)."""
    kind = declare(node, 'structure', 'nonlinear', 'spring law of the structure', choices=('linear', 'nonlinear'))
    values = declare_fields(node, StructureParameters)
    tri = TrilinearParameters(k1=values['k1'], **declare_fields(node, TrilinearParameters))
    params = StructureParameters(**values, nonlinear=kind == 'nonlinear', trilinear=tri)
    params.validate()
    return params


class NumericalStructureNode(Node):
    """Subscribes /table/state; publishes /structure/disturbance."""

    def __init__(self, **kwargs) -> None:
        super().__init__('numerical_structure', **kwargs)
        params = declare_structure(self)
        self.k0b = declare(self, 'k0b', TABLE_K0, 'bare-table equivalent stiffness of u_d = f_d / k0b [N/m]',
                           1e-3, 1e12)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        switching = declare(self, 'velocity_switching_hz', VELOCITY_SWITCHING_HZ,
                            'switching frequency of the Eq. 6 fusion [Hz]', 1e-3, 100.0)
        substeps = declare(self, 'substeps', 10, 'sub-steps of a step in which the spring yields', 1, 1000)
        dt = 1.0 / rate
        self.structure = SDOFStructure(params, dt, substeps=substeps)
        self.fusion = VelocityFusion(dt, switching)
        self._next = 0
        self._msg = StructureDisturbance()
        self._msg.header.frame_id = 'structure'
        self.pub = self.create_publisher(StructureDisturbance, DISTURBANCE_TOPIC, step_qos())
        self.run = answer_table_states(self, self.pub, self._on_state, 2, 'table_plant, recorder')
        kind = 'nonlinear' if params.nonlinear else 'linear'
        self.get_logger().info(f'numerical_structure ready: {kind} SDOF, m1={params.m1:g} kg, '
                               f'{params.natural_frequency_hz:.2f} Hz')

    def _on_state(self, msg: TableState) -> None:
        if msg.step < self._next:
            return                                   # a duplicate: answered already
        if msg.step > self._next:
            self.get_logger().warning(f'states {self._next}..{msg.step - 1} missing: holding the last motion')
        velocity = self.fusion.update(msg.displacement, msg.acceleration)
        resp = self.structure.step(msg.displacement, velocity)
        self._next = msg.step + 1
        out = self._msg
        out.run = self.run.tag
        out.step = msg.step
        out.disturbance = resp.force / self.k0b
        out.force = resp.force
        out.drift = resp.drift
        out.restoring_force = resp.restoring_force
        out.table_velocity = velocity
        stamp_now(out.header)          # answer time: with the state's stamp it gives the hop latency
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(NumericalStructureNode, args)


if __name__ == '__main__':
    sys.exit(main())
