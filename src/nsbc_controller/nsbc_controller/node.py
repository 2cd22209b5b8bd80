"""The nsbc_controller node: answers each table state with the command for the next step (Eq. 14).

Before the run it loads the reference record and prepares the IBC feed-forward from the whole reference (or makes
the controller of its ``controller`` parameter, a controller of the contract: ``nsbc_controller.registry``);
during the run it answers ``TableState(step=k)`` with ``ControllerCommand(step=k)``, the command the plant applies
at step k + 1. The model delay is the table's ``model_delay`` (tau_bar); the graph's one-step transport delay is
accounted for by that indexing (see ``nsbc_controller.controller``). A controller that fails mid-run (raises, or
answers what is not a finite number) is reported on ``/experiment/fault``: the plant trips the interlock.
"""

from __future__ import annotations

import json
import sys
from time import perf_counter

import numpy as np
from rclpy.node import Node

from ground_motion.parameters import declare_reference
from nsbc_controller import registry
from nsbc_controller.contract import CONTEXT_MODES, ControllerModel, make_context
from nsbc_controller.controller import PlaybackController, SignalBasedController
from nsbc_controller.controller_process import ControllerProcess
from nsbc_controller.controller_thread import ControllerThread
from nsbc_controller.errors import ControllerRuntimeError
from nsbc_controller.linear_model import DiscreteAccelerationModel, PhysicalModel
from nsbc_controller.settings import ControllerSettings
from shake_table_graph.answering import answer_table_states
from shake_table_graph.intra import (TICK, HeldCallReturned, StepPublisher, add_answer_source, add_inline_call,
                                     add_warning, delivered_in_process)
from shake_table_graph.parameters import declare, declare_fields
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import run_node
from shake_table_graph.topics import COMMAND_TOPIC, FAULT_TOPIC, SIGNALS_TOPIC, STATE_TOPIC
from shake_table_graph.wire import CONTROLLER_COMMAND
from shake_table_msgs.msg import ControllerCommand, ControllerSignals, NodeFault


#: Where a controller of the contract composed with the plant answers from (``controller_isolation``): in the
#: plant's thread, guarded (``inline``, the default), or from a thread or a process of its own.
ISOLATIONS = {'inline': None, 'thread': ControllerThread, 'process': ControllerProcess}
#: In the plant's thread: the updates in a row that return past their period before the controller moves to a thread
#: of its own (one is a pause of the machine as often as the controller's own).
MOVE_AFTER_LATE = 2


