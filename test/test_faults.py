"""Fault injection: each fault stops the run through the interlock, with the right status, reason and exit codes,
the table ramped to neutral, and a readable bag holding every message up to the fault (docs/reliability.md)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import ROOT
from fault_nodes import (STROKE_LIMIT, ColdController, ColdStructure, DelayedController, DelayedStructure,
                         JumpController, NaNStructure,
                         ProcessGraph, RunEndedFirst, assert_finished_or_watchdog, assert_ramped_bag,
                         ended_by_a_stall, lost_to_a_stall, run_composed, stalled_node, wait_for_step, write_params)
from metrics.analysis import read_run
from shake_table_experiment.case import Case
from shake_table_graph.topics import new_run_id
from table_plant.loop import EXIT_LIMIT, EXIT_SIGNAL, EXIT_WATCHDOG, STALL_S

pytest.importorskip('rclpy')

CASE = Case(mode='nde', window=(0.0, 6.0), amplitude=0.5)


def _assert_composed_abort(codes, summary, plant_code: int, reason: str) -> int:
    assert summary['status'] == 'aborted', summary
    assert reason in summary['reason'], summary['reason']
    assert codes['table_plant'] == plant_code, codes
    assert all(code == 0 for name, code in codes.items() if name != 'table_plant'), codes
    return int(summary['steps'])


# -- faults of the answers (composed in-process: the real nodes with one of them replaced) --------------------

@pytest.mark.wallclock
@pytest.mark.parametrize('cold,named', [('nsbc_controller', 'nsbc_controller'),
                                        ('numerical_structure', 'numerical_structure')],
                         ids=['controller', 'structure'])
def test_a_node_that_does_not_answer_the_warmup_is_named_and_the_run_refused_before_the_table_moves(
        tmp_path, cold, named):
    """An answering node that ignores the warm-up's states (as one written before it would) never has its
    answers in a row in time, whatever the machine does: the run is refused at the warm-up's timeout, the node
    named, exit 4, no step taken; the other node's warm-up is in the summary too."""
    node = {'nsbc_controller': ColdController, 'numerical_structure': ColdStructure}[cold]
    codes, s = run_composed(CASE, 'wall', 3000, tmp_path, faulty={cold: node},
                            overrides={'table_plant': {'warmup_timeout': 1.0}})
    assert codes['table_plant'] == 4 and s['status'] == 'aborted', (codes, s)
    assert s['reason'].startswith('warm-up: ') and f'{named} (0 in a row at best, ' in s['reason'], s['reason']
    assert 'did not answer 200 states of the neutral table in time with at most 5 late in a row between them ' \
        'within 1 s' in s['reason']
    assert 'the table did not move' in s['reason']
    assert not s.get('steps'), s
    assert s['warmup'][named]['best_in_a_row'] == 0 and s['warmup'][named]['late'] > 0, s['warmup']
    assert set(s['warmup']) == {'nsbc_controller', 'numerical_structure'}
    state = read_run(tmp_path / 'bag').topics.get('/table/state')
    assert state is None or state.steps.size == 0, 'a warm-up state reached the bag'


@pytest.mark.graph
def test_nan_disturbance_aborts_before_it_is_applied(tmp_path):
    codes, s = run_composed(CASE, 'lockstep', 6000, tmp_path, faulty={'numerical_structure': NaNStructure},
                            overrides={'numerical_structure': {'fault_step': 2000}})
    trip = _assert_composed_abort(codes, s, EXIT_LIMIT, 'disturbance is nan (not finite) at step 2001')
    assert trip == 2001
    assert_ramped_bag(tmp_path / 'bag', trip, complete=('/table/state', '/controller/command',
                                                          '/structure/disturbance'))
    state = read_run(tmp_path / 'bag').topics['/table/state']
    assert np.all(np.isfinite(state.fields['displacement'])), 'the NaN reached the table'


@pytest.mark.graph
def test_command_beyond_the_stroke_is_never_applied(tmp_path):
    codes, s = run_composed(CASE, 'lockstep', 6000, tmp_path, faulty={'nsbc_controller': JumpController},
                            overrides={'nsbc_controller': {'fault_step': 2500, 'fault_offset': 0.5}})
    trip = _assert_composed_abort(codes, s, EXIT_LIMIT, 'command limit')
    assert trip == 2501
    assert_ramped_bag(tmp_path / 'bag', trip)
    assert np.max(np.abs(read_run(tmp_path / 'bag').topics['/table/state'].fields['command'])) < STROKE_LIMIT


