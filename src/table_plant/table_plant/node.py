"""The table_plant node: owns the experiment clock (DESIGN.md section 3).

At tick k the node applies the newest command and disturbance, advances the plant core by one period and
publishes ``TableState(step=k)``. The controller (and in NDE mode the numerical structure) answer each state
with the values for step k + 1; an answer that has not arrived by the tick is *late* and the step's
``late_answers`` counts it. A late command is replaced by the controller's stand-in: the known feed-forward of
that step plus the last feedback (sent with the previous answer), and for further late steps the feed-forward
continued along its last slope. Holding the previous command instead would be a 1 ms jump of the command per
step - at 1 m/s, 1 mm per step, which the table's direct acceleration feed-through turns into ~1.5 m/s^2 per mm
when the answers return (and the command-rate interlock would abort). A late disturbance is held.

Clock modes: ``wall`` - a 1 kHz wall timer; ``lockstep`` - step k + 1 runs as soon as the answers to state k are
in (deterministic, as fast as the graph answers; the same physics and code).

Life cycle: WAITING until every peer is matched on every topic (then a short settle), RUNNING, then FINISHED
after the last step of the reference. An interlock (``table_plant.safety``: a limit with the ``abort`` action, a
non-finite value, the answer watchdog, a lost peer, SIGINT/SIGTERM) publishes STOPPING, stops applying answers,
ramps the table input to neutral over ``abort_ramp_time`` on the wall clock (states flagged ``interlocked``), and
then publishes ABORTED with the reason and the step that tripped.

Exit status: 0 finished (or signalled before the run started), 3 limit or non-finite value, 4 peers missing at
the start (or another experiment's nodes on the same ROS domain), 5 watchdog or a peer lost during the run, 6 stopped by SIGINT/SIGTERM during the run, 7 the table
target broke the protocol or reported a fault.

The table itself is a backend (``table_backend``: ``simulated``, the model in this process, or ``udp``, a
real-time target; ``table_plant.backends``); the node does not depend on which. A target measurement that is
late is held (the state repeats the last measurement and counts as late) and the ``table target`` watchdog
counts it like a late answer.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from metrics.graph import (COMMAND_TOPIC, DIAGNOSTICS_TOPIC, DISTURBANCE_TOPIC, STATE_TOPIC, STATUS_TOPIC,
                           latched_qos, stamp_now, step_qos)
from metrics.node_main import finish_when_acked, run_node
from metrics.parameters import declare
from numerical_structure.parameters import declare_structure
from shake_table_msgs.msg import ControllerCommand, ExperimentStatus, StructureDisturbance, TableState
from table_plant.backends import BACKENDS, SimulatedTable, UDPTable
from table_plant.errors import StrokeLimitError, TargetError
from table_plant.models import FIDELITIES, SensorNoise, TableOutput, TableParameters, TablePlant
from table_plant.udp_protocol import parse_address
from table_plant.safety import (ACTIONS, DEFAULT_LIMITS, Limit, NeutralRamp, SafetyMonitor, SafetySettings, Watchdog,
                                watchdog_reason)

#: Exit status of the plant node per way of ending (module docstring).
EXIT_LIMIT, EXIT_PEERS, EXIT_WATCHDOG, EXIT_SIGNAL, EXIT_TARGET = 3, 4, 5, 6, 7


def declare_safety(node: Node) -> SafetySettings:
    """Declare the interlock parameters (``limit_<signal>``, ``limit_<signal>_action``, ramp, watchdog)."""
    limits = {}
    for name, limit in DEFAULT_LIMITS.items():
        bound = declare(node, f'limit_{name}', limit.bound, f'limit of |{name}| [{limit.unit}]', 1e-9, 1e9)
        action = declare(node, f'limit_{name}_action', limit.action, f'action when |{name}| exceeds its limit',
                         choices=ACTIONS)
        limits[name] = Limit(name, bound, limit.unit, action)
    d = SafetySettings()
    return SafetySettings(
        limits=limits,
        ramp_time=declare(node, 'abort_ramp_time', d.ramp_time, 'ramp of the table input to neutral after an '
                          'abort [s]', 1e-3, 60.0),
        watchdog_steps=declare(node, 'watchdog_steps', d.watchdog_steps, 'wall clock: consecutive late answers '
                               'of one peer held before the watchdog aborts [steps]', 1, 100000),
        growth_window=declare(node, 'growth_window', d.growth_window, 'window of the feedback growth detector '
                              '[s]', 1e-3, 60.0),
        growth_factor=declare(node, 'growth_factor', d.growth_factor, 'feedback peak growth per window that '
                              'counts (0 = detector off)', 0.0, 1e3),
        growth_windows=declare(node, 'growth_windows', d.growth_windows, 'consecutive growing windows that '
                               'abort', 1, 1000),
        growth_floor=declare(node, 'growth_floor', d.growth_floor, 'feedback peak below which growth is '
                             'ignored [m]', 0.0, 10.0))


class TablePlantNode(Node):
    """Publishes /table/state and /experiment/status; subscribes /controller/command, /structure/disturbance."""

    def __init__(self, **kwargs) -> None:
        super().__init__('table_plant', **kwargs)
        self.mode = declare(self, 'mode', 'nde', 'bare table disturbed by u_d (nde), carrying the structure '
                            '(mounted), or bare and undisturbed (bare, for identification)',
                            choices=('nde', 'mounted', 'bare'))
        self.clock_mode = declare(self, 'clock', 'wall', 'clock of the run', choices=('wall', 'lockstep'))
        rate = declare(self, 'rate_hz', 1000.0, 'control rate [Hz]', 10.0, 10000.0)
        self.steps = declare(self, 'steps', 40000, 'steps of the run (the reference length)', 1, 10**8)
        table = TableParameters(
            m0=declare(self, 'm0', 200.0, 'table mass [kg]', 1e-3, 1e7),
            c0=declare(self, 'c0', 19.8e3, 'equivalent table damping [N s/m]', 0.0, 1e10),
            k0=declare(self, 'k0', 313.38e3, 'equivalent table stiffness [N/m]', 1e-3, 1e12),
            delay=declare(self, 'delay', 0.004, 'pure delay of the table loop [s]', 0.0, 1.0),
            fidelity=declare(self, 'fidelity', 'equivalent', 'table model', choices=FIDELITIES),
            friction=declare(self, 'friction', 0.0, 'Coulomb friction on the table [N]', 0.0, 1e7),
            friction_velocity=declare(self, 'friction_velocity', 0.005, 'velocity scale of the friction [m/s]',
                                      1e-6, 10.0))
        noise = SensorNoise(
            displacement_std=declare(self, 'noise_displacement_std', 0.0, 'displacement noise std [m]', 0.0, 1.0),
            acceleration_std=declare(self, 'noise_acceleration_std', 0.0, 'acceleration noise std [m/s^2]',
                                     0.0, 100.0),
            seed=declare(self, 'noise_seed', 1, 'seed of the measurement noise', 0, 2**31 - 1))
        stroke = declare(self, 'stroke', 0.3, 'stroke limit [m]', 1e-4, 10.0)
        substeps = declare(self, 'substeps', 10, 'sub-steps of a step in which a mounted spring yields', 1, 1000)
        structure = declare_structure(self) if self.mode == 'mounted' else None
        default_peers = 3 if self.mode == 'nde' else 2
        self.state_subscribers = declare(self, 'state_subscribers', default_peers,
                                         'subscribers of /table/state to wait for (controller, structure in nde, '
                                         'recorder)', 0, 100)
        self.command_subscribers = declare(self, 'command_subscribers', 3, 'subscribers of /controller/command '
                                           'to wait for (this plant, scorer, recorder)', 0, 100)
        self.peer_timeout = declare(self, 'peer_timeout', 30.0, 'time to wait for the peers [s]', 0.1, 3600.0)
        self.settle = declare(self, 'settle', 0.5, 'wait after discovery before step 0 [s]', 0.0, 60.0)
        self.linger = declare(self, 'linger', 1.0, 'time to stay up after the end [s]', 0.0, 60.0)
        self.answer_timeout = declare(self, 'answer_timeout', 5.0, 'lockstep: abort when an answer is later '
                                      'than this [s]', 0.01, 3600.0)
        safety = declare_safety(self)
        backend = declare(self, 'table_backend', 'simulated', 'the table: the model in this process, or a '
                          'real-time target over UDP', choices=BACKENDS)
        target = declare(self, 'target', '127.0.0.1:9870', 'udp backend: the target\'s HOST:PORT')
        target_timeout = declare(self, 'target_timeout', 0.0005, 'udp backend, wall clock: longest wait for the '
                                 'measurement of a step [s] (lockstep waits answer_timeout)', 1e-5, 1.0)
        self.dt = 1.0 / rate
        if backend == 'udp':
            if self.mode == 'mounted':
                raise ValueError('table_backend udp: the mounted mode needs a target carrying the structure; '
                                 'use mode nde or bare with the stand-in target')
            host, port = parse_address(target)
            self.table = UDPTable(host, port, target_timeout if self.clock_mode == 'wall' else self.answer_timeout)
        else:
            self.table = SimulatedTable(TablePlant(table, self.dt, structure=structure, noise=noise,
                                                   stroke=stroke, substeps=substeps))
        self.monitor = SafetyMonitor(safety, self.dt)
        self.nde = self.mode == 'nde'
        self.watchdogs = [Watchdog('nsbc_controller', safety.watchdog_steps)]
        # Lockstep waits answer_timeout for each measurement: one timeout is already too many.
        self.table_watchdog = Watchdog(self.table.hardware_id,
                                       safety.watchdog_steps if self.clock_mode == 'wall' else 0)
        self._last_output = TableOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if self.nde:
            self.watchdogs.append(Watchdog('numerical_structure', safety.watchdog_steps))
        self._ramp_steps = max(1, round(safety.ramp_time / self.dt))
        self._ramp: NeutralRamp | None = None
        self._abort: tuple[str, int, int] | None = None     # reason, exit code, step that tripped
        self._last_input = 0.0                                # command + disturbance entering the loop

        self.done = False
        self.exit_code = 0
        self.k = 0
        self.late_steps = 0
        self._cmd_target, self._cmd = -1, 0.0
        self._standin_base, self._standin_slope = 0.0, 0.0
        self._cmd_feedback, self._cmd_sigma = 0.0, 0.0
        self._dist_target, self._dist = -1, 0.0
        self._state = TableState()
        self._state.header.frame_id = 'table'
        self._status = ExperimentStatus()
        self._running = False
        self._settle_until: float | None = None
        self._next_tick = 0.0
        self._await_since = 0.0
        self._last_answer = 0.0
        self._end_time = None
        self._last_progress = time.monotonic()

        self.state_pub = self.create_publisher(TableState, STATE_TOPIC, step_qos())
        self.status_pub = self.create_publisher(ExperimentStatus, STATUS_TOPIC, latched_qos())
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._tick_times: list[float] = []
        self._late_in_window = 0
        self.cmd_sub = self.create_subscription(ControllerCommand, COMMAND_TOPIC, self._on_command, step_qos())
        self.dist_sub = (self.create_subscription(StructureDisturbance, DISTURBANCE_TOPIC, self._on_disturbance,
                                                  step_qos()) if self.nde else None)
        self._publish_status(ExperimentStatus.WAITING, 'waiting for peers')
        self._t_start = time.monotonic()
        self._wait_timer = self.create_timer(0.05, self._wait_for_peers)
        self._watch_timer = None
        self._peer_timer = None
        self.get_logger().info(f'table_plant ready: mode={self.mode}, clock={self.clock_mode}, '
                               f'{rate:g} Hz, {self.steps} steps')

    # -- life cycle --------------------------------------------------------------------------------------
    @property
    def finishing(self) -> bool:
        """True once a run is being ended (ramp, ABORTED or FINISHED): the process should let it end."""
        return self._ramp is not None or self._end_time is not None

    def _publish_status(self, state: int, reason: str, step: int | None = None) -> None:
        s = self._status
        s.header.stamp = self.get_clock().now().to_msg()
        s.state = state
        s.reason = reason
        s.step = self.k if step is None else step
        s.total_steps = self.steps
        self.status_pub.publish(s)

    def _missing_peers(self) -> list[str]:
        missing = []
        if self.state_pub.get_subscription_count() < self.state_subscribers:
            missing.append(f'{STATE_TOPIC} subscribers {self.state_pub.get_subscription_count()}/'
                           f'{self.state_subscribers}')
        if self.count_subscribers(COMMAND_TOPIC) < self.command_subscribers:
            missing.append(f'{COMMAND_TOPIC} subscribers {self.count_subscribers(COMMAND_TOPIC)}/'
                           f'{self.command_subscribers} (scorer, recorder)')
        if self.cmd_sub.get_publisher_count() < 1:
            missing.append(f'{COMMAND_TOPIC} publisher (nsbc_controller)')
        if self.nde and self.dist_sub.get_publisher_count() < 1:
            missing.append(f'{DISTURBANCE_TOPIC} publisher (numerical_structure)')
        if not self.table.ready():
            missing.append(f'{self.table.hardware_id} (no answer to the handshake)')
        return missing

    def _intruders(self) -> list[str]:
        """Nodes of another experiment on this ROS domain: their answers or states would mix with this run's."""
        found = []
        if self.count_publishers(STATE_TOPIC) > 1:
            found.append(f'{self.count_publishers(STATE_TOPIC)} publishers of {STATE_TOPIC} (another table_plant)')
        if self.cmd_sub.get_publisher_count() > 1:
            found.append(f'{self.cmd_sub.get_publisher_count()} publishers of {COMMAND_TOPIC}')
        if self.nde and self.dist_sub.get_publisher_count() > 1:
            found.append(f'{self.dist_sub.get_publisher_count()} publishers of {DISTURBANCE_TOPIC}')
        return found

    def _wait_for_peers(self) -> None:
        intruders = self._intruders()
        if intruders:
            self._wait_timer.cancel()
            self._end(ExperimentStatus.ABORTED, 'another experiment is running on this ROS domain '
                      f'(ROS_DOMAIN_ID={self.context.get_domain_id()}): ' + '; '.join(intruders)
                      + '; wait for it or give this run another ROS_DOMAIN_ID', code=EXIT_PEERS)
            return
        missing = self._missing_peers()
        waited = time.monotonic() - self._t_start
        if missing:
            if waited > self.peer_timeout:
                self._wait_timer.cancel()
                self._end(ExperimentStatus.ABORTED, f'peers missing after {self.peer_timeout:g} s: '
                          + '; '.join(missing), code=EXIT_PEERS)
            return
        if self._settle_until is None:
            self._settle_until = time.monotonic() + self.settle
            return
        if time.monotonic() < self._settle_until:
            return
        self._wait_timer.cancel()
        self._start()

    def _start(self) -> None:
        self._running = True
        self._publish_status(ExperimentStatus.RUNNING, '')
        self.get_logger().info('all peers matched: running')
        self._peer_timer = self.create_timer(0.05, self._check_peers)
        if self.clock_mode == 'wall':
            self._next_tick = time.perf_counter()     # drive() takes over: absolute deadlines
        else:
            self._last_answer = time.monotonic()
            self._watch_timer = self.create_timer(0.1, self._watchdog)
            self._advance_lockstep()

    def _check_peers(self) -> None:
        """A peer that leaves during the run (its process died or was stopped) aborts it."""
        if not self._running:
            return
        missing = self._missing_peers()
        if missing:
            self.trip(f'peer lost at step {self.k}: ' + '; '.join(missing), EXIT_WATCHDOG)
            return
        intruders = self._intruders()
        if intruders:
            self.trip(f'another experiment joined this ROS domain at step {self.k}: ' + '; '.join(intruders),
                      EXIT_PEERS)

    def _cancel_run_timers(self) -> None:
        for timer in (self._watch_timer, self._peer_timer):
            if timer is not None:
                timer.cancel()

    def trip(self, reason: str, code: int) -> None:
        """The interlock: stop applying answers, publish STOPPING, ramp the table input to neutral.

        Idempotent: only the first trip of a run counts. The ramp runs on the wall clock (``drive``) in both
        clock modes; ABORTED follows when it has reached neutral.
        """
        if not self._running or self._abort is not None:
            return
        self._running = False
        self._abort = (reason, code, self.k)
        self._cancel_run_timers()
        self._publish_status(ExperimentStatus.STOPPING, reason)
        self.get_logger().error(f'INTERLOCK at step {self.k}: {reason}; ramping the table input '
                                f'{self._last_input * 1e3:+.1f} mm to neutral over {self._ramp_steps * self.dt:g} s')
        self._ramp = NeutralRamp(self._last_input, self._ramp_steps)
        self._next_tick = time.perf_counter()

    def _ramp_step(self) -> None:
        """One step of the ramp to neutral: the interlock drives, the answers are ignored."""
        u = self._ramp.next()
        try:
            out = self.table.step(u, 0.0, interlocked=True)
        except (StrokeLimitError, TargetError) as err:
            self.get_logger().error(f'ramp ended by the table: {err}')
            self._ramp.i = self._ramp.steps
        else:
            late = out is None          # a late target measurement: hold the last one
            if not late:
                self._last_output = out
            self._publish_state(self.k, self._last_output, u, 0.0, int(late), interlocked=True)
            self.k += 1
        if self._ramp.done:
            reason, code, step = self._abort
            self._ramp = None
            self._end(ExperimentStatus.ABORTED, reason, code=code, step=step)

    def _end(self, state: int, reason: str, code: int = 0, step: int | None = None) -> None:
        if self._end_time is not None:
            return
        self._running = False
        self._cancel_run_timers()
        indicated = self.monitor.indication_summary()
        if indicated:
            reason = f'{reason}; limits indicated: {indicated}'
        self._publish_status(state, reason, step)
        self.table.close()             # a target learns at once that the run is over (it may reset)
        level = self.get_logger().info if state == ExperimentStatus.FINISHED else self.get_logger().error
        level(f'{"finished" if state == ExperimentStatus.FINISHED else "ABORTED"} at step '
              f'{self.k if step is None else step}: {reason} ({self.late_steps} steps with late answers)')
        self.exit_code = code
        self._end_time = time.monotonic()
        self.create_timer(max(self.linger, 0.01), self._finish)

    def _finish(self) -> None:
        if not self.done:
            finish_when_acked(self, [self.state_pub, self.status_pub])

    # -- answers -----------------------------------------------------------------------------------------
    def _on_command(self, msg: ControllerCommand) -> None:
        target = msg.step + 1
        if target > self._cmd_target:
            self._cmd_target, self._cmd = target, msg.command
            self._cmd_feedback, self._cmd_sigma = msg.feedback, msg.nonlinear_signal
            # Stand-ins should the next answers be late: the known next feed-forward with the last feedback,
            # continued along the feed-forward's slope for further late steps.
            self._standin_base = msg.next_feedforward + msg.feedback
            self._standin_slope = msg.next_feedforward - msg.feedforward
        if self.clock_mode == 'lockstep' and self._running:
            self._advance_lockstep()

    def _on_disturbance(self, msg: StructureDisturbance) -> None:
        target = msg.step + 1
        if target > self._dist_target:
            self._dist_target, self._dist = target, msg.disturbance
        if self.clock_mode == 'lockstep' and self._running:
            self._advance_lockstep()

    def _answers_in(self) -> bool:
        k = self.k
        if k == 0:
            return True
        return self._cmd_target >= k and (not self.nde or self._dist_target >= k)

    def _advance_lockstep(self) -> None:
        while self._running and self._answers_in():
            self._last_answer = time.monotonic()
            self._step()

    def _watchdog(self) -> None:
        if self._running and time.monotonic() - self._last_answer > self.answer_timeout:
            self.trip(f'watchdog: no answer to step {self.k - 1} within {self.answer_timeout:g} s',
                      EXIT_WATCHDOG)

    # -- the wall clock ---------------------------------------------------------------------------------
    def drive(self, executor, stop, context=None) -> None:
        """The 1 kHz wall clock: step at absolute deadlines ``t0 + k dt``, spin the executor in between.

        rclpy's timers re-arm relative to the late callback and lost ~4 % of the ticks in a measurement here
        (9614 instead of 10000 in 10 s); absolute deadlines keep the mean rate exact. A tick that is late by
        more than a period is taken at once (no skipped steps), so the schedule catches up after a stall.
        """
        import rclpy
        dt = self.dt
        clock = time.perf_counter
        spins = 0
        cpu0 = time.process_time()
        while not self.done and rclpy.ok(context=context):
            if stop:
                if self._running:           # a signal mid-run: the interlock takes the table to neutral
                    self.trip(f'{stop.signal_name} received', EXIT_SIGNAL)
                elif (self._ramp is None and self._end_time is None) or stop.count > 1:
                    break                   # before the run, or a second signal during the ramp or linger
            if self._ramp is not None:
                now = clock()
                if now >= self._next_tick:
                    self._next_tick += dt
                    self._ramp_step()
                    continue
                executor.spin_once(timeout_sec=self._next_tick - now)
            elif self._running and self.clock_mode == 'wall':
                now = clock()
                if now >= self._next_tick:
                    # Answers may be queued but not yet taken (a descheduled process, or the other nodes of a
                    # composed process): take what is ready before deciding that an answer is late.
                    drain = 0
                    while not self._answers_in() and drain < 8:
                        executor.spin_once(timeout_sec=0.0)
                        drain += 1
                    # Catching up after a stall of this process: the missed ticks are taken faster than the
                    # period, but each still waits (up to half a period) for its answers - stepping without them
                    # would make the stall of the table's own clock look like late answers from its peers. Half
                    # a period keeps the catch-up at least twice as fast as the clock.
                    if (not self._answers_in() and now - self._next_tick > dt
                            and now - self._await_since < 0.5 * dt):
                        executor.spin_once(timeout_sec=0.0001)
                        continue
                    self._next_tick += dt
                    self._step()
                    self._await_since = clock()
                    continue
                executor.spin_once(timeout_sec=self._next_tick - now)
                spins += 1
            else:
                executor.spin_once(timeout_sec=0.01)
        self.get_logger().info(f'clock loop: {spins} spins for {self.k} steps, '
                               f'{time.process_time() - cpu0:.2f} s CPU')

    # -- the step ----------------------------------------------------------------------------------------
    def _step(self) -> None:
        if not self._running:          # an interlock tripped in a callback while the answers were drained
            return
        k = self.k
        late = 0
        command = self._cmd
        disturbance = self._dist if self.nde else 0.0
        if k > 0:
            cmd_late = self._cmd_target < k
            if cmd_late:
                late += 1
                command = self._standin_base + (k - self._cmd_target - 1) * self._standin_slope
            dist_late = self.nde and self._dist_target < k
            late += dist_late
            if self.clock_mode == 'wall':
                tripped = False
                for watchdog, is_late in zip(self.watchdogs, (cmd_late, dist_late)):
                    tripped |= watchdog.update(is_late)
                if tripped:             # the list is built only then: nothing is allocated per step
                    self.trip(watchdog_reason([w for w in self.watchdogs if w.tripped], k, self.dt), EXIT_WATCHDOG)
                    return
        # Interlock before the step: what is about to be applied never reaches the table if it trips.
        trip = self.monitor.check_inputs(k, command, disturbance, self._cmd_feedback, self._cmd_sigma)
        if trip is not None:
            self.trip(trip.reason, EXIT_LIMIT)
            return
        try:
            out = self.table.step(command, disturbance)
        except StrokeLimitError as err:
            self.trip(str(err), EXIT_LIMIT)
            return
        except TargetError as err:
            self.trip(str(err), EXIT_TARGET)
            return
        self._last_input = command + disturbance
        table_late = out is None
        if table_late:                  # the target's measurement is late: hold the last one, count the step
            out = self._last_output
            late += 1
        if late:
            self.late_steps += 1
        if self.table_watchdog.update(table_late):
            self.trip(self.table_watchdog.reason(k, self.dt), EXIT_WATCHDOG)
            return
        self._last_output = out
        self._publish_state(k, out, command, disturbance, late)
        self.k = k + 1
        trip = None if table_late else self.monitor.check_outputs(k, out.displacement, out.acceleration)
        if trip is not None:
            self.trip(trip.reason, EXIT_LIMIT)
            return
        if self.k >= self.steps:
            self._end(ExperimentStatus.FINISHED, 'reference exhausted')
            return
        self._tick_times.append(time.perf_counter())
        if late:
            self._late_in_window += 1
        mono = time.monotonic()
        if mono - self._last_progress >= 1.0:
            self._last_progress = mono
            self._publish_status(ExperimentStatus.RUNNING, '')
            self._publish_diagnostics()

    def _publish_state(self, k: int, out, command: float, disturbance: float, late: int,
                       interlocked: bool = False) -> None:
        msg = self._state
        stamp_now(msg.header)
        msg.step = k
        msg.displacement = out.displacement
        msg.acceleration = out.acceleration
        msg.command = command
        msg.disturbance = disturbance
        msg.structure_force = out.structure_force
        msg.structure_drift = out.drift
        msg.structure_restoring_force = out.restoring_force
        msg.late_answers = late
        msg.interlocked = interlocked
        self.state_pub.publish(msg)

    def _publish_diagnostics(self) -> None:
        """Timing of the last second as diagnostic_msgs/DiagnosticArray, for standard tools to watch."""
        ticks = self._tick_times
        periods = sorted(b - a for a, b in zip(ticks, ticks[1:]))
        status = DiagnosticStatus(name='table_plant: loop timing', hardware_id=self.table.hardware_id)
        if periods:
            p50 = periods[len(periods) // 2] * 1e3
            p99 = periods[min(len(periods) - 1, int(0.99 * len(periods)))] * 1e3
            rate = (len(ticks) - 1) / (ticks[-1] - ticks[0]) if ticks[-1] > ticks[0] else 0.0
            status.level = DiagnosticStatus.OK if self._late_in_window == 0 else DiagnosticStatus.WARN
            status.message = f'{rate:.1f} Hz, {self._late_in_window} late steps in the last second'
            status.values = [KeyValue(key=k, value=v) for k, v in (
                ('rate_hz', f'{rate:.2f}'), ('period_p50_ms', f'{p50:.3f}'), ('period_p99_ms', f'{p99:.3f}'),
                ('period_max_ms', f'{periods[-1] * 1e3:.3f}'), ('late_steps', str(self._late_in_window)),
                ('late_steps_total', str(self.late_steps)), ('step', str(self.k)))]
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