class NSBCControllerNode(Node):
    """Subscribes /table/state; publishes /controller/command."""

    def __init__(self, **kwargs) -> None:
        super().__init__('nsbc_controller', **kwargs)
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        spec = declare_reference(self, 1.0 / rate)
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
        mode = declare(self, 'mode', 'nde', 'the run\'s mode, as a controller of the contract sees it',
                       choices=CONTEXT_MODES)
        params = declare(self, 'controller_params', '{}', 'the params of a controller of the contract, a JSON '
                         'object (--controller-param NAME=VALUE)')
        isolation = declare(self, 'controller_isolation', 'inline', 'a controller of the contract composed with '
                            'the plant answers in the plant\'s thread as the built-in does (inline: an update held '
                            'past the watchdog\'s time moves the clock to another thread, two in a row past their '
                            'period move the controller to a thread of its own), from a thread of its own (thread) '
                            'or a process of its own (process: also for a controller that blocks in C code holding '
                            'the interpreter)', choices=tuple(ISOLATIONS))
        #: a controller of the user's composed with the plant answers from a thread or a process of its own
        self.process: ControllerThread | ControllerProcess | None = None
        #: ... or in the plant's thread, its calls watched by the plant's guard (table_plant.held_call)
        self._call = None
        if playback:
            self.controller = PlaybackController(np.load(playback))
            name = f'playback {playback}'
        else:
            reference = spec.prepare()
            if registry.is_builtin(kind):
                self.controller = SignalBasedController(reference.acceleration, lin, settings)
            else:
                context_args = (reference.acceleration, dt, ControllerModel(
                    tuple(float(v) for v in lin.num_s), tuple(float(v) for v in lin.den_s), settings.model_delay),
                    mode, json.loads(params), settings.highpass_hz)
                composed = delivered_in_process(STATE_TOPIC, self.get_name())
                if composed and ISOLATIONS[isolation] is not None:
                    # The state arrives in the plant's thread; the user's code answers from elsewhere
                    # (nsbc_controller.controller_thread, controller_process).
                    self.controller = self.process = ISOLATIONS[isolation](kind, context_args)
                else:
                    self.controller = registry.make(kind, make_context(*context_args))
                    if composed:
                        # In the plant's thread, as the built-in: the plant's guard watches each call (a call held
                        # past the watchdog's time moves the clock to another thread), and a call past its period
                        # moves the controller to a thread of its own (_answer_inline).
                        self._call = add_inline_call(registry.answering_name(kind))
                        self._late_in_a_row = 0
                        self._dt = dt
                        self._spec, self._context_args = kind, context_args
            name = reference.name
        ff = np.asarray(getattr(self.controller, 'feedforward', ()))
        peak = float(np.max(np.abs(ff))) if ff.size else 0.0
        if peak > command_limit:
            raise ValueError(f'pre-flight: the prepared command of {name} peaks at {peak * 1e3:.1f} mm, beyond '
                             f'command_limit {command_limit * 1e3:.1f} mm: lower the amplitude')
        self._next = 0
        self._last_acc = 0.0
        self._failed = False
        self._write = CONTROLLER_COMMAND.writer('controller').write     # CDR bytes in place (shake_table_graph.wire)
        self.pub = StepPublisher(self, ControllerCommand, COMMAND_TOPIC, step_qos())   # intra-process too
        self.fault_pub = self.create_publisher(NodeFault, FAULT_TOPIC, latched_qos())
        self.signals_pub = self.create_publisher(ControllerSignals, SIGNALS_TOPIC, latched_qos())
        self._signals_sent = False
        self._kind = kind if not playback else 'playback'
        #: how a failure names the controller (``controller my_controller.py``; this node for a built-in)
        self._label = registry.answering_name(kind, self.get_name()) if not playback else self.get_name()
        self._answered = -1                   # the newest state answered (published)
        self._warmup_tag = 0                  # the run's warm-up tag, once a warm-up state has come
        if self.process is not None:
            add_answer_source(self)
            self.create_timer(0.01, self.take)    # after the run too, when the plant's loop no longer takes them
        on_state = (self._hand_over if self.process is not None else
                    self._answer_inline if self._call is not None else self._on_state)
        self.run = answer_table_states(self, self.pub, on_state, 2, 'table_plant, recorder',
                                       answered=(lambda: self._answered) if on_state != self._on_state else None,
                                       on_warmup=self._on_warmup, last=self._call is not None)
        what = registry.display_name(kind) if registry.is_builtin(kind) else f'controller {kind}'
        self.get_logger().info(f'nsbc_controller ready: {what}, {name}, {self.controller.steps} steps prepared'
                               + (f', peak feed-forward {peak * 1e3:.1f} mm' if ff.size else ''))

    def _on_state(self, msg) -> None:
        """Answer one table state (a :data:`~shake_table_graph.wire.TABLE_STATE` view: step, acceleration, ...)."""
        k = msg.step
        if k < self._next or self._failed:
            return                                    # a duplicate (answered already), or the controller failed
        try:
            parts = self._update(k, msg)
        except ControllerRuntimeError as err:
            self._fault(k, str(err))
            return
        self._publish(k, parts)

    def _update(self, k: int, msg):
        """The controller's answer to state ``k`` (ControllerRuntimeError as the controller raised it)."""
        ctrl = self.controller
        while self._next < k:                         # missing states: keep the filters in step
            ctrl.update(self._next, self._last_acc)
            self._next += 1
        parts = ctrl.update(k, msg.acceleration, msg.displacement, msg.command, msg.disturbance)
        self._next = k + 1
        self._last_acc = msg.acceleration
        return parts

    # -- a controller of the contract in the plant's thread (the default composed with it) ------------------
    def _answer_inline(self, msg) -> None:
        """Answer one table state in the plant's thread, the call watched by the plant's guard
        (``shake_table_graph.intra.InlineCall``): :data:`MOVE_AFTER_LATE` calls in a row that return after their
        period and took half of it or more (each answer published, as a built-in's late one would be) move the
        controller to a thread of its own for the rest of the run
        (:class:`~nsbc_controller.controller_thread.ControllerThread`, with this controller), where the
        watchdog judges its answers while the plant ticks on; a call the guard found held never answers again."""
        if self.process is not None:
            self._hand_over(msg)
            return
        k = msg.step
        call = self._call
        if k < self._next or self._failed or call.held:
            return                                    # (held: the plant's clock goes on without the controller)
        call.since = started = perf_counter()
        parts = error = None
        try:
            parts = self._update(k, msg)
        except ControllerRuntimeError as err:
            error = err
        finally:
            call.since = 0.0
        if call.held:         # the plant's clock went on on the guard's thread: leave the tick (table_plant.node)
            raise HeldCallReturned(f'{call.name}: its update of step {k} returned after the clock had moved on')
        if error is not None:
            self._fault(k, str(error))
            return
        self._publish(k, parts)
        now = perf_counter()
        if now <= TICK.answer_by or now - started <= 0.5 * self._dt:
            self._late_in_a_row = 0           # in time, or late by the plant's own work: not the controller's
            return
        # Past its period, and the update took half of it or more; twice in a row is the controller's (a pause of
        # the machine makes one late answer: the plant's next tick, taken at once, gives a full period again).
        self._late_in_a_row += 1
        if self._late_in_a_row >= MOVE_AFTER_LATE:
            self._move_to_thread(k, now - started)

    def _move_to_thread(self, k: int, took_s: float) -> None:
        """From the next state on, the controller answers from a thread of its own (its update of step ``k``, the
        last of those past their period, took ``took_s``)."""
        self.process = ControllerThread(self._spec, self._context_args, controller=self.controller,
                                        next_step=self._next, last_acc=self._last_acc)
        add_answer_source(self)
        self.create_timer(0.01, self.take)        # the last answers come after the plant's loop stopped taking them
        said = (f'{self._call.name}: its update of step {k} took {took_s * 1e3:.2f} ms, past its period: it answers '
                f'from a thread of its own from step {k + 1} on')
        self.get_logger().warning(said)
        add_warning(said)

    def _on_warmup(self, msg, tag: int) -> None:
        """Answer a warm-up state with the plant's neutral command (the state's), the controller not stepped; a
        controller in a process of its own answers it from there (its wake-up is what the warm-up is for)."""
        self._warmup_tag = tag
        if self._failed:
            return
        if self.process is not None:
            self.process.send(-1 - msg.step, msg.acceleration, msg.displacement, msg.command, msg.disturbance)
            return
        self.pub.publish(self._write(tag, msg.step, msg.command, 0.0, 0.0, 0.0))

    def _publish(self, k: int, parts, stamp_ns: int | None = None) -> None:
        if not self._signals_sent:            # the names of the diagnostics, before the first answer carrying them
            self._send_signals()
        # stamped with the answer's time (now, or when the controller's process answered): with the state's stamp
        # it gives the hop latency
        self.pub.publish(self._write(self.run.tag, k, parts.command, parts.feedforward, parts.feedback,
                                     parts.next_feedforward, sequence=parts.diagnostics, stamp_ns=stamp_ns))
        self._answered = k

    # -- a controller in a process of its own (shake_table_graph.intra.AnswerSource) -------------------------
    def _hand_over(self, msg) -> None:
        """Hand one table state to the controller's process; its answer is published by :meth:`take`."""
        k = msg.step
        if k < self._next or self._failed:
            return
        self._next = k + 1
        self.process.send(k, msg.acceleration, msg.displacement, msg.command, msg.disturbance)

    def fileno(self) -> int:
        """The controller process's answer pipe (-1 once it has ended or failed)."""
        return self.process.fileno() if not self._failed else -1

    def expect(self) -> bool:
        """The plant's loop is about to wait on :meth:`fileno`: True when an answer is there already."""
        return not self._failed and self.process.expect()

    def take(self, readable: bool = False) -> None:
        """Publish the answers the controller's process has made; report its failure."""
        process = self.process
        if self._failed:
            return
        for k, parts, stamp_ns in process.poll(readable):
            if k < 0:                         # a warm-up state's answer (_on_warmup)
                self.pub.publish(self._write(self._warmup_tag, -1 - k, parts.command, 0.0, 0.0, 0.0,
                                             stamp_ns=stamp_ns))
            else:
                self._publish(k, parts, stamp_ns)
        if process.failure is not None:
            step, reason = process.failure
            self._fault(step, reason)

    def _send_signals(self) -> None:
        """Publish the names of the controller's diagnostics (``ControllerSignals``, latched), once they are known."""
        names = getattr(self.controller, 'diagnostic_names', ())
        if names is None:
            return                            # a controller of the contract before its first answer
        self._signals_sent = True
        self.signals_pub.publish(ControllerSignals(run=self.run.tag, controller=self._kind, names=list(names)))


    def _fault(self, step: int, reason: str) -> None:
        """Stop answering and tell the plant, which trips the interlock with this reason."""
        self._failed = True
        self.get_logger().error(reason)
        self.fault_pub.publish(NodeFault(run=self.run.tag, node=self._label, step=step, reason=reason))

    def destroy_node(self) -> None:
        # a controller's thread or process: stopped (or left, or killed); a controller held in the plant's former
        # thread is not called again
        owner = self.process if self.process is not None else self.controller
        close = getattr(owner, 'close', None) if self._call is None or not self._call.held else None
        if close is not None:
            close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(NSBCControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