@pytest.mark.graph
def test_unstable_controller_aborts_before_the_stroke(tmp_path):
    """A wrong-sign NSBC feedback gain grows sigma and the feedback; the interlock stops it at its bound."""
    case = Case(mode='nde', window=(0.0, 20.0), amplitude=0.5)
    codes, s = run_composed(case, 'lockstep', 20000, tmp_path, overrides={'nsbc_controller': {'feedback_gain': -2.0}})
    assert codes['table_plant'] == EXIT_LIMIT, codes
    assert 'feedback limit' in s['reason'] or 'nonlinear_signal limit' in s['reason'], s['reason']
    assert_ramped_bag(tmp_path / 'bag', int(s['steps']))


@pytest.mark.wallclock
def test_answers_delayed_past_the_watchdog_abort(tmp_path):
    codes, s = run_composed(CASE, 'wall', 3000, tmp_path, faulty={'numerical_structure': DelayedStructure},
                            overrides={'numerical_structure': {'fault_step': 1000, 'fault_delay_steps': 30}})
    if ended_by_a_stall(s, tmp_path / 'bag', plant_exit=codes['table_plant'], fault_steps=(1000, 1012)):
        return                          # the machine stalled the run outside the fault's steps: handled
    trip = _assert_composed_abort(codes, s, EXIT_WATCHDOG, 'watchdog: no answer from numerical_structure for 11 '
                                                          'consecutive steps')
    assert 1000 < trip <= 1012
    assert_ramped_bag(tmp_path / 'bag', trip)


def _states_under_test(codes: dict, s: dict, bag, fault_steps: tuple[int, int], under_test: slice):
    """The states of a composed wall-clock run whose fault must be ridden through, when the steps ``under_test``
    are there to be checked; None when the machine ended the run through the watchdog outside ``fault_steps``, or
    lost those steps (either checked in full: ``ended_by_a_stall``, ``lost_to_a_stall``)."""
    if ended_by_a_stall(s, bag, plant_exit=codes['table_plant'], fault_steps=fault_steps):
        return None
    assert s['status'] in ('finished', 'incomplete') and all(c == 0 for c in codes.values()), (codes, s)
    state = read_run(bag).topics['/table/state']
    if lost_to_a_stall(s, codes['table_plant']) and np.any(np.isnan(state.stamps[under_test])):
        return None
    return state


@pytest.mark.wallclock
def test_answers_delayed_within_the_watchdog_are_held(tmp_path):
    codes, s = run_composed(CASE, 'wall', 3000, tmp_path, faulty={'numerical_structure': DelayedStructure},
                            overrides={'numerical_structure': {'fault_step': 1000, 'fault_delay_steps': 5}})
    # The 5 held steps and the 10-step watchdog after them are the fault's: a trip there is a failure
    state = _states_under_test(codes, s, tmp_path / 'bag', fault_steps=(1000, 1016), under_test=slice(1001, 1006))
    if state is None:
        return
    assert np.all(state.fields['late_answers'][1001:1006] >= 1), 'the held steps are counted as late'
    assert s['status'] == 'incomplete' or s['lost_messages'] == 0


@pytest.mark.wallclock
def test_controller_stall_within_the_watchdog_is_bridged_smoothly(tmp_path):
    """Late commands are stood in for by the feed-forward continued along its slope. Stalled for 6 steps where
    the table moves fastest (0.56 m/s at step 4785), a held command would end in a 3-4 mm jump when the answers
    return; the stand-in keeps the command smooth. The stall is 6 steps, 4 inside the 10-step watchdog: an 8-step
    stall ended 9-12 consecutive late steps (the held answers come back in one burst while the late ticks are
    stretched to 1.6-1.8 ms), and in a test session that had collected every test module it tripped the watchdog
    in 1 of 4 runs, at this session's starting code (50a2430) as at its end."""
    codes, s = run_composed(CASE, 'wall', 6000, tmp_path, faulty={'nsbc_controller': DelayedController},
                            overrides={'nsbc_controller': {'fault_step': 4780, 'fault_delay_steps': 6}})
    state = _states_under_test(codes, s, tmp_path / 'bag', fault_steps=(4780, 4797), under_test=slice(4700, 4800))
    if state is None:
        return
    assert np.all(state.fields['late_answers'][4781:4787] >= 1)
    u = state.fields['command']
    rate = np.abs(np.diff(u[4770:4800])) / 1e-3
    typical = np.abs(np.diff(u[4700:4770])).max() / 1e-3
    # Measured with an 8-step stall: 0.5-0.84 m/s with the stand-in (wall clock, the feedback varies), 2.13 m/s with a
    # held command (a 6-step held command would jump about 3/4 of that).
    assert rate.max() < 3.0 * typical, (rate.max(), typical)


