"""The experiment loop: the step protocol of one run, without middleware (docs/architecture.md, "Timing protocol").

One :class:`ExperimentLoop` drives one run of the table, whether the answers come from ROS nodes
(``table_plant.node``) or from the cores called in the same loop (``shake_table_experiment.simulation``). It decides,
for every step ``k``:

* **what is applied**: the newest command and disturbance answered for step ``k`` (the answers to state
  ``k - 1``); at step 0 the ``initial_command`` and no disturbance;
* **stand-ins**: a late command is replaced by the known feed-forward of that step plus the last feedback, and for
  further late steps by the feed-forward continued along its last slope (holding the command instead would be a
  1 ms jump per step - at 1 m/s, 1 mm - which the table's acceleration feed-through turns into ~1.5 m/s^2 per mm
  when the answers return); a late disturbance is held;
* **late answers and silences**: ``late`` counts the answers missing at the step (and a late table measurement);
  the per-peer :class:`~table_plant.safety.Watchdog` counts consecutive late answers and trips past its limit;
* **the interlocks** (``table_plant.safety``): the inputs are checked before they are applied, the measured
  outputs after; a limit with the ``abort`` action, a non-finite value, the stroke, a table fault or an external
  trip (a signal, a lost peer) starts the **ramp to neutral** (STOPPING), after which the run is ABORTED;
* **the status**: WAITING, RUNNING, then FINISHED after the last step of the reference, or STOPPING and ABORTED;
* **the warm-up** (wall clock, ``warmup_steps`` > 0): before step 0 the loop ticks on its clock through states of
  the neutral table that are not steps of the run (the table is not stepped; they carry the run's warm-up tag,
  ``shake_table_graph.topics.warmup_tag``) until every answering node has answered ``warmup_steps`` of them in
  time with never more than half the watchdog's limit late in a row between them (:attr:`ExperimentLoop.warmup_late_limit`: 5 of
  10) - the run's own tolerance, with a margin; a node that has not within ``warmup_timeout`` is named and the run
  refused (ABORTED from WAITING, exit 4), the table never moved. A node's cold start - imports, first allocations, the middleware's first
  deliveries, a process not yet scheduled - is spent there, not in the first steps of the test.

Clocks. ``wall``: tick ``k`` is due at ``t0 + k dt`` (absolute deadlines keep the mean rate exact; a tick that is
late is taken at once, so the schedule catches up after a stall). An answer missing at the deadline is late only
once its peer has had a full period since the tick that produced the state it answers, and - when the plant's own
process was paused past the deadline - half a period after the plant resumed: on schedule that is the deadline
itself; while the plant catches up after a stall of its own, each tick waits for its answers up to a period instead
of finding them late, so the plant's stalls and catch-up do not count against its peers. ``lockstep``: a tick is due
as soon as its answers are in (deterministic, as fast as the peers answer) and the nodes that must keep every
message (``progress_peers``: recorder, scorer) have confirmed all but ``lockstep_window`` steps - the back-pressure
that keeps a fast lockstep run from overflowing a slower recorder's queue. The ramp to neutral always runs on the
wall clock.

The adapter calls :meth:`due` / :meth:`tick` with its clock's time, feeds the answers and progress reports in, and
publishes what :meth:`tick` returns and then what :meth:`transitions` lists. Every time is a float in seconds from
any monotonic origin, so tests drive the protocol with made-up times.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

from numerical_structure.errors import StructureRuntimeError
from table_plant.backends import TableBackend
from table_plant.errors import StrokeLimitError, TableParameterError, TargetError
from table_plant.models import TableOutput
from table_plant.safety import NeutralRamp, SafetyMonitor, SafetySettings, Watchdog, watchdog_reason


class RunState(IntEnum):
    """The life cycle of a run; the values are those of ``shake_table_msgs/ExperimentStatus``."""

    WAITING = 0
    RUNNING = 1
    FINISHED = 2
    ABORTED = 3
    STOPPING = 4


#: Exit status of the plant (and of ``shake-table run`` / ``simulate``) per way of ending.
EXIT_FINISHED, EXIT_LIMIT, EXIT_PEERS, EXIT_WATCHDOG, EXIT_SIGNAL, EXIT_TARGET = 0, 3, 4, 5, 6, 7
CLOCKS = ('wall', 'lockstep')
#: An interval between two interlock checks longer than this [s] is a stall of the loop's process, named in a
#: silence's reason (the node checks every 20 ms, and again whenever the loop services its executor).
STALL_S = 0.05
#: The answering peers, in the order of the watchdogs.
CONTROLLER, STRUCTURE = 'nsbc_controller', 'numerical_structure'


@dataclass(frozen=True)
class LoopSettings:
    """What decides the protocol of one run.

    Attributes
    ----------
    steps : int
        Steps of the run (the reference length).
    dt : float
        Control period [s].
    nde : bool
        The numerical structure answers too (its disturbance enters the loop).
    clock : str
        ``wall`` or ``lockstep``.
    safety : SafetySettings
        Limits, watchdog and ramp.
    answer_timeout : float
        Lockstep: the longest time a step may wait for its answers [s].
    progress_peers : tuple of str
        Nodes that report the steps they have received (recorder, scorer): lockstep waits for them, and their
        silence aborts the run in either clock.
    progress_timeout : float
        Wall clock: the longest silence of a progress peer during the run [s] - a recorder silent for longer
        than its queues last is lost to the run. Lockstep waits for a slow peer up to ``answer_timeout``.
    lockstep_window : int
        Lockstep: the most steps the plant may run ahead of the slowest progress peer.
    initial_command : float
        Command of step 0, applied before any answer [m].
    controller_name : str
        How the messages name the controller that answers (``nsbc_controller.registry.answering_name``).
    warmup_steps : int
        Wall clock: the states of the neutral table each answering node must answer in a row, never more than
        half the watchdog's limit late in a row, before step 0 (module docstring); 0 = no warm-up. Lockstep has
        none: it waits for every answer anyway.
    warmup_timeout : float
        The longest warm-up [s]: a node that has not answered ``warmup_steps`` in a row by then is refused.
    """

    steps: int
    dt: float = 0.001
    nde: bool = True
    clock: str = 'wall'
    safety: SafetySettings = field(default_factory=SafetySettings)
    answer_timeout: float = 5.0
    progress_peers: tuple[str, ...] = ()
    progress_timeout: float = 1.0
    lockstep_window: int = 500
    initial_command: float = 0.0
    controller_name: str = CONTROLLER
    warmup_steps: int = 0
    warmup_timeout: float = 2.0

    def validate(self) -> None:
        """Raise TableParameterError naming the setting and its range."""
        if self.steps < 1:
            raise TableParameterError(f'steps must be >= 1, got {self.steps}')
        if not self.dt > 0.0:
            raise TableParameterError(f'dt must be > 0 s, got {self.dt}')
        if self.clock not in CLOCKS:
            raise TableParameterError(f'clock must be one of {CLOCKS}, got {self.clock!r}')
        if not self.answer_timeout > 0.0:
            raise TableParameterError(f'answer_timeout must be > 0 s, got {self.answer_timeout}')
        if not self.progress_timeout > 0.0:
            raise TableParameterError(f'progress_timeout must be > 0 s, got {self.progress_timeout}')
        if self.lockstep_window < 1:
            raise TableParameterError(f'lockstep_window must be >= 1 step, got {self.lockstep_window}')
        if self.warmup_steps < 0:
            raise TableParameterError(f'warmup_steps must be >= 0, got {self.warmup_steps}')
        if not self.warmup_steps * self.dt < self.warmup_timeout:
            raise TableParameterError(f'warmup_timeout must be longer than warmup_steps periods '
                                      f'({self.warmup_steps * self.dt:g} s), got {self.warmup_timeout:g} s')
        self.safety.validate(self.dt)


class StepRecord:
    """One step as the plant reports it (``TableState``). :meth:`ExperimentLoop.tick` reuses one instance: it is
    valid until the next tick."""

    __slots__ = ('step', 'output', 'command', 'disturbance', 'late', 'interlocked', 'warmup')

    def __init__(self) -> None:
        self.step = 0
        self.output: TableOutput | None = None
        self.command = 0.0          # u applied (during the ramp: the whole table input) [m]
        self.disturbance = 0.0      # u_d applied [m]
        self.late = 0               # answers (and table measurement) missing at the step [-]
        self.interlocked = False    # the interlock drove this step (the ramp to neutral)
        self.warmup = False         # a state of the warm-up, not a step of the run (step = its index)


@dataclass(frozen=True)
class Transition:
    """A change of the run's state, to be published after the step that caused it."""

    state: RunState
    reason: str
    step: int


