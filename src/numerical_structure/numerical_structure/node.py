"""The numerical_structure node: answers each table state with the disturbance u_d = f_d / k0b (Eq. 5).

The table velocity the structure needs is estimated from the measured displacement and acceleration by the
Eq. 6 fusion, as on a real table where velocity is not measured.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from metrics.graph import DISTURBANCE_TOPIC, STATE_TOPIC, STATUS_TOPIC, latched_qos, step_qos
from metrics.node_main import finish_when_acked, run_node
from metrics.parameters import declare
from numerical_structure.parameters import declare_structure
from numerical_structure.sdof import SDOFStructure
from numerical_structure.velocity import VelocityFusion
from shake_table_msgs.msg import ExperimentStatus, StructureDisturbance, TableState


class NumericalStructureNode(Node):
    """Subscribes /table/state; publishes /structure/disturbance."""

    def __init__(self, **kwargs) -> None:
        super().__init__('numerical_structure', **kwargs)
        params = declare_structure(self)
        self.k0b = declare(self, 'k0b', 313.38e3, 'bare-table equivalent stiffness of u_d = f_d / k0b [N/m]',
                           1e-3, 1e12)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        switching = declare(self, 'velocity_switching_hz', 1.0, 'switching frequency of the Eq. 6 fusion [Hz]',
                            1e-3, 100.0)
        substeps = declare(self, 'substeps', 10, 'sub-steps of a step in which the spring yields', 1, 1000)
        dt = 1.0 / rate
        self.structure = SDOFStructure(params, dt, substeps=substeps)
        self.fusion = VelocityFusion(dt, switching)
        self.done = False
        self.exit_code = 0
        self._next = 0
        self._msg = StructureDisturbance()
        self._msg.header.frame_id = 'structure'
        self.pub = self.create_publisher(StructureDisturbance, DISTURBANCE_TOPIC, step_qos())
        self.create_subscription(ExperimentStatus, STATUS_TOPIC, self._on_status, latched_qos())
        self.answer_subscribers = declare(self, 'answer_subscribers', 2, 'subscribers of the answers to '
                                          'wait for before answering (table_plant, recorder)', 0, 100)
        # Subscribe to the states only once every subscriber of the answers is matched: the plant waits for
        # this subscription, so no answer of the run can be published before all its receivers listen.
        self._ready_timer = self.create_timer(0.02, self._subscribe_when_matched)
        kind = 'nonlinear' if params.nonlinear else 'linear'
        self.get_logger().info(f'numerical_structure ready: {kind} SDOF, m1={params.m1:g} kg, '
                               f'{params.natural_frequency_hz:.2f} Hz')

    def _subscribe_when_matched(self) -> None:
        if self.pub.get_subscription_count() >= self.answer_subscribers:
            self._ready_timer.cancel()
            self.create_subscription(TableState, STATE_TOPIC, self._on_state, step_qos())
            self.get_logger().info('answer subscribers matched: answering the table states')

    def _on_state(self, msg: TableState) -> None:
        if msg.step < self._next:
            return                                   # a duplicate: answered already
        if msg.step > self._next:
            self.get_logger().warning(f'states {self._next}..{msg.step - 1} missing: holding the last motion')
        velocity = self.fusion.update(msg.displacement, msg.acceleration)
        resp = self.structure.step(msg.displacement, velocity)
        self._next = msg.step + 1
        out = self._msg
        out.header.stamp = msg.header.stamp
        out.step = msg.step
        out.disturbance = resp.force / self.k0b
        out.force = resp.force
        out.drift = resp.drift
        out.restoring_force = resp.restoring_force
        out.table_velocity = velocity
        self.pub.publish(out)

    def _on_status(self, msg: ExperimentStatus) -> None:
        if msg.state in (ExperimentStatus.FINISHED, ExperimentStatus.ABORTED) and not self.done:
            finish_when_acked(self, [self.pub])


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(NumericalStructureNode, args)


if __name__ == '__main__':
    sys.exit(main())