@pytest.mark.graph
def test_lockstep_answer_timeout_aborts(tmp_path):
    codes, s = run_composed(CASE, 'lockstep', 6000, tmp_path, faulty={'numerical_structure': DelayedStructure},
                            overrides={'numerical_structure': {'fault_step': 3000, 'fault_delay_steps': 10**6},
                                       'table_plant': {'answer_timeout': 1.0}})
    trip = _assert_composed_abort(codes, s, EXIT_WATCHDOG, 'watchdog: no answer to step 3000 within 1 s')
    assert trip == 3001
    assert_ramped_bag(tmp_path / 'bag', trip)


@pytest.mark.graph
def test_another_experiments_messages_on_the_domain_are_ignored(tmp_path):
    """A foreign controller answers every state with its own commands (another run's tag): the plant, the scorer
    and the recorder ignore them; the run is the offline simulation, step for step."""
    import rclpy

    from shake_table_graph.qos import step_qos
    from shake_table_graph.topics import COMMAND_TOPIC, STATE_TOPIC
    from shake_table_experiment.simulation import simulate
    from shake_table_msgs.msg import ControllerCommand, TableState

    def intruder(context):
        node = rclpy.create_node('other_experiment_controller', context=context)
        pub = node.create_publisher(ControllerCommand, COMMAND_TOPIC, step_qos())

        def answer(state):
            pub.publish(ControllerCommand(run=state.run ^ 1, step=state.step, command=0.2, feedforward=0.2,
                                          next_feedforward=0.2, diagnostics=[50.0, 50.0]))
        node.create_subscription(TableState, STATE_TOPIC, answer, step_qos())
        return node
    case = Case(mode='nde', window=(0.0, 3.0), amplitude=0.5)
    codes, s = run_composed(case, 'lockstep', 3000, tmp_path, extra=[intruder])
    assert s['status'] == 'finished' and all(c == 0 for c in codes.values()), (codes, s)
    run = read_run(tmp_path / 'bag')
    assert run.message_counts['/controller/command'] == 3000, 'a foreign command got into the bag'
    assert s['foreign_messages'] == 3000, 'the plant ignored (and counted) every foreign command'
    np.testing.assert_allclose(run.topics['/table/state'].fields['acceleration'], simulate(case).acceleration,
                               rtol=0, atol=1e-9)
    assert s['online_score']['S_t'] == pytest.approx(s['S_t'], abs=1e-6)


@pytest.mark.graph
def test_a_second_command_publisher_that_appears_mid_run_trips_the_interlock(tmp_path):
    """The probe of issue 30: a node that reads the run's tag from its states and, from step 1500 on, answers
    them with 20 mm commands carrying that tag. Its publisher appearing while the run is under way trips the
    interlock (ramp, exit 5), the reason naming the topic and the node; the bag keeps the run to the trip."""
    import rclpy

    from shake_table_graph.qos import step_qos
    from shake_table_graph.topics import COMMAND_TOPIC, STATE_TOPIC
    from shake_table_msgs.msg import ControllerCommand, TableState

    def intruder(context):
        node = rclpy.create_node('forgotten_controller', context=context)
        pubs = []

        def answer(state):
            if state.step >= 1500 and not pubs:
                pubs.append(node.create_publisher(ControllerCommand, COMMAND_TOPIC, step_qos()))
            if pubs:
                pubs[0].publish(ControllerCommand(run=state.run, step=state.step, command=0.02, feedforward=0.02,
                                                  next_feedforward=0.02))
        node.create_subscription(TableState, STATE_TOPIC, answer, step_qos())
        return node
    case = Case(mode='nde', window=(0.0, 6.0), amplitude=0.5)
    codes, s = run_composed(case, 'lockstep', 6000, tmp_path, extra=[intruder])
    assert s['status'] == 'aborted' and codes['table_plant'] == 5, (codes, s)
    assert 'a second publisher of /controller/command appeared at step' in s['reason'], s['reason']
    assert '/forgotten_controller' in s['reason'] and '/nsbc_controller' in s['reason'], s['reason']
    tripped = int(s['reason'].split('appeared at step ')[1].split(' ')[0])
    assert 1500 <= tripped < 6000, tripped
    assert_ramped_bag(tmp_path / 'bag', int(s['steps']), complete=('/table/state',))