_ZERO = TableOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class ExperimentLoop:
    """The step protocol of one run (module docstring).

    Parameters
    ----------
    table : TableBackend
        The table (simulated or a real-time target).
    settings : LoopSettings
        Steps, clock, interlocks, pacing.

    Attributes
    ----------
    state : RunState
        Where the run is.
    reason, exit_code : str, int
        Why and how it ended (set with FINISHED or ABORTED).
    trip_step : int or None
        The step at which the interlock tripped.
    k : int
        The next step to take (= states reported so far).
    late_steps : int
        Steps with at least one late answer.
    """

    def __init__(self, table: TableBackend, settings: LoopSettings) -> None:
        settings.validate()
        self.table = table
        self.settings = settings
        self.dt = settings.dt
        self.nde = settings.nde
        self._wall = settings.clock == 'wall'
        self.monitor = SafetyMonitor(settings.safety, settings.dt)
        n = settings.safety.watchdog_steps
        self.watchdogs = [Watchdog(settings.controller_name, n)] + ([Watchdog(STRUCTURE, n)] if self.nde else [])
        # Lockstep waits answer_timeout for each measurement: one timeout is already too many.
        self.table_watchdog = Watchdog(table.hardware_id, n if self._wall else 0)
        self._ramp_steps = settings.safety.ramp_steps(settings.dt)
        self.state = RunState.WAITING
        self.reason = ''
        self.exit_code = EXIT_FINISHED
        self.trip_step: int | None = None
        self.k = 0
        self.late_steps = 0
        self._transitions: list[Transition] = []
        self._record = StepRecord()
        self._last_output = _ZERO
        self._last_input = 0.0          # command + disturbance that entered the loop last
        self._ramp: NeutralRamp | None = None
        self._abort: tuple[str, int] = ('', 0)
        # The newest answers: the step each is for, and its values.
        self._cmd_target, self._cmd = 0, settings.initial_command
        self._cmd_feedback = self._cmd_sigma = 0.0
        self._cmd_diagnostics: tuple[float, ...] = ()
        self._standin_base = self._standin_slope = 0.0
        self._dist_target, self._dist = 0, 0.0
        # The clock.
        self._next_tick = 0.0
        self._first_look: float | None = None   # when the plant first found the current tick due without answers
        self._last_tick = 0.0
        self._progress = {peer: 0 for peer in settings.progress_peers}
        self._progress_seen = {peer: 0.0 for peer in settings.progress_peers}
        self._checked: float | None = None      # when check() last ran (or the run started)
        # The warm-up: whether it is under way, when it began, and per answering peer its states answered in a row
        # within the tolerance, its longest such run, its late answers in a row now and its late ones in all.
        self.warming = False
        self._warm_since = 0.0
        #: the most late answers in a row the warm-up tolerates: half the watchdog's limit
        self.warmup_late_limit = n // 2
        self._warm_row = [0] * len(self.watchdogs)
        self._warm_streak = [0] * len(self.watchdogs)
        self._warm_best = [0] * len(self.watchdogs)
        self._warm_late = [0] * len(self.watchdogs)

    # -- what arrives -----------------------------------------------------------------------------------
    def command_answer(self, step: int, command: float, feedforward: float = 0.0, next_feedforward: float = 0.0,
                       feedback: float = 0.0, nonlinear_signal: float = 0.0,
                       diagnostics: tuple[float, ...] = ()) -> None:
        """The controller's answer to state ``step``: the command for step ``step + 1`` and its parts.

        An answer older than the newest one taken (a burst after a stall, a duplicate) is ignored.
        """
        target = step + 1
        if target > self._cmd_target:
            self._cmd_target, self._cmd = target, command
            self._cmd_feedback, self._cmd_sigma = feedback, nonlinear_signal
            self._cmd_diagnostics = diagnostics
            # Stand-ins should the next answers be late: the known next feed-forward with the last feedback,
            # continued along the feed-forward's slope for further late steps.
            self._standin_base = next_feedforward + feedback
            self._standin_slope = next_feedforward - feedforward

    def disturbance_answer(self, step: int, disturbance: float) -> None:
        """The numerical structure's answer to state ``step``: the disturbance u_d for step ``step + 1``."""
        target = step + 1
        if target > self._dist_target:
            self._dist_target, self._dist = target, disturbance

    def progress(self, peer: str, steps: int, now: float) -> None:
        """A progress peer reports that it has received ``steps`` steps of every per-step topic it takes.

        A report is a sign of life only when it says something new: more steps than the peer had reported, or
        every step taken so far. A report that repeats an old count while the table runs on is one of a backlog
        (the peer's 20 ms reports queue up behind a busy executor, up to the subscription's depth), and one of a
        peer that has died may still be in that queue: counting it would hide the death for as long as the queue
        lasts."""
        if peer in self._progress:
            if steps > self._progress[peer]:
                self._progress[peer] = steps
            elif steps < self.k:
                return
            self._progress_seen[peer] = now

    @property
    def controller_name(self) -> str:
        """How the messages name the controller (``LoopSettings.controller_name``, or :meth:`name_controller`'s)."""
        return self.watchdogs[0].peer

    def name_controller(self, name: str) -> None:
        """Name the controller in the messages from now on (an external node, once the plant knows which)."""
        self.watchdogs[0].peer = name

    def answers_in(self) -> bool:
        """True when every answer for the next step has arrived."""
        k = self.k
        return k == 0 or (self._cmd_target >= k and (not self.nde or self._dist_target >= k))

    def missing_answers(self) -> list[str]:
        """The peers whose answer for the next step has not arrived."""
        k = self.k
        if k == 0:
            return []
        missing = [self.controller_name] if self._cmd_target < k else []
        if self.nde and self._dist_target < k:
            missing.append(STRUCTURE)
        return missing

    # -- the clock --------------------------------------------------------------------------------------
    def start(self, now: float) -> None:
        """WAITING -> RUNNING: step 0 is due at ``now``; with a warm-up (wall clock, ``warmup_steps``), its first
        state is, and step 0 follows it (the status stays WAITING, its reason says ``warm-up``)."""
        if self.state is not RunState.WAITING or self.warming:
            return
        self.state = RunState.RUNNING
        self._next_tick = now
        self._last_tick = now
        if self._wall and self.settings.warmup_steps:
            self.warming = True
            self._warm_since = now
            self._transitions.append(Transition(
                RunState.WAITING, f'warm-up: each answering node answers {self.settings.warmup_steps} states of '
                f'the neutral table in time, at most {self.warmup_late_limit} late in a row between them', 0))
            return
        self._begin(now)

    def _begin(self, now: float) -> None:
        """The run proper: step 0 is the next tick; what the warm-up left (answers, counts) is forgotten."""
        self.warming = False
        self.k = 0
        self.late_steps = 0
        self._first_look = None
        self._cmd_target, self._cmd = 0, self.settings.initial_command
        self._cmd_feedback = self._cmd_sigma = 0.0
        self._cmd_diagnostics = ()
        self._standin_base = self._standin_slope = 0.0
        self._dist_target, self._dist = 0, 0.0
        self._checked = now
        for peer in self._progress_seen:
            self._progress_seen[peer] = max(self._progress_seen[peer], now)
        self._transitions.append(Transition(RunState.RUNNING, '', 0))

    def _warmup_step(self, now: float) -> StepRecord:
        """One state of the warm-up: the neutral table, reported and not stepped; each answering peer's answer to
        the state before counted in time or late. Ends the warm-up (the run begins) or refuses the run."""
        k = self.k
        self._next_tick += self.dt
        self._first_look = None
        self._last_tick = now
        late = 0
        if k > 0:
            targets = (self._cmd_target, self._dist_target)
            limit = self.warmup_late_limit
            for i in range(len(self.watchdogs)):
                if targets[i] < k:
                    late += 1
                    self._warm_late[i] += 1
                    self._warm_streak[i] += 1
                    if self._warm_streak[i] > limit:        # more late in a row than tolerated: start again
                        self._warm_row[i] = 0
                    continue                                # (a tolerated late one is not counted)
                self._warm_streak[i] = 0
                self._warm_row[i] += 1
                self._warm_best[i] = max(self._warm_best[i], self._warm_row[i])
        rec = self._record
        rec.step, rec.output, rec.command, rec.disturbance, rec.late, rec.interlocked = (
            k, self._last_output, self.settings.initial_command, 0.0, late, False)
        rec.warmup = True
        self.k = k + 1
        need = self.settings.warmup_steps
        if min(self._warm_row) >= need:
            self._begin(now)
        elif now - self._warm_since > self.settings.warmup_timeout:
            self.warming = False
            self._end(RunState.ABORTED, self._warmup_refusal(), EXIT_PEERS, 0)
        return rec

    def _warmup_refusal(self) -> str:
        need, limit = self.settings.warmup_steps, self.settings.warmup_timeout
        slow = [f'{w.peer} ({self._warm_best[i]} in a row at best, {self._warm_late[i]} of {self.k - 1} late)'
                for i, w in enumerate(self.watchdogs) if self._warm_row[i] < need]
        return (f'warm-up: {" and ".join(slow)} did not answer {need} states of the neutral table in time with at '
                f'most {self.warmup_late_limit} late in a row between them within {limit:g} s: it cannot keep up with the '
                f'{1.0 / self.dt:g} Hz clock on this machine now; the table did not move')

    @property
    def warmup_summary(self) -> dict[str, dict[str, int]]:
        """Per answering peer: its late answers in the warm-up and its longest run in time (for the summary)."""
        return {w.peer: {'late': self._warm_late[i], 'best_in_a_row': self._warm_best[i]}
                for i, w in enumerate(self.watchdogs)}

    @property
    def active(self) -> bool:
        """True while the table is being driven (RUNNING or the ramp of STOPPING)."""
        return self.state is RunState.RUNNING or self.state is RunState.STOPPING

    def _paced(self) -> bool:
        """Lockstep back-pressure: the slowest progress peer is within the window."""
        progress = self._progress
        return not progress or self.k - min(progress.values()) <= self.settings.lockstep_window

    def due(self, now: float) -> bool:
        """Whether the next tick should be taken at ``now`` (module docstring: Clocks)."""
        state = self.state
        if state is RunState.STOPPING:
            return now >= self._next_tick
        if state is not RunState.RUNNING:
            return False
        if not self._wall:
            return self.answers_in() and self._paced()
        if now < self._next_tick:
            return False
        return self.answers_in() or now >= self._late_at(now)

    def _late_at(self, now: float) -> float:
        """When a missing answer of the next tick counts as late: once the peer has had a full period since the
        tick that produced the state it answers, and - if the plant itself was paused past the deadline - half a
        period after the plant resumed."""
        if self._first_look is None:
            self._first_look = now
        late_at = self._last_tick + self.dt
        if self._first_look - self._next_tick > self.dt:
            late_at = max(late_at, self._first_look + 0.5 * self.dt)
        return late_at

    def quiet_until_tick(self, now: float) -> bool:
        """Whether only the clock can make the next tick due: a running wall-clock loop before its deadline
        (answers that arrive before it change nothing until then), so the adapter may handle every event until
        :meth:`wait_time` in one call."""
        return self._wall and self.state is RunState.RUNNING and now < self._next_tick

    def wait_time(self, now: float) -> float:
        """How long the adapter may wait for messages before asking :meth:`due` again [s]."""
        state = self.state
        if state is RunState.STOPPING or (state is RunState.RUNNING and self._wall):
            until = self._next_tick - now
            if until <= 0.0 and state is RunState.RUNNING:
                until = self._late_at(now) - now
            return min(max(until, 0.0), 0.01)
        return 0.01

    def check(self, now: float) -> None:
        """The time-based interlocks of a running run: the lockstep answer timeout and the progress peers'
        silence. Call it about every 10-100 ms.

        A silence is noticed at the first check after it passed its limit, so at most ``limit`` plus the interval
        since the check before. Where that interval was long (``STALL_S``: the loop's process did not run, or its
        thread was held), the reason says so with its length, so that a late trip tells its cause."""
        if self.state is not RunState.RUNNING or self.warming:
            return
        previous, self._checked = self._checked, now
        s = self.settings
        if not self._wall and now - self._last_tick > s.answer_timeout:
            missing = self.missing_answers()
            if missing:
                self.trip(f'watchdog: no answer to step {self.k - 1} within {s.answer_timeout:g} s (from '
                          f'{" and ".join(missing)})', EXIT_WATCHDOG, now)
            elif not self._paced():
                slow = min(self._progress, key=self._progress.get)
                self.trip(f'watchdog: {slow} has taken only {self._progress[slow]} of {self.k} steps within '
                          f'{s.answer_timeout:g} s', EXIT_WATCHDOG, now)
            return
        limit = s.progress_timeout if self._wall else max(s.progress_timeout, s.answer_timeout)
        for peer, seen in self._progress_seen.items():
            if now - seen > limit:
                gap = now - previous if previous is not None else 0.0
                held = (f' (this check came {gap:.2f} s after the one before: the loop did not run in between)'
                        if gap > STALL_S else '')
                self.trip(f'{peer} silent for {now - seen:.1f} s (> {limit:g} s) at step {self.k}: it had received '
                          f'{self._progress[peer]} steps{held}', EXIT_WATCHDOG, now)
                return

    # -- the step ---------------------------------------------------------------------------------------
    def tick(self, now: float) -> StepRecord | None:
        """Take the tick that :meth:`due` said is due: one step of the run, or of the ramp to neutral.

        Returns
        -------
        StepRecord or None
            What the table did (to be reported as ``TableState``), or None when nothing was applied: an interlock
            tripped on what was about to be applied, or the run is not being driven.
        """
        if self.state is RunState.RUNNING:
            return self._warmup_step(now) if self.warming else self._run_step(now)
        if self.state is RunState.STOPPING:
            return self._ramp_step()
        return None

    def _run_step(self, now: float) -> StepRecord | None:
        k = self.k
        self._next_tick += self.dt
        self._first_look = None
        self._last_tick = now
        late = 0
        command = self._cmd
        disturbance = self._dist if self.nde else 0.0
        if k > 0:
            cmd_late = self._cmd_target < k
            if cmd_late:
                late = 1
                command = self._standin_base + (k - self._cmd_target - 1) * self._standin_slope
            dist_late = self.nde and self._dist_target < k
            if dist_late:
                late += 1
            if self._wall:
                watchdogs = self.watchdogs
                tripped = watchdogs[0].update(cmd_late)
                if self.nde:
                    tripped = watchdogs[1].update(dist_late) or tripped
                if tripped:          # the list is built only then: nothing is allocated per step
                    self.trip(watchdog_reason([w for w in watchdogs if w.tripped], k, self.dt), EXIT_WATCHDOG,
                              now)
                    return None
        # Interlock before the step: what is about to be applied never reaches the table if it trips.
        trip = self.monitor.check_inputs(k, command, disturbance, self._cmd_feedback, self._cmd_sigma)
        if trip is None and self.monitor.checks_diagnostics:    # a limit on the controller's own diagnostics
            trip = self.monitor.check_diagnostics(k, self._cmd_diagnostics)
        if trip is not None:
            self.trip(trip.reason, EXIT_LIMIT, now)
            return None
        try:
            out = self.table.step(command, disturbance)
        except StrokeLimitError as err:
            self.trip(str(err), EXIT_LIMIT, now)
            return None
        except TargetError as err:
            self.trip(str(err), EXIT_TARGET, now)
            return None
        except StructureRuntimeError as err:     # the structure the table carries failed (mounted mode)
            self.trip(f'the carried structure failed at step {k}: {err}', EXIT_WATCHDOG, now)
            return None
        self._last_input = command + disturbance
        table_late = out is None
        if table_late:                  # the target's measurement is late: hold the last one, count the step
            out = self._last_output
            late += 1
        if late:
            self.late_steps += 1
        table_watchdog = self.table_watchdog
        if (table_late or table_watchdog.consecutive) and table_watchdog.update(table_late):
            self.trip(table_watchdog.reason(k, self.dt), EXIT_WATCHDOG, now)
            return None
        self._last_output = out
        rec = self._record
        rec.step, rec.output, rec.command, rec.disturbance, rec.late, rec.interlocked = (
            k, out, command, disturbance, late, False)
        rec.warmup = False
        self.k = k + 1
        trip = None if table_late else self.monitor.check_outputs(k, out.displacement, out.acceleration)
        if trip is not None:
            self.trip(trip.reason, EXIT_LIMIT, now)
        elif self.k >= self.settings.steps:
            self._end(RunState.FINISHED, 'reference exhausted', EXIT_FINISHED, self.k)
        return rec

    def _ramp_step(self) -> StepRecord | None:
        """One step of the ramp to neutral: the interlock drives, the answers are ignored."""
        ramp = self._ramp
        u = ramp.next()
        self._next_tick += self.dt
        rec: StepRecord | None = None
        try:
            out = self.table.step(u, 0.0, interlocked=True)
        except (StrokeLimitError, TargetError) as err:
            ramp.i = ramp.steps
            self._abort = (f'{self._abort[0]}; the ramp was ended by the table: {err}', self._abort[1])
        else:
            late = out is None          # a late target measurement: hold the last one
            if not late:
                self._last_output = out
            rec = self._record
            rec.step, rec.output, rec.command, rec.disturbance, rec.late, rec.interlocked = (
                self.k, self._last_output, u, 0.0, int(late), True)
            rec.warmup = False
            self.k += 1
        if ramp.done:
            self._ramp = None
            reason, code = self._abort
            self._end(RunState.ABORTED, reason, code, self.trip_step)
        return rec

    # -- how a run ends ---------------------------------------------------------------------------------
    def trip(self, reason: str, code: int, now: float) -> None:
        """The interlock: stop applying answers and ramp the table input to neutral (RUNNING -> STOPPING).

        Before the run (WAITING, or the warm-up: the table has not moved) the run ends at once as ABORTED. Only the
        first trip of a run counts.
        """
        if self.state is RunState.WAITING or self.warming:
            self.warming = False
            self._end(RunState.ABORTED, reason, code, 0)
            return
        if self.state is not RunState.RUNNING:
            return
        self.state = RunState.STOPPING
        self.trip_step = self.k
        self._abort = (reason, code)
        self._ramp = NeutralRamp(self._last_input, self._ramp_steps)
        self._next_tick = now
        self._transitions.append(Transition(RunState.STOPPING, reason, self.k))

    def _end(self, state: RunState, reason: str, code: int, step: int) -> None:
        indicated = self.monitor.indication_summary()
        if indicated:
            reason = f'{reason}; limits indicated: {indicated}'
        self.state = state
        self.reason = reason
        self.exit_code = code
        self.table.close()             # a target learns at once that the run is over (it may reset)
        self._transitions.append(Transition(state, reason, step))

    @property
    def ended(self) -> bool:
        """True once the run is FINISHED or ABORTED."""
        return self.state is RunState.FINISHED or self.state is RunState.ABORTED

    @property
    def ramp_start(self) -> float:
        """The table input the ramp to neutral started from (or would start from now) [m]."""
        return self._ramp.start if self._ramp is not None else self._last_input

    @property
    def ramp_steps_left(self) -> int:
        """Steps of the ramp to neutral still to take (0 when no ramp is under way)."""
        ramp = self._ramp
        return ramp.steps - ramp.i if ramp is not None else 0

    @property
    def ramp_time(self) -> float:
        """Duration of the ramp to neutral [s]."""
        return self._ramp_steps * self.dt

    @property
    def changed(self) -> bool:
        """True when there are state changes to publish (:meth:`transitions`)."""
        return bool(self._transitions)

    def transitions(self) -> list[Transition]:
        """The state changes since the last call, oldest first (to be published after the step's record)."""
        out, self._transitions = self._transitions, []
        return out
