"""The table_plant node: the experiment loop on ROS 2 (docs/architecture.md, "Timing protocol").

The step protocol - what is applied at each step, stand-ins for late answers, watchdogs, interlocks, the ramp to
neutral, the run's states and exit statuses - is :class:`table_plant.loop.ExperimentLoop`, the same core the
offline simulation runs. This node is its adapter: it declares the parameters, builds the table backend
(``simulated`` or ``udp``), takes the answers and progress reports off their topics, runs the clock (``drive``),
publishes ``TableState`` for every step, ``ExperimentStatus`` for every change of state, and the loop timing on
``/diagnostics``.

Life cycle: WAITING until every peer is matched on every topic (then a short settle), RUNNING, then FINISHED
after the last step of the reference, or STOPPING (the ramp) and ABORTED. Before it starts, the plant refuses
(exit 4) when another experiment holds its ROS domain: a table_plant that is running, or that was waiting
before this one. An experiment under way is never stopped by another one appearing: every per-step message
carries the run's tag and the other run's messages are ignored.

Exit status (``table_plant.loop``): 0 finished, 3 limit or non-finite value, 4 peers missing at the start or
the domain held by another experiment, 5 watchdog or a peer lost during the run, 6 SIGINT/SIGTERM (before or
during the run), 7 the table target broke the protocol or reported a fault.
"""

from __future__ import annotations

import os
import select
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from numerical_structure.model_file import read_structure_model
from numerical_structure.sdof import SDOFStructure, StructureParameters
from numerical_structure.node import (declare_storey_every, declare_structure, declare_structure_model,
                                      fill_storeys)
from shake_table_graph.cpu import pin_thread
from shake_table_graph.intra import (SWITCH_S, TICK, HeldCallReturned, StepPublisher, answer_sources, in_process,
                                     inline_calls, local_subscriptions, loop_only, loop_warnings, subscribe_step)
from shake_table_graph.parameters import declare, declare_fields
from shake_table_graph.qos import latched_qos, step_qos
from shake_table_graph.runtime import finish_when_acked, run_node, spin_for
from shake_table_graph.topics import (COMMAND_TOPIC, DIAGNOSTICS_TOPIC, DISTURBANCE_TOPIC, FAULT_TOPIC, PROGRESS_TOPIC,
                                      SIGNALS_TOPIC, STATE_TOPIC, STATUS_TOPIC, STOREYS_TOPIC, new_run_id, run_tag,
                                      warmup_tag)
from shake_table_graph.wire import CONTROLLER_COMMAND, STRUCTURE_DISTURBANCE, TABLE_STATE
from shake_table_msgs.msg import (ControllerCommand, ControllerSignals, ExperimentStatus, NodeFault, RunProgress,
                                  StoreyResponse, StructureDisturbance, TableState)
from table_plant.backends import BACKENDS, SimulatedTable, UDPTable
from table_plant.held_call import HeldCallGuard
from table_plant.loop import (EXIT_PEERS, EXIT_SIGNAL, EXIT_WATCHDOG, ExperimentLoop, LoopSettings, RunState,
                              StepRecord)
from table_plant.models import TableParameters, TablePlant
from table_plant.physical import PhysicalTable, read_table_model
from table_plant.noise import SensorNoise
from table_plant.safety import ACTIONS, DEFAULT_LIMITS, Limit, SafetySettings, parse_diagnostic_limit
from table_plant.udp_protocol import parse_address

#: Statuses of another run that hold the ROS domain: its table is being driven.
_HOLDING = (RunState.RUNNING, RunState.STOPPING)


def declare_safety(node: Node) -> SafetySettings:
    """Declare the interlock parameters (``limit_<signal>``, ``limit_<signal>_action``, ``diagnostic_limits``,
    ramp, watchdog)."""
    limits = {}
    for name, limit in DEFAULT_LIMITS.items():
        bound = declare(node, f'limit_{name}', limit.bound, f'limit of |{name}| [{limit.unit}]', 1e-9, 1e9)
        action = declare(node, f'limit_{name}_action', limit.action, f'action when |{name}| exceeds its limit',
                         choices=ACTIONS)
        limits[name] = Limit(name, bound, limit.unit, action)
    for item in declare(node, 'diagnostic_limits', [''], 'limits on the controller\'s own diagnostics, each '
                        '"NAME=BOUND[:ACTION]" (NAME as the controller names it; "" = none)'):
        if item:
            limit = parse_diagnostic_limit(item)
            limits[limit.name] = limit
    return SafetySettings(limits=limits, **declare_fields(node, SafetySettings))