@pytest.mark.graph
def test_a_second_controller_the_graph_knows_before_the_plant_matched_it_is_refused(tmp_path):
    """A forgotten controller whose publisher the ROS graph already knows while the plant's subscription has
    matched only one (two discovery events, told apart by a moment); the commands come through the middleware,
    as from an external controller. The refusal counted the matched publishers and the interlock took the graph's
    count at the start as its expectation, so such a run started with two controllers and nothing tripped: here
    the lockstep run finished. Both now count the larger of the two, and a run takes one."""
    import rclpy

    from shake_table_graph.qos import step_qos
    from shake_table_graph.topics import COMMAND_TOPIC
    from shake_table_msgs.msg import ControllerCommand
    from table_plant.node import TablePlantNode

    class MatchedOneOnly(TablePlantNode):
        def __init__(self, **kwargs) -> None:
            super().__init__(**kwargs)
            matched = self.cmd_sub.get_publisher_count
            self.cmd_sub.get_publisher_count = lambda: min(matched(), 1)

    def forgotten(context):
        node = rclpy.create_node('forgotten_controller', context=context)
        node.keep = node.create_publisher(ControllerCommand, COMMAND_TOPIC, step_qos())
        return node
    codes, s = run_composed(CASE, 'lockstep', 2000, tmp_path, faulty={'table_plant': MatchedOneOnly},
                            extra=[forgotten], in_process=('table_plant', 'numerical_structure'))
    assert codes['table_plant'] == 4, (codes, s)
    assert '2 nodes publish /controller/command (/forgotten_controller, /nsbc_controller)' in s['reason'], s
    assert s['steps'] == 0, 'the table never moved'


@pytest.mark.graph
def test_a_controller_the_graph_hears_of_after_the_start_is_not_a_second_one(tmp_path):
    """The other order of the two discovery events: the plant's subscription has matched the one controller and
    the run starts before the ROS graph knows that publisher (here the graph hears of it at step 500). The
    interlock took the graph's count at the start (0) as its expectation, and the graph's catching up tripped a
    run with one controller as "a second publisher appeared" (the suspected cause of one failure of the
    wall-clock external controller run in a CI emulation, which takes its commands through the middleware; that
    failure was not reproduced). The run finishes."""
    from shake_table_graph.topics import COMMAND_TOPIC
    from table_plant.node import TablePlantNode

    class GraphHearsLate(TablePlantNode):
        def count_publishers(self, topic: str) -> int:
            if topic == COMMAND_TOPIC and getattr(self, 'loop', None) is not None and self.loop.k < 500:
                return 0
            return super().count_publishers(topic)
    codes, s = run_composed(CASE, 'lockstep', 2000, tmp_path, faulty={'table_plant': GraphHearsLate},
                            in_process=('table_plant', 'numerical_structure'))
    assert s['status'] == 'finished' and codes['table_plant'] == 0, (codes, s)
    assert s['steps'] == 2000, s


@pytest.mark.graph
def test_a_plant_refuses_to_start_while_another_experiment_runs_on_its_domain(tmp_path):
    """Nodes started by hand have no launcher lock: the plant refuses when it hears another run's table running."""
    import rclpy

    from shake_table_graph.qos import latched_qos
    from shake_table_graph.topics import STATUS_TOPIC, run_tag
    from shake_table_msgs.msg import ExperimentStatus

    def other_experiment(context):
        node = rclpy.create_node('other_experiment_plant', context=context)
        pub = node.create_publisher(ExperimentStatus, STATUS_TOPIC, latched_qos())
        pub.publish(ExperimentStatus(run=run_tag('other-run'), run_id='other-run', state=ExperimentStatus.RUNNING,
                                     step=1234, total_steps=40000))
        node.keep = pub
        return node
    codes, s = run_composed(CASE, 'lockstep', 6000, tmp_path, extra=[other_experiment])
    assert codes['table_plant'] == 4, codes
    assert 'is held by experiment other-run (running, step 1234 of 40000)' in s['reason'], s
    assert s['steps'] == 0, 'the table never moved'


