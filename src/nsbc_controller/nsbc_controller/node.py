"""The nsbc_controller node: answers each table state with the command for the next step (Eq. 14).

Before the run it loads the reference record and prepares the IBC feed-forward from the whole reference; during
the run it answers ``TableState(step=k)`` with ``ControllerCommand(step=k)``, the command the plant applies at
step k + 1. The model delay is the table's ``model_delay`` (tau_bar); the graph's one-step transport delay is
accounted for by that indexing (see ``nsbc_controller.controller``).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from nsbc_controller.controller import PlaybackController, SignalBasedController
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel
from nsbc_controller.records import UNITS, prepare_reference, read_record, synthetic_motion
from nsbc_controller.settings import ControllerSettings
from shake_table_graph.answering import answer_table_states
from shake_table_graph.intra import StepPublisher
from shake_table_graph.parameters import declare, declare_fields
from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import COMMAND_TOPIC
from shake_table_graph.wire import CONTROLLER_COMMAND
from shake_table_msgs.msg import ControllerCommand


def reference_from_parameters(record: str, units: str, amplitude: float, window: list[float], dt: float):
    """The reference acceleration the node realises: the record (or the synthetic default), prepared."""
    motion = synthetic_motion(dt=dt) if not record else read_record(record, units or None)
    return prepare_reference(motion, dt, amplitude, tuple(window) if len(window) == 2 else None)


class NSBCControllerNode(Node):
    """Subscribes /table/state; publishes /controller/command."""

    def __init__(self, **kwargs) -> None:
        super().__init__('nsbc_controller', **kwargs)
        record = declare(self, 'record', '', 'reference record file ("" = built-in synthetic motion)')
        units = declare(self, 'units', '', 'units of the record values ("" = the format default)',
                        choices=('',) + tuple(UNITS))
        amplitude = declare(self, 'amplitude', 1.0, 'record scale, 1.0 = 100 %', 1e-3, 10.0)
        window = declare(self, 'window', [0.0], 'record window [T0, T1] in s; one value = whole record')
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        model_tf_num = declare(self, 'model_num', [0.0], 'identified G0d(s) numerator (descending powers of s); '
                               '[0.0] = build Eq. 13 from m0..k1')
        model_tf_den = declare(self, 'model_den', [0.0], 'identified G0d(s) denominator')
        model = PhysicalModel(**declare_fields(self, PhysicalModel))
        lo = declare(self, 'feedback_low_hz', 0.2, 'lower corner of F_sigma [Hz]', 1e-4, 1e4)
        hi = declare(self, 'feedback_high_hz', 20.0, 'upper corner of F_sigma [Hz]', 1e-4, 1e4)
        settings = ControllerSettings(transport_steps=1, feedback_band_hz=(lo, hi),
                                      **declare_fields(self, ControllerSettings))
        kind = settings.kind
        command_limit = declare(self, 'command_limit', 0.28, 'pre-flight: largest |prepared command| allowed, '
                                'the plant\'s limit_command [m]', 1e-6, 10.0)
        dt = 1.0 / rate
        if any(model_tf_num) and any(model_tf_den):
            lin = DiscreteAccelerationModel(model_tf_num, model_tf_den, dt)
        else:
            lin = DiscreteAccelerationModel.from_physical(model, dt)
        playback = declare(self, 'playback', '', '.npy file of commands played open loop instead of the control '
                           'law (identification); "" = off')
        if playback:
            self.controller = PlaybackController(np.load(playback))
            name = f'playback {playback}'
        else:
            reference = reference_from_parameters(record, units, amplitude, list(window), dt)
            self.controller = SignalBasedController(reference.acceleration, lin, settings)
            name = reference.name
        peak = float(np.max(np.abs(self.controller.feedforward))) if self.controller.steps else 0.0
        if peak > command_limit:
            raise ValueError(f'pre-flight: the prepared command of {name} peaks at {peak * 1e3:.1f} mm, beyond '
                             f'command_limit {command_limit * 1e3:.1f} mm: lower the amplitude')
        self._next = 0
        self._last_acc = 0.0
        self._write = CONTROLLER_COMMAND.writer('controller').write     # CDR bytes in place (shake_table_graph.wire)
        self.pub = StepPublisher(self, ControllerCommand, COMMAND_TOPIC, step_qos())   # intra-process too
        self.run = answer_table_states(self, self.pub, self._on_state, 3, 'table_plant, scorer, recorder')
        self.get_logger().info(f'nsbc_controller ready: {kind.upper()}, {name}, '
                               f'{self.controller.steps} steps prepared, peak feed-forward '
                               f'{abs(self.controller.feedforward).max() * 1e3:.1f} mm')

    def _on_state(self, msg) -> None:
        """Answer one table state (a :data:`~shake_table_graph.wire.TABLE_STATE` view: step, acceleration, ...)."""
        k = msg.step
        if k < self._next:
            return
        ctrl = self.controller
        while self._next < k:                         # missing states: keep the filters in step
            ctrl.update(self._next, self._last_acc)
            self._next += 1
        parts = ctrl.update(k, msg.acceleration)
        self._next = k + 1
        self._last_acc = msg.acceleration
        # stamped now, the answer time: with the state's stamp it gives the hop latency
        self.pub.publish(self._write(self.run.tag, k, parts.command, parts.reference_acceleration, parts.feedforward,
                                     parts.feedback, parts.model_acceleration, parts.nonlinear_signal,
                                     parts.next_feedforward, msg.acceleration))


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(NSBCControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