#: How long the plant waits for DDS to name the nodes of two command publishers before it refuses the run [s].
NAMES_WAIT_S = 2.0
#: The warm-up (``table_plant.loop``): the states of the neutral table each answering node answers in time before
#: step 0 (never more than half the watchdog's limit late in a row between them), and the longest it may take [s].
#: 200 answers in time: a node's cold start (its first deliveries, first allocations, a process not yet scheduled)
#: is over by then, or the node is too slow for the clock on this machine.
WARMUP_STEPS = 200
WARMUP_TIMEOUT_S = 3.0
#: A clock loop behind its schedule ticks back to back; it hands the executor up to SERVICE_EVENTS events every
#: SERVICE_PERIOD seconds all the same (the interlock timers run at 20-50 ms, the peers report every 20 ms).
SERVICE_PERIOD = 0.01
SERVICE_EVENTS = 16
#: With answers from outside the plant's thread (``shake_table_graph.intra.AnswerSource``) and an executor that
#: has per-step work (``--launch composed``), how often the loop looks at the sources while it waits [s].
SOURCE_POLL_S = 0.0002
#: Once a held call of the user's code moved the clock to the guard's thread (``table_plant.held_call``): the
#: longest the plant's former thread, come back, waits for that thread to end the run [s] (the watchdog's trip and
#: the ramp to neutral take well under it), and how long the guard's thread, the run over, waits for the former
#: thread to come back before it ends the process without it [s].
HELD_RUN_S = 120.0
HELD_BACK_S = 0.5
#: Lockstep: the longest call of the user's code in the plant's thread before the guard takes the clock over [s]
#: (``answer_timeout`` where shorter): the plant's status goes out every second from that thread, and the launcher
#: takes 5 s without one for a plant that is gone; on the guard's thread the run then ends as lockstep's watchdog
#: says (no answer within ``answer_timeout``).
HELD_LOCKSTEP_S = 2.0