# -- nodes killed or signalled (the victim in a process of its own, wall clock) ------------------------------------

#: An answering node in a process of its own stalls for 10-90 ms now and then on 2 cores (docs/reliability.md): a
#: watchdog of 100 steps keeps those from ending the run before the fault under test, and still trips 100 ms
#: after it.
PROCESS_WATCHDOG = 100


@pytest.mark.wallclock
@pytest.mark.parametrize('victim,sig', [('numerical_structure', signal.SIGKILL), ('nsbc_controller', signal.SIGTERM)],
                         ids=['structure-SIGKILL', 'controller-SIGTERM'])
def test_answering_node_lost_mid_run_aborts_through_the_watchdog(tmp_path, victim, sig):
    """The victim alone in its process, the rest as the grouped launch has them (the loop's other nodes in one
    process, the recorder and the scorer in another), signalled at step 500.

    Every node in a process of its own and the signal at the first status past step 1000 (the probe then followed
    the 1 Hz status only) gave one CI failure: both answering processes stopped for 270-335 ms from step 988
    while the plant and the recorder ran on (the same machine stopped the recorder alone for 336 ms at step 988
    of the test before), and the watchdog rightly tripped before anything was signalled. Fewer processes and an
    earlier signal leave such a stop less time to fall before the fault."""
    survivor = 'nsbc_controller' if victim == 'numerical_structure' else 'numerical_structure'
    with ProcessGraph(write_params(CASE, 'wall', 6000, tmp_path, {'table_plant': {'watchdog_steps': PROCESS_WATCHDOG}},
                                   run_id=new_run_id()),
                      groups={'loop': ('table_plant', survivor), victim: (victim,),
                              'metrics': ('recorder', 'scorer')}) as graph:
        try:
            graph.wait_for_step(500)
            graph.signal(victim, sig)
            signalled = True
        except RunEndedFirst:           # a stall of the machine tripped the watchdog before step 500
            signalled = False
        codes = graph.wait()
    if not signalled:
        from shake_table_launch.run_summary import summarize_run
        assert ended_by_a_stall(summarize_run(tmp_path / 'bag', codes), tmp_path / 'bag', complete=('/table/state',),
                                plant_exit=codes['loop']), (codes, graph.log_tail())
        return
    from shake_table_launch.run_summary import summarize_run
    s = summarize_run(tmp_path / 'bag', codes)
    if victim not in s['reason'] and ended_by_a_stall(s, tmp_path / 'bag', complete=('/table/state',),
                                                      plant_exit=codes['loop']):
        return                          # a stall of the other nodes tripped the watchdog first: handled
    assert codes['loop'] == EXIT_WATCHDOG, (codes, graph.log_tail())
    assert codes[victim] == (-signal.SIGKILL if sig == signal.SIGKILL else 0), codes
    assert all(code == 0 for name, code in codes.items() if name not in ('loop', victim)), codes
    run = read_run(tmp_path / 'bag')
    assert run.status == 'aborted' and victim in run.reason, run.reason
    trip = run.steps_run
    assert 500 < trip < 6000
    answers = '/structure/disturbance' if victim == 'numerical_structure' else '/controller/command'
    present = np.flatnonzero(~np.isnan(run.topics[answers].stamps[:trip]))
    assert present.size == present[-1] + 1, 'the answers that were sent form a gap-free prefix'
    assert trip - present.size <= PROCESS_WATCHDOG + 2, 'the watchdog trips within its steps (+ one in flight)'
    assert_ramped_bag(tmp_path / 'bag', trip, complete=('/table/state',))


