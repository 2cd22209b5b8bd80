"""The experiment loop's step protocol, driven with made-up times: no DDS, no wall clock (table_plant.loop)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from table_plant.errors import StrokeLimitError, TableParameterError, TargetProtocolError
from table_plant.loop import (EXIT_LIMIT, EXIT_SIGNAL, EXIT_TARGET, EXIT_WATCHDOG, ExperimentLoop, LoopSettings,
                              RunState)
from table_plant.models import TableOutput
from table_plant.safety import SafetySettings

pytestmark = pytest.mark.unit

DT = 0.001
PROTOCOL_SAFETY = SafetySettings(ramp_time=0.01).with_limit('command_rate', bound=1e6)


class FakeTable:
    """A table backend that records what it was given and reports ``displacement = input``.

    ``faults`` maps a step to what happens there: ``'late'`` (no measurement in time), an exception instance to
    raise, or a TableOutput to report.
    """

    hardware_id = 'fake table'

    def __init__(self, faults: dict | None = None) -> None:
        self.inputs: list[tuple[float, float, bool]] = []
        self.faults = faults or {}
        self.closed = 0

    def ready(self) -> bool:
        return True

    def step(self, command: float, disturbance: float, interlocked: bool = False) -> TableOutput | None:
        k = len(self.inputs)
        self.inputs.append((command, disturbance, interlocked))
        fault = self.faults.get(k)
        if fault == 'late':
            return None
        if isinstance(fault, Exception):
            raise fault
        if isinstance(fault, TableOutput):
            return fault
        w = command + disturbance
        return TableOutput(w, 0.0, w, 0.0, 0.0, 0.0, 0.0, 0.0)

    def statistics(self) -> dict[str, str]:
        return {}

    def close(self) -> None:
        self.closed += 1


def make_loop(clock: str = 'wall', steps: int = 100, nde: bool = True, table: FakeTable | None = None,
              **settings) -> tuple[ExperimentLoop, FakeTable]:
    table = table or FakeTable()
    # The protocol tests step the command freely: the command-rate interlock has its own test.
    safety = settings.pop('safety', PROTOCOL_SAFETY)
    loop = ExperimentLoop(table, LoopSettings(steps=steps, dt=DT, nde=nde, clock=clock, safety=safety, **settings))
    return loop, table


def answer(loop: ExperimentLoop, step: int, command: float, disturbance: float = 0.0, feedforward: float | None = None,
           next_feedforward: float | None = None, feedback: float = 0.0) -> None:
    ff = command - feedback if feedforward is None else feedforward
    loop.command_answer(step, command, ff, ff if next_feedforward is None else next_feedforward, feedback, 0.0)
    if loop.nde:
        loop.disturbance_answer(step, disturbance)


def run_on_time(loop: ExperimentLoop, ticks: int, respond=None, t0: float = 0.0) -> float:
    """Take ``ticks`` ticks at their deadlines; ``respond(loop, record)`` answers each state (or not)."""
    t = t0
    for _ in range(ticks):
        assert loop.due(t), f'tick {loop.k} not due at its deadline'
        rec = loop.tick(t)
        if rec is not None and respond is not None and loop.state is RunState.RUNNING:
            respond(loop, rec)
        t += DT
    return t


def echo(value: float = 0.001):
    """Answer every state at once with a fixed command."""
    def respond(loop, rec):
        answer(loop, rec.step, value, 0.0)
    return respond


# -- what is applied ---------------------------------------------------------------------------------------

def test_each_step_applies_the_answers_to_the_previous_state():
    loop, table = make_loop(clock='lockstep', initial_command=0.25)
    loop.start(0.0)
    rec = loop.tick(0.0)
    assert rec.step == 0 and rec.command == 0.25 and rec.late == 0       # step 0: the initial command
    assert not loop.due(0.0)                                            # lockstep: the answers are not in
    answer(loop, 0, 0.002, 0.0005)
    assert loop.due(0.0)
    rec = loop.tick(0.0)
    assert (rec.step, rec.command, rec.disturbance, rec.late) == (1, 0.002, 0.0005, 0)
    assert table.inputs[1] == (0.002, 0.0005, False)


def test_a_late_command_is_stood_in_for_along_the_feedforward_and_a_late_disturbance_held():
    loop, table = make_loop()
    loop.start(0.0)
    t = run_on_time(loop, 1)
    # The answer to state 0: command 10 mm = ff 8 mm + fb 2 mm; the next feed-forward is 8.5 mm.
    answer(loop, 0, 0.010, 0.003, feedforward=0.008, next_feedforward=0.0085, feedback=0.002)
    t = run_on_time(loop, 1, t0=t)                                     # step 1: on time
    t = run_on_time(loop, 3, t0=t)                                     # steps 2-4: nothing arrives
    commands = [c for c, _, _ in table.inputs]
    disturbances = [d for _, d, _ in table.inputs]
    # next ff + last fb, then continued along the ff slope (0.5 mm per step)
    np.testing.assert_allclose(commands[1:], [0.010, 0.0105, 0.0110, 0.0115], atol=1e-15)
    np.testing.assert_allclose(disturbances[1:], [0.003] * 4)
    assert loop.late_steps == 3
    assert [w.consecutive for w in loop.watchdogs] == [3, 3]


def test_answers_arriving_in_a_burst_take_the_newest_and_ignore_the_old_and_the_duplicates():
    loop, table = make_loop()
    loop.start(0.0)
    t = run_on_time(loop, 4)                                           # steps 0-3, no answers after step 0
    for k, u in ((0, 0.001), (1, 0.002), (2, 0.003)):                  # the backlog, in order
        answer(loop, k, u, u / 10)
    answer(loop, 1, 0.9, 0.9)                                          # a stale duplicate: ignored
    assert not loop.answers_in()                                       # step 4 needs the answer to state 3
    answer(loop, 3, 0.004, 0.0004)
    run_on_time(loop, 1, t0=t)
    assert table.inputs[-1] == (0.004, 0.0004, False)
    assert [w.consecutive for w in loop.watchdogs] == [0, 0]


# -- the watchdog and the clock ----------------------------------------------------------------------------

def test_the_watchdog_holds_its_limit_then_names_every_silent_peer():
    loop, table = make_loop(safety=replace(PROTOCOL_SAFETY, watchdog_steps=10))
    loop.start(0.0)
    t = run_on_time(loop, 11)                                          # steps 1-10 late: held
    assert loop.state is RunState.RUNNING and loop.late_steps == 10
    assert loop.tick(t) is None                                        # the 11th late step trips
    assert loop.state is RunState.STOPPING
    (change,) = loop.transitions()[-1:]
    assert change.state is RunState.STOPPING
    assert change.reason.startswith('watchdog: no answer from nsbc_controller for 11 consecutive steps (11 ms > '
                                    '10 ms) and from numerical_structure for 11')
    assert change.reason.endswith('at step 11')


def test_the_plants_own_stall_and_catch_up_do_not_count_against_its_peers():
    """The plant's process is paused for 20 ms; while it catches up, each answer takes 0.7 ms - more than the
    half period the old catch-up waited, less than a full period. No step is late, and the schedule is caught up
    (0.3 ms a tick)."""
    loop, _ = make_loop(steps=200, safety=replace(PROTOCOL_SAFETY, watchdog_steps=10))
    loop.start(0.0)
    t = run_on_time(loop, 5, echo()) + 0.020                           # the pause
    behind = []
    for _ in range(90):
        while not loop.due(t):                                         # back on schedule: wait for the deadline
            t = max(t, loop._next_tick)
        behind.append(t - loop._next_tick)
        rec = loop.tick(t)
        assert not loop.due(t + 0.0006), 'the peer is given its time, not found late'
        t += 0.0007                                                    # the answers take 0.7 ms
        answer(loop, rec.step, 0.001)
    assert loop.late_steps == 0 and loop.state is RunState.RUNNING
    assert behind[0] == pytest.approx(0.020) and behind[-1] == 0.0
    assert 60 < np.argmax(np.array(behind) <= 0.0) < 70                  # caught up after ~67 ticks


def test_after_a_pause_of_its_own_the_plant_gives_a_missing_answer_half_a_period():
    loop, _ = make_loop()
    loop.start(0.0)
    t = run_on_time(loop, 3, echo())
    loop.tick(t)                                                       # state 3 (answered below: never)
    t += 0.050                                                         # the plant's process is paused 50 ms
    assert not loop.due(t), 'the peer may have been paused too: it gets half a period from the resumption'
    assert loop.wait_time(t) == pytest.approx(0.5 * DT)
    assert not loop.due(t + 0.4 * DT)
    assert loop.due(t + 0.5 * DT)
    rec = loop.tick(t + 0.5 * DT)
    assert rec.late == 2                                               # now it is late (both peers), and counted
    assert [w.consecutive for w in loop.watchdogs] == [1, 1]


def test_on_schedule_a_missing_answer_is_late_at_the_deadline():
    loop, _ = make_loop()
    loop.start(0.0)
    loop.tick(0.00002)                                                 # 20 us of jitter
    assert not loop.due(DT) and loop.wait_time(DT) == pytest.approx(0.00002)
    assert loop.due(DT + 0.00002)
    assert loop.tick(DT + 0.00002).late == 2


def test_a_silent_peer_still_trips_the_watchdog_during_a_catch_up():
    loop, _ = make_loop(steps=500, safety=replace(PROTOCOL_SAFETY, watchdog_steps=10))
    loop.start(0.0)
    t = run_on_time(loop, 3, echo()) + 0.100                          # 100 ms behind
    ticks = 0
    while loop.state is RunState.RUNNING and ticks < 100:
        if loop.due(t):
            rec = loop.tick(t)
            ticks += 1
            if rec is not None:
                loop.command_answer(rec.step, 0.001, 0.001, 0.001)     # only the controller answers
        t += 0.0001
    assert loop.state is RunState.STOPPING
    reason = loop.transitions()[-1].reason
    assert 'numerical_structure for 11 consecutive steps' in reason and 'nsbc_controller' not in reason


def test_wall_ticks_are_due_at_absolute_deadlines():
    loop, _ = make_loop()
    loop.start(10.0)
    assert loop.due(10.0)
    loop.tick(10.0)
    answer(loop, 0, 0.0)
    assert not loop.due(10.0 + 0.5 * DT) and loop.wait_time(10.0 + 0.5 * DT) == pytest.approx(0.5 * DT)
    assert loop.due(10.0 + DT)
    loop.tick(10.0 + 1.7 * DT)                                         # taken late ...
    answer(loop, 1, 0.0)
    assert loop.due(10.0 + 2 * DT)                                     # ... the next deadline does not move


# -- lockstep pacing ---------------------------------------------------------------------------------------

def test_lockstep_waits_for_the_slowest_progress_peer_within_its_window():
    loop, _ = make_loop(clock='lockstep', steps=1000, progress_peers=('recorder', 'scorer'), lockstep_window=5)
    loop.start(0.0)
    for _ in range(6):                                                 # steps 0-5 inside the window
        assert loop.due(0.0)
        answer(loop, loop.tick(0.0).step, 0.0)
    assert not loop.due(0.0), 'step 6 would be 6 steps ahead of peers that have confirmed none'
    loop.progress('recorder', 4, 0.0)
    assert not loop.due(0.0), 'the scorer has confirmed nothing yet'
    loop.progress('scorer', 1, 0.0)
    assert loop.due(0.0)
    loop.progress('scorer', 0, 0.0)                                    # progress never goes back
    assert loop.due(0.0)


def test_lockstep_answer_timeout_names_the_missing_peer():
    loop, _ = make_loop(clock='lockstep', answer_timeout=1.0)
    loop.start(0.0)
    loop.tick(0.0)
    loop.command_answer(0, 0.0)
    loop.check(0.9)
    assert loop.state is RunState.RUNNING
    loop.check(1.01)
    assert loop.state is RunState.STOPPING
    assert loop.transitions()[-1].reason == ('watchdog: no answer to step 0 within 1 s (from numerical_structure)')
    assert loop.exit_code == 0 and loop._abort[1] == EXIT_WATCHDOG


@pytest.mark.parametrize('silent_for,trips', [(0.9, False), (1.1, True)], ids=['0.9s', '1.1s'])
def test_a_silent_progress_peer_aborts_a_wall_clock_run(silent_for, trips):
    loop, _ = make_loop(progress_peers=('recorder',), progress_timeout=1.0)
    loop.start(0.0)
    loop.progress('recorder', 0, 0.0)
    for now in np.arange(0.02, silent_for, 0.02):                     # the node's 20 ms checks
        loop.check(now)
    loop.check(silent_for)
    assert (loop.state is RunState.STOPPING) is trips
    if trips:                                                         # at the first check past the limit
        assert loop.transitions()[-1].reason == ('recorder silent for 1.0 s (> 1 s) at step 0: it had received '
                                                 '0 steps')


def test_a_silence_noticed_late_because_the_loop_stalled_says_how_long_the_loop_did_not_run():
    """The bound the interlock keeps: a silence is noticed at most the limit plus the interval since the check
    before; a check that comes late (the loop's process stalled) says by how much."""
    loop, _ = make_loop(progress_peers=('recorder',), progress_timeout=1.0)
    loop.start(0.0)
    loop.progress('recorder', 0, 0.0)
    loop.check(0.98)
    loop.check(3.0)                                                   # 2.02 s without a check
    assert loop.state is RunState.STOPPING
    assert loop.transitions()[-1].reason == (
        'recorder silent for 3.0 s (> 1 s) at step 0: it had received 0 steps (this check came 2.02 s after the one '
        'before: the loop did not run in between)')


def test_a_backlog_of_old_progress_reports_is_no_sign_of_life():
    """A dead recorder's last reports, still queued behind a busy executor, repeat the count it died with: they
    do not keep the run going. A report of every step taken so far does (a caught-up peer in a quiet moment)."""
    loop, _ = make_loop(steps=5000, progress_peers=('recorder',), progress_timeout=1.0)
    loop.start(0.0)
    run_on_time(loop, 2000, echo())
    loop.progress('recorder', 1990, 1.99)
    for late in np.arange(2.0, 3.0, 0.02):                             # the queue, drained after the death
        loop.progress('recorder', 1990, late)
    loop.check(3.0)
    assert loop.state is RunState.STOPPING
    assert loop.transitions()[-1].reason.startswith('recorder silent for 1.0 s (> 1 s) at step 2000: it had '
                                                    'received 1990 steps')
    caught_up, _ = make_loop(steps=5000, progress_peers=('recorder',), progress_timeout=1.0)
    caught_up.start(0.0)
    run_on_time(caught_up, 1, echo())
    caught_up.progress('recorder', 1, 0.5)
    caught_up.progress('recorder', 1, 1.4)                             # nothing new to receive: alive
    caught_up.check(2.0)
    assert caught_up.state is RunState.RUNNING


def test_lockstep_waits_for_a_slow_recorder_up_to_the_answer_timeout_and_then_names_it():
    loop, _ = make_loop(clock='lockstep', progress_peers=('recorder',), progress_timeout=1.0, answer_timeout=5.0,
                        lockstep_window=5)
    loop.start(0.0)
    while loop.due(0.0):
        answer(loop, loop.tick(0.0).step, 0.0)
    assert loop.k == 6
    loop.check(4.9)
    assert loop.state is RunState.RUNNING, 'a slow recorder is waited for, not lost after 1 s'
    loop.check(5.1)
    assert loop.transitions()[-1].reason == 'watchdog: recorder has taken only 0 of 6 steps within 5 s'


# -- the interlocks and the ramp ---------------------------------------------------------------------------

def test_an_input_beyond_its_limit_never_reaches_the_table():
    loop, table = make_loop(clock='lockstep')
    loop.start(0.0)
    loop.tick(0.0)
    answer(loop, 0, 0.5)                                               # beyond the 0.28 m command limit
    assert loop.tick(0.0) is None
    assert len(table.inputs) == 1
    assert loop.state is RunState.STOPPING and loop.trip_step == 1
    assert loop.transitions()[-1].reason == 'command limit: |+0.5| m > 0.28 m at step 1'


def test_a_non_finite_answer_aborts_even_when_its_limit_only_indicates():
    safety = PROTOCOL_SAFETY.with_limit('disturbance', action='indicate')
    loop, table = make_loop(clock='lockstep', safety=safety)
    loop.start(0.0)
    loop.tick(0.0)
    answer(loop, 0, 0.0, float('nan'))
    assert loop.tick(0.0) is None and len(table.inputs) == 1
    assert loop.transitions()[-1].reason == 'disturbance is nan (not finite) at step 1'


def test_an_output_beyond_its_limit_aborts_after_the_step():
    out = TableOutput(0.29, 0.0, 0.29, 0.0, 0.0, 0.0, 0.0, 0.0)
    loop, table = make_loop(clock='lockstep', table=FakeTable({2: out}))
    loop.start(0.0)
    for _ in range(3):
        rec = loop.tick(0.0)
        answer(loop, rec.step, 0.0)
    assert rec.step == 2 and rec.output is out                          # the step happened and is reported
    assert loop.state is RunState.STOPPING and loop.trip_step == 3
    assert 'displacement limit: |+0.29| m > 0.28 m at step 2' in loop.transitions()[-1].reason


@pytest.mark.parametrize('fault,code,text', [
    (StrokeLimitError(1, 0.31, 0.3), EXIT_LIMIT, 'exceeds the stroke'),
    (TargetProtocolError('the target answered step 9 while step 1 was awaited'), EXIT_TARGET, 'answered step 9')],
    ids=['stroke', 'target-protocol'])
def test_table_faults_trip_the_interlock(fault, code, text):
    loop, _ = make_loop(clock='lockstep', table=FakeTable({1: fault}))
    loop.start(0.0)
    answer(loop, loop.tick(0.0).step, 0.0)
    assert loop.tick(0.0) is None
    assert loop.state is RunState.STOPPING and loop._abort[1] == code and text in loop._abort[0]


def test_a_late_table_measurement_is_held_counted_and_watched():
    table = FakeTable({k: 'late' for k in range(2, 20)})
    loop, _ = make_loop(table=table, safety=replace(PROTOCOL_SAFETY, watchdog_steps=3))
    loop.start(0.0)
    t = run_on_time(loop, 2, echo(0.01))
    held = loop._last_output
    recs = []
    for _ in range(3):
        rec = loop.tick(t)
        recs.append((rec.output, rec.late))
        answer(loop, rec.step, 0.01)
        t += DT
    assert all(out is held and late == 1 for out, late in recs)
    assert loop.tick(t) is None and 'watchdog: no answer from fake table for 4' in loop._abort[0]


def test_the_ramp_takes_the_input_to_neutral_smoothly_then_aborts_with_the_reason():
    steps = 20
    loop, table = make_loop(clock='lockstep', safety=replace(PROTOCOL_SAFETY, ramp_time=steps * DT))
    loop.start(0.0)
    loop.tick(0.0)
    answer(loop, 0, 0.05, 0.01)
    loop.tick(0.0)                                                     # the input is now 60 mm
    loop.transitions()
    loop.trip('SIGINT received', EXIT_SIGNAL, 5.0)
    assert loop.state is RunState.STOPPING
    assert not loop.due(4.999) and loop.due(5.0)                        # the ramp runs on the wall clock
    ramp = []
    t = 5.0
    while loop.state is RunState.STOPPING:
        assert loop.due(t)
        rec = loop.tick(t)
        assert rec.interlocked and rec.disturbance == 0.0
        ramp.append(rec.command)
        t += DT
    expected = [0.06 * 0.5 * (1 + math.cos(math.pi * i / steps)) for i in range(1, steps + 1)]
    np.testing.assert_allclose(ramp, expected, atol=1e-15)
    assert table.inputs[-1] == (0.0, 0.0, True)
    changes = loop.transitions()
    assert [c.state for c in changes] == [RunState.STOPPING, RunState.ABORTED]
    assert changes[-1].reason == 'SIGINT received' and changes[-1].step == 2
    assert loop.exit_code == EXIT_SIGNAL and loop.k == 2 + steps and table.closed == 1


def test_indicated_limits_are_reported_with_the_end():
    safety = PROTOCOL_SAFETY.with_limit('command', bound=0.01, action='indicate')
    loop, _ = make_loop(clock='lockstep', steps=3, safety=safety)
    loop.start(0.0)
    for _ in range(3):
        rec = loop.tick(0.0)
        if loop.state is RunState.RUNNING:
            answer(loop, rec.step, 0.02)
    assert loop.state is RunState.FINISHED and loop.exit_code == 0
    assert loop.reason == ('reference exhausted; limits indicated: command x2 (peak 0.02 m, first at step 1)')


# -- the life cycle ----------------------------------------------------------------------------------------

def test_statuses_of_a_run_that_finishes():
    loop, table = make_loop(clock='lockstep', steps=3, nde=False)
    assert loop.state is RunState.WAITING and not loop.due(0.0) and loop.tick(0.0) is None
    loop.start(1.0)
    while loop.state is RunState.RUNNING:
        rec = loop.tick(0.0)
        loop.command_answer(rec.step, 0.0)
    assert [(c.state, c.reason, c.step) for c in loop.transitions()] == [
        (RunState.RUNNING, '', 0), (RunState.FINISHED, 'reference exhausted', 3)]
    assert loop.ended and not loop.active and table.closed == 1
    loop.trip('too late', EXIT_LIMIT, 2.0)                             # after the end: nothing happens
    assert loop.state is RunState.FINISHED and loop.transitions() == []


def test_a_trip_before_the_run_ends_it_at_once_and_only_the_first_trip_counts():
    loop, table = make_loop()
    loop.trip('SIGTERM received before the run started', EXIT_SIGNAL, 0.0)
    loop.trip('another reason', EXIT_LIMIT, 0.0)
    assert loop.state is RunState.ABORTED and loop.exit_code == EXIT_SIGNAL
    assert [(c.state, c.reason, c.step) for c in loop.transitions()] == [
        (RunState.ABORTED, 'SIGTERM received before the run started', 0)]
    assert table.inputs == [] and table.closed == 1
    loop.start(0.0)
    assert loop.state is RunState.ABORTED, 'an ended run never starts'


@pytest.mark.parametrize('change,match', [({'steps': 0}, 'steps must be >= 1'),
                                          ({'clock': 'sundial'}, 'clock must be one of'),
                                          ({'lockstep_window': 0}, 'lockstep_window must be >= 1'),
                                          ({'answer_timeout': 0.0}, 'answer_timeout must be > 0')],
                         ids=['steps', 'clock', 'window', 'timeout'])
def test_settings_outside_their_range_are_named(change, match):
    with pytest.raises(TableParameterError, match=match):
        ExperimentLoop(FakeTable(), replace(LoopSettings(steps=10), **change))


# -- the warm-up (wall clock, before step 0) ---------------------------------------------------------------

def warm_up(loop: ExperimentLoop, respond, t0: float = 0.0, most: int = 10_000) -> float:
    """Tick the warm-up at its deadlines until it ends (the run begins or is refused); ``respond(loop, rec)``
    answers a warm-up state (or not)."""
    t = t0
    for _ in range(most):
        if not loop.warming:
            return t
        assert loop.due(t) or not loop.answers_in()
        rec = loop.tick(t)
        assert rec is not None and rec.warmup and not rec.interlocked
        if loop.warming:         # an answer to a warm-up state after it ended is dropped (the node: its tag)
            respond(loop, rec)
        t += DT
    raise AssertionError('the warm-up did not end')


def test_the_warmup_reports_the_neutral_table_without_stepping_it_and_then_begins_the_run_at_step_0():
    loop, table = make_loop(steps=5, warmup_steps=20, initial_command=0.25)
    loop.start(0.0)
    assert loop.warming and loop.state is RunState.RUNNING
    seen = []

    def respond(loop, rec):
        seen.append((rec.step, rec.command, rec.disturbance, rec.output.displacement))
        answer(loop, rec.step, 0.5, 0.25)            # warm-up answers: never applied
    t = warm_up(loop, respond)
    assert table.inputs == [], 'the warm-up never steps the table'
    assert [s[0] for s in seen] == list(range(20)), '20 answered in a row: the tick of state 20 begins the run'
    assert all(s[1:] == (0.25, 0.0, 0.0) for s in seen), 'the neutral table: the initial command, no disturbance'
    assert [(c.state, c.step) for c in loop.transitions()] == [(RunState.WAITING, 0), (RunState.RUNNING, 0)]
    assert loop.k == 0 and loop.late_steps == 0
    assert loop.due(t)
    rec = loop.tick(t)
    assert (rec.step, rec.command, rec.disturbance, rec.late, rec.warmup) == (0, 0.25, 0.0, 0, False)
    assert table.inputs == [(0.25, 0.0, False)], 'step 0 as without a warm-up: the answers to it forgotten'
    assert loop.warmup_summary == {'nsbc_controller': {'late': 0, 'best_in_a_row': 20},
                                   'numerical_structure': {'late': 0, 'best_in_a_row': 20}}


@pytest.mark.parametrize('missed,ticks', [(5, 46), (6, 57)], ids=['5-late-tolerated', '6-late-start-again'])
def test_late_warmup_answers_up_to_half_the_watchdogs_limit_in_a_row_are_tolerated(missed, ticks):
    """The watchdog holds 10 late answers in a row; the warm-up tolerates half: 5 late in a row leave the count of
    answers in time as it was (40 at the tick of state 45), a 6th starts it again (40 at the tick of state 56)."""
    loop, _ = make_loop(warmup_steps=40)
    assert loop.warmup_late_limit == 5
    loop.start(0.0)

    def respond(loop, rec):
        if not 10 <= rec.step < 10 + missed:          # the answers to states 10.. never come
            answer(loop, rec.step, 0.0)
    t = warm_up(loop, respond)
    assert round(t / DT) == ticks
    assert loop.state is RunState.RUNNING and not loop.warming
    summary = loop.warmup_summary['nsbc_controller']
    assert summary['late'] == missed and loop.k == 0
    assert [c.state for c in loop.transitions()] == [RunState.WAITING, RunState.RUNNING]


@pytest.mark.parametrize('slow', ['controller', 'structure'])
def test_a_node_that_cannot_keep_up_with_the_warmup_is_named_and_the_run_refused(slow):
    loop, table = make_loop(warmup_steps=50, warmup_timeout=0.3, controller_name='controller my_pd.py')

    def respond(loop, rec):                           # the slow node answers one state in ten: 9 late in a row
        if slow != 'controller' or rec.step % 10 == 0:
            loop.command_answer(rec.step, 0.0)
        if slow != 'structure' or rec.step % 10 == 0:
            loop.disturbance_answer(rec.step, 0.0)
    loop.start(0.0)
    warm_up(loop, respond)
    assert loop.state is RunState.ABORTED and loop.exit_code == 4 and loop.trip_step is None
    name = 'controller my_pd.py' if slow == 'controller' else 'numerical_structure'
    other = 'numerical_structure' if slow == 'controller' else 'controller my_pd.py'
    assert loop.reason.startswith(f'warm-up: {name} (1 in a row at best, ') and other not in loop.reason, loop.reason
    assert 'did not answer 50 states of the neutral table in time with at most 5 late in a row between them ' \
        'within 0.3 s' in loop.reason
    assert 'the table did not move' in loop.reason
    assert table.inputs == [] and table.closed == 1
    assert [(c.state, c.step) for c in loop.transitions()][-1] == (RunState.ABORTED, 0)


def test_a_trip_during_the_warmup_ends_the_run_at_once_without_a_ramp():
    loop, table = make_loop(warmup_steps=50)
    loop.start(0.0)
    run_on_time(loop, 10, lambda loop, rec: answer(loop, rec.step, 0.0))
    assert loop.warming
    loop.trip('SIGINT received before the run started', EXIT_SIGNAL, 0.02)
    assert loop.state is RunState.ABORTED and not loop.warming and loop.exit_code == EXIT_SIGNAL
    assert table.inputs == [] and loop.tick(0.03) is None


def test_lockstep_has_no_warmup():
    loop, _ = make_loop(clock='lockstep', warmup_steps=50)
    loop.start(0.0)
    assert not loop.warming
    assert [(c.state, c.step) for c in loop.transitions()] == [(RunState.RUNNING, 0)]
    assert not loop.tick(0.0).warmup


def test_a_warmup_longer_than_its_timeout_is_refused_as_a_setting():
    with pytest.raises(TableParameterError, match=r'warmup_timeout must be longer than warmup_steps periods'):
        make_loop(warmup_steps=3000, warmup_timeout=2.0)