class TablePlantNode(Node):
    """Publishes /table/state and /experiment/status; subscribes /controller/command, /structure/disturbance and
    /experiment/progress."""

    def __init__(self, **kwargs) -> None:
        super().__init__('table_plant', **kwargs)
        self.mode = declare(self, 'mode', 'nde', 'bare table disturbed by u_d (nde), carrying the structure '
                            '(mounted), or bare and undisturbed (bare, for identification)',
                            choices=('nde', 'mounted', 'bare'))
        self.clock_mode = declare(self, 'clock', 'wall', 'clock of the run', choices=('wall', 'lockstep'))
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        self.steps = declare(self, 'steps', 40000, 'steps of the run (the reference length)', 1, 10**8)
        table = TableParameters(**declare_fields(self, TableParameters))
        noise = SensorNoise(
            displacement_std=declare(self, 'noise_displacement_std', 0.0, 'displacement noise std [m]', 0.0, 1.0),
            acceleration_std=declare(self, 'noise_acceleration_std', 0.0, 'acceleration noise std [m/s^2]',
                                     0.0, 100.0),
            seed=declare(self, 'noise_seed', 1, 'seed of the measurement noise', 0, 2**31 - 1))
        stroke = declare(self, 'stroke', 0.3, 'stroke limit [m]', 1e-4, 10.0)
        substeps = declare(self, 'substeps', 10, 'sub-steps of a step in which a mounted spring yields', 1, 1000)
        structure = declare_structure(self) if self.mode == 'mounted' else None
        model_file = declare_structure_model(self) if self.mode == 'mounted' else ''
        table_model = declare(self, 'table_model', '', 'a physical table model file (YAML, docs/fidelity.md) '
                              'instead of the equivalent table; "" = none')
        self._storey_every = declare_storey_every(self) if model_file else 0
        default_peers = 4 if self.mode == 'nde' else 3
        self.state_subscribers = declare(self, 'state_subscribers', default_peers,
                                         'subscribers of /table/state to wait for (controller, structure in nde, '
                                         'scorer, recorder)', 0, 100)
        self.command_subscribers = declare(self, 'command_subscribers', 2, 'subscribers of /controller/command '
                                           'to wait for (this plant, recorder)', 0, 100)
        self.peer_timeout = declare(self, 'peer_timeout', 30.0, 'time to wait for the peers [s]', 0.1, 3600.0)
        self.settle = declare(self, 'settle', 0.5, 'wait after discovery before step 0 [s]', 0.0, 60.0)
        self.linger = declare(self, 'linger', 1.0, 'time to stay up after the end [s]', 0.0, 60.0)
        answer_timeout = declare(self, 'answer_timeout', 5.0, 'lockstep: abort when an answer is later than this '
                                 '[s]', 0.01, 3600.0)
        progress_peers = declare(self, 'progress_peers', ['recorder', 'scorer'], 'nodes that must receive every '
                                 'message (their progress paces lockstep; their silence aborts the run)')
        progress_timeout = declare(self, 'progress_timeout', 1.0, 'wall clock: longest silence of a progress peer '
                                   'during the run (lockstep: answer_timeout) [s]', 0.05, 3600.0)
        window = declare(self, 'lockstep_window', 500, 'lockstep: most steps ahead of the slowest progress peer '
                         '(below the 1000-deep queues of the per-step topics)', 1, 900)
        self.run_id = declare(self, 'run_id', '', 'identity of this run ("" = a new one)') or new_run_id()
        self.end_file = declare(self, 'end_file', '', 'where to write the end of the run (state, reason, step, exit '
                                'status) as JSON, for a launcher that cannot count on hearing it ("" = nowhere)')
        self.tag = run_tag(self.run_id)
        self.warmup_tag = warmup_tag(self.run_id)
        safety = declare_safety(self)
        backend = declare(self, 'table_backend', 'simulated', 'the table: the model in this process, or a '
                          'real-time target over UDP', choices=BACKENDS)
        target = declare(self, 'target', '127.0.0.1:9870', 'udp backend: the target\'s HOST:PORT')
        target_timeout = declare(self, 'target_timeout', 0.0005, 'udp backend, wall clock: longest wait for the '
                                 'measurement of a step [s] (lockstep waits answer_timeout)', 1e-5, 1.0)
        self.dt = 1.0 / rate
        self.nde = self.mode == 'nde'
        if backend == 'udp':
            if self.mode == 'mounted':
                raise ValueError('table_backend udp: the mounted mode needs a target carrying the structure; '
                                 'use mode nde or bare with the stand-in target')
            host, port = parse_address(target)
            self.table = UDPTable(host, port, target_timeout if self.clock_mode == 'wall' else answer_timeout)
        else:
            if model_file:          # a structure of its own, carried by partitioning (TablePlant)
                structure = read_structure_model(model_file).build(self.dt, substeps)
            if table_model:         # a physical table carries any structure by partitioning
                if isinstance(structure, StructureParameters):
                    structure = SDOFStructure(structure, self.dt, substeps=substeps)
                plant = PhysicalTable(read_table_model(table_model), self.dt, stroke=stroke, structure=structure)
            else:
                plant = TablePlant(table, self.dt, structure=structure, noise=noise, stroke=stroke,
                                   substeps=substeps)
            self.table = SimulatedTable(plant)
        initial_command = declare(self, 'initial_command', 0.0, 'the command of step 0, before any state is '
                                  'answered: the controller\'s initial_command() [m]', -1.0, 1.0)
        self.controller_name = declare(self, 'controller_name', 'nsbc_controller', 'how the messages name the '
                                       'controller that answers ("controller my_controller.py"; "" = an external '
                                       'node, named by its own name when the run starts)')
        warmup_steps = declare(self, 'warmup_steps', WARMUP_STEPS, 'wall clock: before step 0, each answering '
                               'node answers this many states of the neutral table in time, at most half the '
                               'watchdog\'s limit late in a row between them, or the run is refused (0 = no '
                               'warm-up)', 0, 100000)
        self.clock_cpu = declare(self, 'clock_cpu', -1, 'wall clock: the CPU the clock loop\'s thread runs on (-1 = '
                                 'where the scheduler puts it); the launcher names one for an external controller '
                                 'node of this machine, which runs there too (controller_context.json "cpu")',
                                 -1, 4095)
        warmup_timeout = declare(self, 'warmup_timeout', WARMUP_TIMEOUT_S, 'wall clock: the longest warm-up '
                                 'before a node that has not kept up is refused [s]', 0.01, 600.0)
        self.loop = ExperimentLoop(self.table, LoopSettings(
            steps=self.steps, dt=self.dt, nde=self.nde, clock=self.clock_mode, safety=safety,
            answer_timeout=answer_timeout, progress_peers=tuple(progress_peers), progress_timeout=progress_timeout,
            lockstep_window=window, initial_command=initial_command,
            controller_name=self.controller_name or 'controller (external node)', warmup_steps=warmup_steps,
            warmup_timeout=warmup_timeout))
        self.done = False
        self.exit_code = 0
        self._write_state = TABLE_STATE.writer('table').write   # CDR bytes in place (shake_table_graph.wire)
        self._read_command, self._read_disturbance = CONTROLLER_COMMAND.read, STRUCTURE_DISTURBANCE.read
        self._status = ExperimentStatus()
        self._status.run = self.tag
        self._status.run_id = self.run_id
        self._created = time.time()
        self._others: dict[int, ExperimentStatus] = {}      # the latest status of every other run seen
        self._foreign = 0                                    # messages of other runs ignored
        self._warnings: list[str] = []                       # for the run's summary
        self._clock_pinned: int | None = None                # the CPU the clock loop was pinned to (clock_cpu)
        self._signals_seen = 0                               # SIGINT/SIGTERM already answered
        self._graph_publishers: dict[str, int] = {}          # of each answer topic when the run started
        self._settle_until: float | None = None
        self._two_publishers_since: float | None = None    # when a second command publisher was first seen
        self._t_start = time.monotonic()
        self._tick_times: list[float] = []
        self._late_in_window = 0

        self.state_pub = StepPublisher(self, TableState, STATE_TOPIC, step_qos())   # intra-process too
        self.storey_pub = (self.create_publisher(StoreyResponse, STOREYS_TOPIC, step_qos())
                           if self._storey_every else None)
        self._storeys = StoreyResponse()
        self.status_pub = self.create_publisher(ExperimentStatus, STATUS_TOPIC, latched_qos())
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.cmd_sub = subscribe_step(self, ControllerCommand, COMMAND_TOPIC, self._on_command, step_qos())
        self.dist_sub = (subscribe_step(self, StructureDisturbance, DISTURBANCE_TOPIC, self._on_disturbance,
                                        step_qos()) if self.nde else None)
        self.create_subscription(RunProgress, PROGRESS_TOPIC, self._on_progress, 100)
        self.create_subscription(ExperimentStatus, STATUS_TOPIC, self._on_status, latched_qos())
        self.create_subscription(NodeFault, FAULT_TOPIC, self._on_fault, latched_qos())
        #: where the controller's nonlinear signal is among its diagnostics (ControllerSignals), None = not reported
        self._sigma_at: int | None = None
        self.create_subscription(ControllerSignals, SIGNALS_TOPIC, self._on_signals, latched_qos())
        self._publish_status(RunState.WAITING, 'waiting for peers', 0)
        self._wait_timer = self.create_timer(0.05, self._wait_for_peers)
        self._run_timers: list = []
        self.get_logger().info(f'table_plant ready: run {self.run_id}, mode={self.mode}, clock={self.clock_mode}, '
                               f'{rate:g} Hz, {self.steps} steps')

    # -- life cycle --------------------------------------------------------------------------------------
    @property
    def finishing(self) -> bool:
        """True once a run is being ended (ramp, ABORTED or FINISHED): the process should let it end."""
        return self.loop.state is not RunState.WAITING and self.loop.state is not RunState.RUNNING

    def _publish_status(self, state: RunState, reason: str, step: int) -> None:
        s = self._status
        if state is RunState.WAITING:       # stamped with the plant's creation: the earlier of two waiting plants
            s.header.stamp.sec, s.header.stamp.nanosec = int(self._created), int(self._created % 1.0 * 1e9)
        else:
            s.header.stamp = self.get_clock().now().to_msg()
        s.state = int(state)
        s.reason = reason
        s.step = step
        s.total_steps = self.steps
        self.status_pub.publish(s)

    def _emit(self) -> None:
        """Publish the loop's state changes; at the end, stay up ``linger`` s and until the peers have acked."""
        for change in self.loop.transitions():
            self._publish_status(change.state, change.reason, change.step)
            log = self.get_logger()
            if change.state is RunState.WAITING:
                log.info(change.reason)
            elif change.state is RunState.RUNNING:
                log.info('all peers matched: running')
                self._start_run_timers()
            elif change.state is RunState.STOPPING:
                self._cancel_run_timers()
                log.error(f'INTERLOCK at step {change.step}: {change.reason}; ramping the table input '
                          f'{self.loop.ramp_start * 1e3:+.1f} mm to neutral over {self.loop.ramp_time:g} s')
            else:
                self._cancel_run_timers()
                self._wait_timer.cancel()
                (log.info if change.state is RunState.FINISHED else log.error)(
                    f'{change.state.name.lower() if change.state is RunState.FINISHED else "ABORTED"} at step '
                    f'{change.step}: {change.reason} ({self.loop.late_steps} steps with late answers)')
                self.exit_code = self.loop.exit_code
                self._write_end(change)
                # A run that never took a step has nothing in flight: the acknowledgements are all it waits for.
                linger = self.linger if change.step > 0 else 0.0
                self.create_timer(max(linger, 0.01), self._finish)

    def _write_end(self, change) -> None:
        """The end of the run into ``end_file`` (atomically): the launcher's record of it when the status did not
        reach anyone before the nodes ended (DDS discovery can take seconds on a busy machine)."""
        if not self.end_file:
            return
        import json
        import os
        path = self.end_file
        try:
            with open(path + '.tmp', 'w') as f:
                json.dump({'run_id': self.run_id, 'state': change.state.name.lower(), 'reason': change.reason,
                           'step': change.step, 'exit_code': self.loop.exit_code,
                           'late_steps': self.loop.late_steps, 'warnings': self._warnings + loop_warnings(),
                           'warmup': self.loop.warmup_summary if self.loop.settings.warmup_steps else None,
                           'clock_cpu': self._clock_pinned}, f)
            os.replace(path + '.tmp', path)
        except OSError as err:
            self.get_logger().error(f'cannot write the end of the run to {path}: {err}')

    def _finish(self) -> None:
        if not self.done:
            finish_when_acked(self, [self.state_pub, self.status_pub])

    def _missing_peers(self) -> list[str]:
        missing = []
        if self.state_pub.get_subscription_count() < self.state_subscribers:
            missing.append(f'{STATE_TOPIC} subscribers {self.state_pub.get_subscription_count()}/'
                           f'{self.state_subscribers}')
        command_subscribers = self.count_subscribers(COMMAND_TOPIC) + local_subscriptions(COMMAND_TOPIC)
        if command_subscribers < self.command_subscribers:
            missing.append(f'{COMMAND_TOPIC} subscribers {command_subscribers}/'
                           f'{self.command_subscribers} (this plant, recorder)')
        if self.cmd_sub.get_publisher_count() < 1:
            missing.append(f'{COMMAND_TOPIC} publisher ({self.loop.controller_name})')
        if self.nde and self.dist_sub.get_publisher_count() < 1:
            missing.append(f'{DISTURBANCE_TOPIC} publisher (numerical_structure)')
        if not self.table.ready():
            missing.append(f'{self.table.hardware_id} (no answer to the handshake)')
        return missing

    def _on_status(self, msg: ExperimentStatus) -> None:
        if msg.run != self.tag:
            self._others[msg.run] = msg

    def _domain_holder(self) -> str | None:
        """The other experiment that holds this ROS domain, described, or None.

        It holds the domain when its table is being driven, or when it was waiting before this one; a table_plant
        whose status has not arrived within the settle time holds it too (it cannot be told apart from one that
        is running).
        """
        mine = self._created
        for other in self._others.values():
            state = RunState(other.state)
            waiting_first = (state is RunState.WAITING
                             and other.header.stamp.sec + 1e-9 * other.header.stamp.nanosec < mine)
            if state in _HOLDING or waiting_first:
                return (f'experiment {other.run_id} ({state.name.lower()}, step {other.step} of '
                        f'{other.total_steps})')
        plants = self.count_publishers(STATE_TOPIC)
        settled = self._settle_until is not None and time.monotonic() >= self._settle_until
        if plants > 1 and settled and not any(RunState(o.state) in (RunState.FINISHED, RunState.ABORTED)
                                              for o in self._others.values()):
            return f'another table_plant ({plants} publishers of {STATE_TOPIC}, no status received from it)'
        return None

    def _wait_for_peers(self) -> None:
        if self.loop.state is not RunState.WAITING and not self.loop.warming:
            self._wait_timer.cancel()
            return
        holder = self._domain_holder()
        if holder is not None:
            self.loop.trip(f'the ROS domain (ROS_DOMAIN_ID={self.context.get_domain_id()}) is held by {holder}: '
                           'wait for it to end or give this run another ROS_DOMAIN_ID', EXIT_PEERS,
                           time.perf_counter())
            self._emit()
            return
        # two controllers (or structures) would drive one table: never mixed, refused before it moves
        for topic, sub, role in self._answers():
            publishers = self._answer_publishers(topic, sub)
            if publishers > 1:
                names = self._publisher_names(topic)
                if self._two_publishers_since is None:
                    self._two_publishers_since = time.monotonic()
                if 'an unnamed node' in names and time.monotonic() - self._two_publishers_since < NAMES_WAIT_S:
                    return        # DDS tells a publisher's node a little after the publisher: wait to name them
                self.loop.trip(f'{publishers} nodes publish {topic} ({", ".join(names)}): a run takes one '
                               f'{role}; stop the others', EXIT_PEERS, time.perf_counter())
                self._emit()
                return
        self._two_publishers_since = None
        if self.loop.warming:        # the warm-up is before the run: another experiment or a second answering
            return                   # node is refused as before it (exit 4), not tripped as during it
        missing = self._missing_peers()
        if missing:
            self._settle_until = None
            if time.monotonic() - self._t_start > self.peer_timeout:
                self.loop.trip(f'peers missing after {self.peer_timeout:g} s: ' + '; '.join(missing), EXIT_PEERS,
                               time.perf_counter())
                self._emit()
            return
        if self._settle_until is None:
            self._settle_until = time.monotonic() + self.settle
            return
        if time.monotonic() < self._settle_until:
            return
        if not self.controller_name:         # an external controller: named by its node from now on
            names = self._publisher_names(COMMAND_TOPIC)
            if len(names) == 1 and names[0] != 'an unnamed node':
                self.loop.name_controller(f'controller {names[0]}')
        self.loop.start(time.perf_counter())
        self._emit()

    def _answers(self) -> tuple:
        """(topic, subscription, role) of each answer the run takes from exactly one node."""
        answers = ((COMMAND_TOPIC, self.cmd_sub, 'controller'), (DISTURBANCE_TOPIC, self.dist_sub, 'structure'))
        return answers if self.nde else answers[:1]

    def _answer_publishers(self, topic: str, sub) -> int:
        """The publishers that can drive the table through an answer topic.

        Through the middleware: the more of those matched to the plant's subscription and those the ROS graph
        knows (the two come from different discovery events and can differ for a moment). The refusal once counted
        the matched ones and the interlock compared with the graph's count at the start: a second controller the
        graph knew but the subscription had not yet matched passed both, and the run went on with two controllers
        (``test_a_second_controller_the_graph_knows_before_the_plant_matched_it_is_refused``). In the process (the
        grouped launch): the process's own, since a stranger's messages cannot reach that subscription.
        """
        if in_process(sub):
            return sub.get_publisher_count()
        return max(sub.get_publisher_count(), self.count_publishers(topic))

    def _start_run_timers(self) -> None:
        # what the ROS graph had at the start (the refusal saw to one that can drive the table): a publisher that
        # appears while the run is under way trips the interlock, one that can reach the table or not. The run can
        # start on the subscription's match before the graph has heard of that same publisher (two discovery
        # events): counted from the graph alone, the expectation was 0 and the graph's catching up tripped a run
        # with one controller (test_a_controller_the_graph_hears_of_after_the_start_is_not_a_second_one)
        self._graph_publishers = {topic: max(self.count_publishers(topic), sub.get_publisher_count())
                                  for topic, sub, _ in self._answers()}
        self._run_timers = [self.create_timer(0.05, self._check_peers),
                            self.create_timer(0.02, self._check_loop),
                            self.create_timer(1.0, self._progress_report)]

    def _cancel_run_timers(self) -> None:
        for timer in self._run_timers:
            timer.cancel()
        self._run_timers = []

    def _publisher_names(self, topic: str) -> list[str]:
        """The nodes that publish ``topic``, as DDS tells them ('an unnamed node' where it does not yet)."""
        return sorted('an unnamed node' if '_NODE_NAME_UNKNOWN_' in i.node_name
                      else f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                      for i in self.get_publishers_info_by_topic(topic))

    def _check_peers(self) -> None:
        """A peer that leaves during the run (its process died or was stopped) aborts it; so does a second
        publisher of the commands or the disturbances that appears while it runs (a controller of another session
        with this run's tag would drive the table beside this one's)."""
        if self.loop.state is not RunState.RUNNING:
            return
        missing = self._missing_peers()
        if missing:
            self.loop.trip(f'peer lost at step {self.loop.k}: ' + '; '.join(missing), EXIT_WATCHDOG,
                           time.perf_counter())
            self._emit()
            return
        for topic, sub, _ in self._answers():
            if self._answer_publishers(topic, sub) > 1 or self.count_publishers(topic) > self._graph_publishers[topic]:
                names = self._publisher_names(topic)
                self.loop.trip(f'a second publisher of {topic} appeared at step {self.loop.k} ({", ".join(names)}): '
                               'a run takes one; the interlock ramps the table', EXIT_WATCHDOG, time.perf_counter())
                self._emit()
                return

    def _check_loop(self) -> None:
        self.loop.check(time.perf_counter())
        self._emit()

    # -- what arrives -------------------------------------------------------------------------------------
    def _foreign_message(self) -> None:
        self._foreign += 1
        if self._foreign == 1:
            self.get_logger().warning('messages of another experiment on this ROS domain: ignored (they carry '
                                      'another run tag)')

    def _answer_of_the_run(self, tag: int) -> bool:
        """Whether an answer with ``tag`` is for the loop: the run's, or the warm-up's while it lasts (a warm-up
        answer that comes after it is dropped; another run's is counted and ignored)."""
        if tag == self.tag:
            return True
        if tag == self.warmup_tag:
            return self.loop.warming
        self._foreign_message()
        return False

    def _on_command(self, raw: bytes) -> None:
        msg = self._read_command(raw)
        if msg.run != self.tag and not self._answer_of_the_run(msg.run):     # (the run's own: no call, 1 kHz)
            return
        at = self._sigma_at
        sigma = msg.diagnostics[at] if at is not None and at < len(msg.diagnostics) else 0.0
        self.loop.command_answer(msg.step, msg.command, msg.feedforward, msg.next_feedforward, msg.feedback, sigma,
                                 msg.diagnostics)

    def _on_signals(self, msg: ControllerSignals) -> None:
        """The names of the controller's diagnostics: the interlock on the nonlinear signal reads it by name, and
        the limits on diagnostics (``diagnostic.NAME``) are bound to them."""
        if msg.run == self.tag:
            names = list(msg.names)
            self._sigma_at = names.index('nonlinear_signal') if 'nonlinear_signal' in names else None
            unguarded = self.loop.monitor.set_diagnostic_names(names)
            if unguarded:
                self.get_logger().warning(unguarded)
                self._warnings.append(unguarded)          # and in the run's summary (the end record)

    def _on_disturbance(self, raw: bytes) -> None:
        msg = self._read_disturbance(raw)
        if msg.run != self.tag and not self._answer_of_the_run(msg.run):     # (the run's own: no call, 1 kHz)
            return
        self.loop.disturbance_answer(msg.step, msg.disturbance)

    def _on_fault(self, msg: NodeFault) -> None:
        if msg.run == self.tag:          # a peer cannot go on: the interlock, with its reason
            self.loop.trip(f'{msg.node} failed at step {msg.step}: {msg.reason}', EXIT_WATCHDOG, time.perf_counter())
            self._emit()

    def _on_progress(self, msg: RunProgress) -> None:
        if msg.run == self.tag:
            self.loop.progress(msg.node, msg.steps, time.perf_counter())

    # -- the clock ---------------------------------------------------------------------------------------
    def drive(self, executor, stop, context=None) -> None:
        """The clock: take each tick when :meth:`ExperimentLoop.due` says so, spin the executor in between.

        rclpy's timers re-arm relative to the late callback and lose ticks (docs/architecture.md, "History"), so
        the loop keeps its own absolute deadlines. Before a wall-clock tick
        finds an answer late, the answers already queued (a descheduled process, or the other nodes of a
        composed process) are taken.

        Where nodes of this process answer with the user's code inside the tick (``shake_table_graph.intra
        .InlineCall``), a :class:`~table_plant.held_call.HeldCallGuard` watches them: a call held past the
        watchdog's time (lockstep: :data:`HELD_LOCKSTEP_S`) moves the clock to the guard's thread
        (:meth:`_take_the_clock`), and this thread, should the call return, leaves the rest of the run to it.
        """
        calls = inline_calls()
        if not calls:
            self._drive(executor, stop, context)
            return
        limit = (self.loop.settings.safety.watchdog_steps * self.dt if self.clock_mode == 'wall'
                 else min(self.loop.settings.answer_timeout, HELD_LOCKSTEP_S))
        self._drive_args = (executor, stop, context)
        self._clock_moved = threading.Event()     # the guard's thread has the clock and has ended the run
        self._held_back = threading.Event()       # the held call returned and this thread left the clock
        guard = HeldCallGuard(calls, limit, self._take_the_clock)
        try:
            self._drive(executor, stop, context)
        except HeldCallReturned:
            self._held_back.set()
            # the guard's thread runs the rest of the run (the watchdog trips, the ramp is bounded); then this
            # thread ends the process as usual
            if not self._clock_moved.wait(HELD_RUN_S):
                self.get_logger().error(f'the clock moved to another thread has not ended the run within '
                                        f'{HELD_RUN_S:g} s')
        finally:
            guard.close()

    def _take_the_clock(self, call, held_s: float) -> None:
        """On the guard's thread: a call of the user's code has held the plant's thread for ``held_s``. This thread
        runs the clock from here (the held controller's answers are missing: the watchdog trips and the table
        ramps to neutral); if the held thread has not come back once the run is over, the process ends here."""
        sys.setswitchinterval(SWITCH_S)          # a controller spinning in Python hands the interpreter over
        said = (f'{call.name}: its update has not returned for {held_s * 1e3:.0f} ms (step {self.loop.k - 1}): the '
                'clock goes on without it')
        self.get_logger().error(said)
        self._warnings.append(said)
        executor, stop, context = self._drive_args
        try:
            self._drive(executor, stop, context)
        finally:
            self._clock_moved.set()
        if self._held_back.wait(HELD_BACK_S):
            return                              # the plant's thread ends the process
        # Still held (an endless loop, a blocking call): the run is over, its end published and acknowledged;
        # the process cannot end through its main thread, so it ends here, after its nodes are closed.
        from shake_table_graph.runtime import close_nodes
        import faulthandler
        code = self.exit_code or EXIT_WATCHDOG
        self.get_logger().error(f'{call.name}: still held in its update after the run; the process ends without it '
                                f'(exit {code})')
        faulthandler.dump_traceback_later(HELD_BACK_S * 10, exit=True)
        try:
            close_nodes(list(executor.get_nodes()), executor, stop)
            if context is not None:
                context.try_shutdown()
        except Exception as err:  # noqa: BLE001 - ending anyway
            print(f'table_plant: teardown after a held call: {type(err).__name__}: {err}', file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)

    def _drive(self, executor, stop, context=None) -> None:
        """The clock loop of :meth:`drive` (on the guard's thread once a call held the plant's)."""
        import rclpy
        loop = self.loop
        clock = time.perf_counter
        spins = 0
        cpu0 = time.process_time()
        wall = self.clock_mode == 'wall'
        running = RunState.RUNNING
        # The answers come inside the state's publish and the executor has no per-step work (grouped launch)
        quiet_executor = loop_only() and in_process(self.cmd_sub) and (self.dist_sub is None
                                                                       or in_process(self.dist_sub))
        # Answers made outside this thread (a controller of the user's in a process of its own): taken before
        # each look at the clock, and waited for with select where the loop would sleep.
        sources = answer_sources()
        tick = TICK
        answer_period = self.dt if wall else float('inf')
        iterations = 0
        if wall and self.clock_cpu >= 0:
            self._pin_clock()
        serviced = clock()
        while not self.done:
            # rclpy.ok takes a lock and calls into rcl: 5 % of this thread's Python at two iterations a step
            if not iterations & 31 and not rclpy.ok(context=context):
                break
            iterations += 1
            if stop and self._on_signal(stop):
                break
            if loop.active:
                for source in sources:
                    source.take()
                now = clock()
                if loop.due(now):
                    if wall and loop.state is running and not loop.answers_in():
                        drain = 0
                        while not loop.answers_in() and drain < 8:
                            executor.spin_once(timeout_sec=0.0)
                            for source in sources:
                                source.take()
                            drain += 1
                    now = clock()
                    tick.answer_by = now + answer_period     # (intra.TICK: for the nodes answering inside it)
                    record = loop.tick(now)
                    if record is not None:
                        self._publish_state(record)
                    if loop.state is not running or loop.changed:
                        self._emit()
                    if now - serviced >= SERVICE_PERIOD:
                        # Behind its clock the loop ticks back to back and would never reach the waits below: the
                        # executor - the interlock timers, the peers' progress - still gets its turn. Without it
                        # a loop slowed past real time (a dead peer's shared-memory port made each publish cost
                        # 1-2 ms) ran to "finished" with the recorder killed and no interlock checked. The
                        # time-based interlocks are checked here too, whatever the executor has queued.
                        self._check_loop()
                        for _ in range(SERVICE_EVENTS):
                            executor.spin_once(timeout_sec=0.0)
                        serviced = clock()
                    continue
                if loop.quiet_until_tick(now) and quiet_executor:
                    # The answers come inside the state's publish (shake_table_graph.intra); what the executor has
                    # (progress reports, timers: ~100 events a second) waits to the deadline. A sleep costs 12 us of
                    # CPU, an idle spin_for 55. Answers from a source (a controller's process) are taken at the
                    # deadline too: waking for each as it comes cost 15-30 us of CPU a step (bench/loop_timing.py).
                    time.sleep(loop.wait_time(now))
                    executor.spin_once(timeout_sec=0.0)
                elif loop.quiet_until_tick(now):   # every event until the deadline in one call into the executor
                    spin_for(executor, loop.wait_time(now))
                elif sources and quiet_executor:   # the source's answer wakes the loop; the executor within 1 ms
                    self._wait_for_sources(sources, min(loop.wait_time(now), 0.001))
                    executor.spin_once(timeout_sec=0.0)
                elif sources:                      # the executor has per-step work: back at each event, and
                    # to the sources every SOURCE_POLL_S (they are taken at the top of the loop)
                    executor.spin_once(timeout_sec=min(loop.wait_time(now), SOURCE_POLL_S))
                else:                              # the next answer may make the tick due: back at each event
                    executor.spin_once(timeout_sec=loop.wait_time(now))
                serviced = now                     # the executor had its turn
                spins += 1
            else:
                executor.spin_once(timeout_sec=0.01)
        self.get_logger().info(f'clock loop: {spins} spins for {loop.k} steps, '
                               f'{time.process_time() - cpu0:.2f} s CPU')

    def _pin_clock(self) -> None:
        """Pin the thread that drives the clock to ``clock_cpu`` (``shake_table_graph.cpu``: an answering node
        there is paused with the plant, not behind it); where it cannot be, the run goes on unpinned and says so."""
        if pin_thread(self.clock_cpu) is None:
            said = (f'clock_cpu {self.clock_cpu}: the clock loop cannot be pinned there (not a CPU this process may '
                    'run on, or no affinity on this platform): it runs where the scheduler puts it')
            self.get_logger().warning(said)
            self._warnings.append(said)
        else:
            self._clock_pinned = self.clock_cpu
            self.get_logger().info(f'clock loop pinned to CPU {self.clock_cpu}')

    @staticmethod
    def _wait_for_sources(sources, timeout: float) -> None:
        """Wait up to ``timeout`` s for an answer source's descriptor to become readable, and take its answers."""
        there = [source.expect() for source in sources]       # every one told, before any wait
        if any(there):
            for source in sources:
                source.take()
            return
        fds = [fd for fd in (source.fileno() for source in sources) if fd >= 0]
        if not fds:
            time.sleep(timeout)
            return
        readable, _, _ = select.select(fds, [], [], timeout)
        for source in sources:
            if source.fileno() in readable:
                source.take(readable=True)

    def _on_signal(self, stop) -> bool:
        """SIGINT/SIGTERM: the interlock during the run, the end of a run that has not started; True to stop the
        clock loop at once (a further signal once the table is at rest: the run has ended).

        A further signal during the ramp to neutral never cuts it - a cut ramp is a jump of the table - it is
        answered with a line saying that the ramp is being completed."""
        state = self.loop.state
        if state is RunState.RUNNING and not self.loop.warming:
            self.loop.trip(f'{stop.signal_name} received', EXIT_SIGNAL, time.perf_counter())
            self._emit()
            self._signals_seen = stop.count
        elif state is RunState.WAITING or self.loop.warming:
            self.loop.trip(f'{stop.signal_name} received before the run started', EXIT_SIGNAL, time.perf_counter())
            self._emit()
            self._signals_seen = stop.count
        elif state is RunState.STOPPING:
            if stop.count > self._signals_seen:
                self._signals_seen = stop.count
                left = self.loop.ramp_steps_left
                self.get_logger().warning(
                    f'{stop.signal_name} again: the ramp to neutral is not cut (a cut ramp is a jump of the table); '
                    f'waiting for its last {left} steps ({left * self.loop.dt:.2f} s)')
        elif stop.count > max(1, self._signals_seen):
            return True
        return False

    def _publish_state(self, rec: StepRecord) -> None:
        out = rec.output
        if rec.warmup:                  # not a step of the run: the warm-up's tag, and no timing or storeys
            self.state_pub.publish(self._write_state(self.warmup_tag, rec.step, out.displacement, out.acceleration,
                                                     rec.command, 0.0, 0.0, 0.0, 0.0, rec.late, False))
            return
        self.state_pub.publish(self._write_state(self.tag, rec.step, out.displacement, out.acceleration, rec.command,
                                                 rec.disturbance, out.structure_force, out.drift, out.restoring_force,
                                                 rec.late, rec.interlocked))
        if self.storey_pub is not None and rec.step % self._storey_every == 0 and not rec.interlocked:
            resp = self.table.plant.carried_response
            if resp is not None:
                self.storey_pub.publish(fill_storeys(self._storeys, self.tag, rec.step, resp))
        if not rec.interlocked:
            self._tick_times.append(time.perf_counter())
            if rec.late:
                self._late_in_window += 1

    def _progress_report(self) -> None:
        """Once a second while running, ticking or waiting: the status (the launcher's progress and its sign of
        life of the plant) and the loop timing."""
        if self.loop.state is RunState.RUNNING:
            self._publish_status(RunState.RUNNING, '', self.loop.k)
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        """Timing of the last second as diagnostic_msgs/DiagnosticArray, for standard tools to watch."""
        ticks = self._tick_times
        periods = sorted(b - a for a, b in zip(ticks, ticks[1:]))
        status = DiagnosticStatus(name='table_plant: loop timing', hardware_id=self.table.hardware_id)
        status.values = [KeyValue(key='run_id', value=self.run_id), KeyValue(key='foreign_messages',
                                                                             value=str(self._foreign))]
        if periods:
            p50 = periods[len(periods) // 2] * 1e3
            p99 = periods[min(len(periods) - 1, int(0.99 * len(periods)))] * 1e3
            rate = (len(ticks) - 1) / (ticks[-1] - ticks[0]) if ticks[-1] > ticks[0] else 0.0
            status.level = DiagnosticStatus.OK if self._late_in_window == 0 else DiagnosticStatus.WARN
            status.message = f'{rate:.1f} Hz, {self._late_in_window} late steps in the last second'
            status.values += [KeyValue(key=k, value=v) for k, v in (
                ('rate_hz', f'{rate:.2f}'), ('period_p50_ms', f'{p50:.3f}'), ('period_p99_ms', f'{p99:.3f}'),
                ('period_max_ms', f'{periods[-1] * 1e3:.3f}'), ('late_steps', str(self._late_in_window)),
                ('late_steps_total', str(self.loop.late_steps)), ('step', str(self.loop.k)))]
            status.values += [KeyValue(key=k, value=v) for k, v in self.table.statistics().items()]
        out = DiagnosticArray()
        out.header.stamp = self.get_clock().now().to_msg()
        out.status = [status]
        self.diag_pub.publish(out)
        self._tick_times = ticks[-1:]
        self._late_in_window = 0

    def destroy_node(self) -> None:
        self.table.close()             # a target is told that the run is over
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the node until the experiment ends or SIGINT/SIGTERM."""
    return run_node(TablePlantNode, args)


if __name__ == '__main__':
    sys.exit(main())