@pytest.mark.wallclock
@pytest.mark.parametrize('fault', [None, 'slow-publish:table_plant'], ids=['on-time', 'loop-behind-its-clock'])
def test_a_killed_recorder_is_noticed_within_a_second_and_loses_at_most_the_last_flush_interval(tmp_path, fault):
    """The loop's nodes in one process as ``shake-table run`` has them (the default watchdog), the recorder and
    the scorer each in its own, so that the recorder alone can be killed.

    ``loop-behind-its-clock``: from step 300 every state publish costs 1.5 ms, so the loop ticks back to back
    behind its schedule. Twice in CI a plant in that state (2010 spins for 6000 steps, 7.1 s of CPU) ran on to
    "finished" with its recorder killed: behind its clock it never handed the executor a turn, and with it went
    the interlock timers."""
    from shake_table_launch.run_summary import summarize_run
    with ProcessGraph(write_params(CASE, 'wall', 6000, tmp_path, run_id=new_run_id()),
                      groups={'loop': ('table_plant', 'nsbc_controller', 'numerical_structure'),
                              'recorder': ('recorder',), 'scorer': ('scorer',)}, fault=fault) as graph:
        try:
            graph.wait_for_step(2000)
            killed_at = graph.signal('recorder', signal.SIGKILL)
        except RunEndedFirst:           # a stall of the machine tripped the watchdog before step 2000
            killed_at = None
        codes = graph.wait()
    if killed_at is None:
        assert ended_by_a_stall(summarize_run(tmp_path / 'bag', codes), tmp_path / 'bag', complete=('/table/state',),
                                plant_exit=codes['loop']), (codes, graph.log_tail())
        return
    assert codes['recorder'] == -signal.SIGKILL
    end = tmp_path / 'plant_end.json'
    assert end.stat().st_mtime > killed_at, (
        f'the run ended {killed_at - end.stat().st_mtime:.2f} s before the kill: {end.read_text()}')
    assert codes['loop'] == EXIT_WATCHDOG, (codes, graph.log_tail())
    # The plant's log: "[ERROR] [<epoch s>] [table_plant]: INTERLOCK at step N: recorder silent for ..."
    trip = next(line for line in graph.log_tail(lines=40).splitlines() if 'INTERLOCK' in line)
    noticed = float(trip.split('] [', 2)[1]) - killed_at
    silence = re.search(r'recorder silent for [\d.]+ s \(> (?P<limit>[\d.]+) s\)'
                        r'(?:.*this check came (?P<gap>[\d.]+) s after the one before)?', trip)
    if silence is None:                 # the scorer's silence (a stall of its process) came first: handled
        assert stalled_node(trip) == 'scorer', trip
        print(f'a stall of the scorer ended the run first, handled: {trip}')
    else:
        # What the interlock guarantees: it notices a silence at its first check past the limit, so at most the
        # limit plus the interval since the check before; an interval past STALL_S (the loop's process did not
        # run) is named in the reason, with its length.
        gap = float(silence['gap'] or 0.0)
        bound = float(silence['limit']) + max(gap, STALL_S) + 0.05
        print(f'noticed {noticed:.3f} s after the kill (bound {bound:.2f} s): {trip}')
        assert noticed < bound, f'the recorder was noticed {noticed:.2f} s after its death: {trip}\n' + graph.log_tail(
            lines=40)
    s = summarize_run(tmp_path / 'bag', codes)
    assert s['status'] == 'aborted' and 'recorder killed by SIGKILL' in s['reason'], s
    assert 'the run: ' in s['reason'] and (silence is None or 'the run: recorder silent for' in s['reason']), (
        'the plant\'s own record of the end (plant_end.json)', s['reason'])
    assert s['bag_recovered']['chunks'] >= 2
    assert (tmp_path / 'bag' / 'metadata.yaml').is_file() and (tmp_path / 'bag.killed').is_dir()
    state = read_run(tmp_path / 'bag').topics['/table/state']
    stamps = state.stamps
    assert not np.any(np.isnan(stamps)), 'the recovered states form a gap-free prefix'
    lost_s = killed_at - stamps[-1]
    assert lost_s <= 0.5 + 0.3, f'{lost_s:.3f} s of states lost: more than the 0.5 s flush interval'


@pytest.mark.wallclock
@pytest.mark.parametrize('sig,launch,twice', [(signal.SIGINT, 'grouped', False), (signal.SIGTERM, 'processes', False),
                                              (signal.SIGINT, 'grouped', True)],
                         ids=['SIGINT-grouped', 'SIGTERM-processes', 'SIGINT-twice-grouped'])
