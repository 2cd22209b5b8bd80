"""The numerical_structure node: answers each table state with the disturbance u_d = f_d / k0b (Eq. 5).

The table velocity the structure needs is estimated from the measured displacement and acceleration by the
Eq. 6 fusion, as on a real table where velocity is not measured. The structure is the paper's SDOF of the
parameters, or the model of ``structure_model`` (a shear building YAML, an OpenSeesPy file: docs/structures.md),
whose storey-by-storey response goes out on ``/structure/storeys`` every ``storey_every`` steps. A model that
fails during the run (an analysis that does not converge) is reported on ``/experiment/fault``: the plant trips
its interlock and ramps the table to neutral.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from numerical_structure.errors import StructureRuntimeError
from numerical_structure.model_file import read_structure_model
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.springs import TrilinearParameters
from numerical_structure.structure import Structure, StructureResponse
from numerical_structure.velocity import VelocityFusion
from shake_table_graph.answering import answer_table_states
from shake_table_graph.intra import StepPublisher
from shake_table_graph.parameters import declare, declare_fields
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import DISTURBANCE_TOPIC, FAULT_TOPIC, STOREYS_TOPIC
from shake_table_graph.wire import STRUCTURE_DISTURBANCE
from shake_table_msgs.msg import NodeFault, StoreyResponse, StructureDisturbance
from shake_table_paper.values import TABLE_K0, VELOCITY_SWITCHING_HZ


def declare_structure(node: Node) -> StructureParameters:
    """Declare the structure parameters (shared by the plant's mounted mode and the structure node)."""
    kind = declare(node, 'structure', 'nonlinear', 'spring law of the structure', choices=('linear', 'nonlinear'))
    values = declare_fields(node, StructureParameters)
    tri = TrilinearParameters(k1=values['k1'], **declare_fields(node, TrilinearParameters))
    params = StructureParameters(**values, nonlinear=kind == 'nonlinear', trilinear=tri)
    params.validate()
    return params


def declare_structure_model(node: Node) -> str:
    """Declare ``structure_model`` (shared by the structure node and the plant's mounted mode)."""
    return declare(node, 'structure_model', '', 'structure model file: a .yaml of a built-in kind or an OpenSeesPy '
                   '.py (docs/structures.md); empty = the SDOF of the structure parameters')


def declare_storey_every(node: Node) -> int:
    """Declare ``storey_every``: the decimation of ``/structure/storeys`` (structure node, mounted plant)."""
    return declare(node, 'storey_every', 10, 'publish the storey response of a structure model file every this '
                   'many steps (0 = never)', 0, 100000)


def fill_storeys(msg: StoreyResponse, tag: int, step: int, resp: StructureResponse) -> StoreyResponse:
    """``msg`` filled with the storeys of ``resp`` (the structure node's and the mounted plant's message)."""
    msg.run = tag
    msg.step = step
    msg.drift = resp.drifts
    msg.shear = resp.storey_shears
    msg.floor_acceleration = resp.floor_accelerations
    return msg


class NumericalStructureNode(Node):
    """Subscribes /table/state; publishes /structure/disturbance (and /structure/storeys for a model file)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('numerical_structure', **kwargs)
        params = declare_structure(self)
        model_file = declare_structure_model(self)
        self.k0b = declare(self, 'k0b', TABLE_K0, 'bare-table equivalent stiffness of u_d = f_d / k0b [N/m]',
                           1e-3, 1e12)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        switching = declare(self, 'velocity_switching_hz', VELOCITY_SWITCHING_HZ,
                            'switching frequency of the Eq. 6 fusion [Hz]', 1e-3, 100.0)
        substeps = declare(self, 'substeps', 10, 'sub-steps of a step in which the spring yields', 1, 1000)
        self.storey_every = declare_storey_every(self)
        dt = 1.0 / rate
        if model_file:
            definition = read_structure_model(model_file)
            self.structure: Structure = definition.build(dt, substeps)
            what = f'{definition.kind} {model_file}, {self.structure.storeys} storey(s), ' \
                   f'{self.structure.mass:g} kg'
        else:
            self.structure = SDOFStructure(params, dt, substeps=substeps)
            self.storey_every = 0
            what = (f'{"nonlinear" if params.nonlinear else "linear"} SDOF, m1={params.m1:g} kg, '
                    f'{params.natural_frequency_hz:.2f} Hz')
        self.fusion = VelocityFusion(dt, switching)
        self._next = 0
        self._failed = False
        self._write = STRUCTURE_DISTURBANCE.writer('structure').write   # CDR bytes in place (shake_table_graph.wire)
        self._storeys = StoreyResponse()
        self.pub = StepPublisher(self, StructureDisturbance, DISTURBANCE_TOPIC, step_qos())   # intra-process too
        self.storey_pub = self.create_publisher(StoreyResponse, STOREYS_TOPIC, step_qos()) \
            if self.storey_every else None
        self.fault_pub = self.create_publisher(NodeFault, FAULT_TOPIC, latched_qos())
        self.run = answer_table_states(self, self.pub, self._on_state, 2, 'table_plant, recorder',
                                       on_warmup=self._on_warmup)
        self.get_logger().info(f'numerical_structure ready: {what}')

    def _on_warmup(self, msg, tag: int) -> None:
        """Answer a warm-up state: no disturbance, the structure not stepped (it starts the run at rest)."""
        self.pub.publish(self._write(tag, msg.step, 0.0, 0.0, 0.0, 0.0, 0.0))

    def _on_state(self, msg) -> None:
        """Answer one table state (a :data:`~shake_table_graph.wire.TABLE_STATE` view: step, displacement, ...)."""
        if msg.step < self._next or self._failed:
            return                                   # a duplicate (answered already), or the model has failed
        if msg.step > self._next:
            self.get_logger().warning(f'states {self._next}..{msg.step - 1} missing: holding the last motion')
        velocity = self.fusion.update(msg.displacement, msg.acceleration)
        try:
            resp = self.structure.step(msg.displacement, velocity, msg.acceleration)
        except StructureRuntimeError as err:
            self._fault(msg.step, str(err))
            return
        self._next = msg.step + 1
        # stamped now, the answer time: with the state's stamp it gives the hop latency
        self.pub.publish(self._write(self.run.tag, msg.step, resp.force / self.k0b, resp.force, resp.drift,
                                     resp.restoring_force, velocity))
        if self.storey_every and msg.step % self.storey_every == 0:
            self.storey_pub.publish(fill_storeys(self._storeys, self.run.tag, msg.step, resp))

    def _fault(self, step: int, reason: str) -> None:
        """Stop answering and tell the plant, which trips the interlock with this reason."""
        self._failed = True
        self.get_logger().error(reason)
        self.fault_pub.publish(NodeFault(run=self.run.tag, node=self.get_name(), step=step, reason=reason))

    def destroy_node(self) -> None:
        self.structure.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(NumericalStructureNode, args)


if __name__ == '__main__':
    sys.exit(main())