def test_signal_to_the_run_ramps_to_neutral_and_finalises_the_bag(tmp_path, sig, launch, twice):
    """A second signal 0.3 s into the 1 s ramp (an impatient Ctrl-C) does not cut it: the ramp completes."""
    out = tmp_path / 'run'
    # One process per node stalls for 10-90 ms now and then on 2 cores (docs/reliability.md): the signal is under
    # test there, not the watchdog. The grouped launch keeps the default.
    watchdog = ['--watchdog-steps', '500'] if launch == 'processes' else []
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', '--duration', '10', '--amplitude', '0.5',
                             '--launch', launch, *watchdog, '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        try:
            wait_for_step(1500, 90.0, run_dir=out, proc=proc)
            signalled = True
        except RunEndedFirst:           # a stall of the machine tripped the watchdog before step 1500
            signalled = False
        if signalled:
            proc.send_signal(sig)
            if twice:
                time.sleep(0.3)
                proc.send_signal(sig)
        output, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
    complete = ('/table/state', '/controller/command', '/structure/disturbance')
    if not signalled:
        summary = json.loads((out / 'summary.json').read_text())
        assert ended_by_a_stall(summary, out / 'bag', complete, plant_exit=proc.returncode), output
        return
    assert proc.returncode == EXIT_SIGNAL, output
    name = signal.Signals(sig).name
    assert f'the run aborted: {name} received' in output, output
    if twice:
        assert f'{name} again: the table is being ramped to neutral; waiting for it' in output, output
        assert (out / 'plant_end.json').is_file()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'aborted' and summary['reason'].startswith(f'{name} received')
    plant = 'loop' if launch == 'grouped' else 'table_plant'
    assert summary['lost_messages'] == 0 and summary['exit_codes'][plant] == EXIT_SIGNAL
    assert all(code == 0 for n, code in summary['exit_codes'].items() if n != plant), summary['exit_codes']
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert_ramped_bag(out / 'bag', int(summary['steps']), complete=complete)


@pytest.mark.wallclock
def test_a_disk_that_fills_during_the_run_ends_it_through_the_interlock(tmp_path):
    """The run's output on a small tmpfs that another process fills at step 3000: the recorder reports it, the
    interlock ramps the table (exit 5, the reason naming the recorder and the full disk), the summary is printed
    where it cannot be written, and once space is freed ``recover`` gives the bag of every flushed step."""
    import os
    import re
    if os.geteuid() != 0:
        pytest.skip('mounting a small tmpfs needs root')
    disk = tmp_path / 'disk'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=16m', 'tmpfs', str(disk)], capture_output=True,
                             text=True)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {mounted.stderr.strip()}')
    try:
        out = disk / 'run'
        proc = subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', '--duration', '20', '--out', str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            try:
                wait_for_step(3000, 90.0, run_dir=out, proc=proc)     # this run's step 3000, not another run's
            except RunEndedFirst:           # a stall of the machine tripped the watchdog before step 3000
                proc.wait(timeout=60)
                summary = json.loads((out / 'summary.json').read_text())
                assert ended_by_a_stall(summary, out / 'bag', plant_exit=proc.returncode), summary
                return
            filler = disk / 'filler'
            # the run's own files at step 3000: ~1.5 MB (435 B a step); more would be the run filling the disk
            run_bytes = sum(f.stat().st_size for f in out.rglob('*') if f.is_file())
            assert run_bytes < 6_000_000, sorted((f.stat().st_size, str(f)) for f in out.rglob('*') if f.is_file())
            try:
                with open(filler, 'wb') as f:             # what else fills the disk: to the last byte
                    while True:
                        f.write(b'\0' * 65536)
                        f.flush()
            except OSError:
                pass                                      # full (the open itself fails once nothing is left)
            output, _ = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 5, output
        fault = re.search(r'recorder failed at step (\d+): no space left on device writing \S+ \(the file keeps at '
                          r'least the (\d+) steps of its last flush', output)
        assert fault, output
        flushed = int(fault.group(2))
        assert 2000 < flushed <= int(fault.group(1)), fault.group(0)
        assert 'summary.json cannot be written' in output and '"status": "aborted"' in output, output
        assert 'shake-table recover' in output
        filler.unlink(missing_ok=True)
        recovered = subprocess.run([str(ROOT / 'scripts' / 'shake-table'), 'recover', str(out / 'bag')],
                                   capture_output=True, text=True, timeout=120)
        assert recovered.returncode == 0, recovered.stdout + recovered.stderr
        state = read_run(out / 'bag').topics['/table/state']
        assert not np.any(np.isnan(state.stamps)), 'the recovered states form a gap-free prefix'
        assert flushed <= state.stamps.size <= int(fault.group(1)), (flushed, state.stamps.size)
    finally:
        subprocess.run(['umount', '-l', str(disk)], capture_output=True)
