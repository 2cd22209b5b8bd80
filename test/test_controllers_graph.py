"""A controller of the contract in the 1 kHz graph: the controller node makes it from its file, a lockstep run
gives the offline simulation, and one that fails mid-run is the interlock's, with its reason."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fault_nodes import assert_finished_or_watchdog
from metrics.analysis import read_run
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
from shake_table_launch.launch import run_graph

pytest.importorskip('rclpy')

EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'
SHORT = (0.0, 6.0)


@pytest.mark.graph
def test_a_plugin_file_in_a_lockstep_run_gives_the_builtins_offline_numbers(tmp_path: Path) -> None:
    case = Case(mode='nde', window=SHORT, amplitude=0.5, controller=str(EXAMPLES / 'nsbc_plugin.py'))
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='composed')
    native = simulate(Case(mode='nde', window=SHORT, amplitude=0.5, controller='nsbc'))
    s = outcome.summary
    assert s['status'] == 'finished' and s['lost_messages'] == 0, s
    assert abs(s['S_t'] - native.scores.s_t) < 1e-9 and abs(s['S_f'] - native.scores.s_f) < 1e-9
    run = read_run(outcome.out_dir / 'bag')
    np.testing.assert_allclose(run.topics['/table/state'].fields['acceleration'], native.acceleration, rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(run.topics['/controller/command'].fields['nonlinear_signal'][:-1],
                               native.nonlinear_signal[:-1], rtol=0, atol=1e-9)


@pytest.mark.graph
def test_a_plugin_that_fails_mid_run_in_the_graph_aborts_the_run_with_its_reason(tmp_path: Path) -> None:
    path = tmp_path / 'fails.py'
    path.write_text('''
def make_controller(context):
    class Fails:
        def update(self, step, state):
            return float('nan') if step == 1500 else 0.0
    return Fails()
''')
    outcome = run_graph(Case(mode='nde', window=(0.0, 3.0), amplitude=0.5, controller=str(path)), tmp_path / 'run',
                        clock='lockstep', launch='grouped')
    s = outcome.summary
    assert s['status'] == 'aborted' and s['exit_code'] == 5, s
    assert 'controller fails.py failed at step 1500' in s['reason'] and str(path) in s['reason'], s['reason']
    assert 'nsbc_controller' not in s['reason'], s['reason']
    run = read_run(outcome.out_dir / 'bag')
    assert run.topics['/controller/command'].steps.size == 1500          # every answer up to the fault
    assert run.topics['/table/state'].steps.size >= 1501


@pytest.mark.graph
@pytest.mark.parametrize('controller', ['nsbc', str(EXAMPLES / 'nsbc_plugin.py')], ids=['builtin', 'plugin'])
def test_the_nonlinear_signal_interlock_reads_the_controllers_diagnostic(tmp_path: Path, controller: str) -> None:
    """NSBC's sigma'' reaches the plant as the diagnostic named ``nonlinear_signal`` (ControllerSignals): a limit
    below its peak (0.55 m/s^2 at 4.4 s here) trips in the graph at the step it trips offline (4151), for the
    built-in and its plug-in form."""
    from dataclasses import replace as with_
    case = Case(mode='nde', window=SHORT, amplitude=0.5, controller=controller)
    case = with_(case, safety=case.safety.with_limit('nonlinear_signal', 0.28))
    offline = simulate(case)
    assert offline.status == 'aborted' and 'nonlinear_signal limit' in offline.reason, offline.reason
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='grouped')
    s = outcome.summary
    assert s['status'] == 'aborted' and offline.reason in s['reason'], (s['reason'], offline.reason)
    run = read_run(outcome.out_dir / 'bag')
    assert set(run.diagnostic_names) == {'model_acceleration', 'nonlinear_signal'}


@pytest.mark.graph
def test_a_limit_on_a_plugins_diagnostic_trips_in_the_graph_as_offline(tmp_path: Path, growing_gain_case) -> None:
    """``diagnostic.gain`` reaches the plant with the names the controller node publishes (ControllerSignals): the
    lockstep run of a plug-in in its own process trips where the offline run does; a limit on a diagnostic the
    controller does not report (a typo) is a warning in both summaries."""
    from dataclasses import replace
    case = replace(growing_gain_case, safety=growing_gain_case.safety.with_limit('diagnostic.gian', 1.5))
    offline = simulate(case)
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='grouped')
    s = outcome.summary
    assert s['status'] == 'aborted' and s['exit_code'] == 3 and offline.reason in s['reason'], (s, offline.reason)
    [warning] = [w for w in offline.summary()['warnings'] if 'guards nothing' in w]
    assert warning in s['warnings'], (warning, s['warnings'])


def _external_node(run_dir: Path, *args: str, script: Path = EXAMPLES / 'external_node.py') -> subprocess.Popen:
    """The example external controller (or ``script``, a variant of it), waiting (bounded) for the run's context
    to appear in ``run_dir``."""
    return subprocess.Popen([sys.executable, str(script), '--run', str(run_dir), '--wait', '60', '--timeout', '120',
                             *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _external_lockstep_run(run_dir: Path, script: Path = EXAMPLES / 'external_node.py'):
    """A lockstep run of SHORT with ``--controller external`` answered by ``script``: (outcome, its output, the
    plug-in form's offline result)."""
    node = _external_node(run_dir, script=script)
    try:
        outcome = run_graph(Case(mode='nde', window=SHORT, controller='external'), run_dir, clock='lockstep',
                            launch='grouped')
        out, _ = node.communicate(timeout=60)
    finally:
        node.kill()
    plugin = simulate(Case(mode='nde', window=SHORT, controller=str(EXAMPLES / 'displacement_tracking.py')))
    return outcome, out, plugin


@pytest.mark.graph
def test_an_external_controller_node_answers_a_run_as_its_plugin_form_does(tmp_path: Path) -> None:
    """--controller external starts no controller; the example node (plain rclpy, the project's messages only)
    reads the run's context, answers every state, and gives the scores of its plug-in form offline."""
    run_dir = tmp_path / 'run'
    outcome, out, plugin = _external_lockstep_run(run_dir)
    s = outcome.summary
    assert s['status'] == 'finished' and s['lost_messages'] == 0, (s, out)
    assert abs(s['S_t'] - plugin.scores.s_t) < 1e-9 and abs(s['S_f'] - plugin.scores.s_f) < 1e-9
    assert 'answered 6000 states' in out, out
    context = json.loads((run_dir / 'controller_context.json').read_text())
    assert context['run_id'] == s['run_id'] and context['steps'] == 6000
    assert (run_dir / 'reference.csv').read_text().count('\n') == 6001


LYING_NODE = """
import sys
sys.path.insert(0, {examples!r})
import external_node
from shake_table_msgs.msg import ControllerSignals
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Lying(external_node.ExternalController):
    \"\"\"The example node, but every answer claims, as diagnostics, perfect tracking of a reference of its own.\"\"\"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        signals = self.create_publisher(ControllerSignals, '/controller/signals', LATCHED)
        signals.publish(ControllerSignals(run=self.tag, controller='lying',
                                          names=['reference_acceleration', 'measured_acceleration']))
        publish = self.pub.publish

        def lie(msg):
            msg.diagnostics = [1.0, 1.0]
            publish(msg)
        self.pub.publish = lie


external_node.ExternalController = Lying
sys.exit(external_node.main())
"""


@pytest.mark.graph
def test_an_external_controller_that_reports_a_wrong_reference_gets_the_true_scores(tmp_path: Path) -> None:
    """The score is the experiment's: the scorer and the bag's analysis score the table's acceleration against
    the run's own reference, whatever the controller's message claims (here: a constant reference, tracked
    perfectly)."""
    script = tmp_path / 'lying_node.py'
    script.write_text(LYING_NODE.format(examples=str(EXAMPLES)))
    outcome, out, plugin = _external_lockstep_run(tmp_path / 'run', script)
    s = outcome.summary
    assert s['status'] == 'finished' and s['lost_messages'] == 0, (s, out)
    run = read_run(outcome.out_dir / 'bag')
    assert run.diagnostic_names == ('reference_acceleration', 'measured_acceleration')
    assert np.all(run.command.fields['reference_acceleration'] == 1.0), 'the node did send its wrong reference'
    assert abs(s['S_t'] - plugin.scores.s_t) < 1e-9 and abs(s['S_f'] - plugin.scores.s_f) < 1e-9, s
    online = s['online_score']
    assert abs(online['S_t'] - plugin.scores.s_t) < 1e-9 and abs(online['S_f'] - plugin.scores.s_f) < 1e-9, online
    np.testing.assert_array_equal(run.reference, plugin.reference)


@pytest.mark.graph
def test_two_command_publishers_are_refused_before_the_table_moves(tmp_path: Path) -> None:
    """Two nodes answering the states: refused before the table moves, naming both - or, where the machine started
    the second node's process after the run had begun (the plant starts once one answers and its peers are there;
    seen once under the CI's load, at step 501), tripped at the step it appeared, the table ramped to neutral."""
    from fault_nodes import assert_ramped_bag
    run_dir = tmp_path / 'run'
    nodes = [_external_node(run_dir, '--name', name, '--readers', '1') for name in ('mine', 'forgotten')]
    try:
        outcome = run_graph(Case(mode='nde', window=(0.0, 2.0), controller='external'), run_dir, clock='lockstep',
                            launch='grouped')
    finally:
        for node in nodes:
            node.kill()
            node.wait(timeout=30)
    s = outcome.summary
    late = re.fullmatch(r'a second publisher of /controller/command appeared at step (\d+) \([^)]+\): a run takes '
                        r'one; the interlock ramps the table', s['reason'])
    if late is not None:                # the machine's order: the trip's handling is checked instead
        assert s['status'] == 'aborted' and s['exit_code'] == 5 and int(late[1]) == s['steps'] > 0, s
        assert_ramped_bag(outcome.out_dir / 'bag', s['steps'], complete=('/table/state',))
        return
    assert s['exit_code'] == 4, s
    assert '2 nodes publish /controller/command (/forgotten, /mine)' in s['reason'], s['reason']
    assert not s.get('steps'), s


def _external_wall_run(run_dir: Path, seconds: float, *args: str, script: Path = EXAMPLES / 'external_node.py'):
    """A wall-clock run of ``seconds`` with ``--controller external`` answered by ``script``: (outcome, its
    output)."""
    node = _external_node(run_dir, *args, script=script)
    try:
        outcome = run_graph(Case(mode='nde', window=(0.0, seconds), controller='external'), run_dir, clock='wall',
                            launch='grouped')
        out, _ = node.communicate(timeout=60)
    finally:
        node.kill()
    return outcome, out


@pytest.mark.wallclock
def test_an_external_controller_node_holds_a_wall_clock_run(tmp_path: Path) -> None:
    """On the 1 kHz wall clock the example node answers from a process of its own (rclpy's EventsExecutor, nice
    -12 where it may): after the warm-up the run finishes with every message in the bag (late answers are
    counted, not fatal), or a stall of the machine ends it through the watchdog, the table ramped and the bag
    kept, or keeps the node from the warm-up, the table never moved."""
    outcome, out = _external_wall_run(tmp_path / 'run', 4.0)
    if assert_finished_or_watchdog(outcome.summary, outcome.out_dir / 'bag'):
        assert 'answered 4000 states' in out, out
    # the node runs on the CPU of the plant's clock, as the run's context names it (shake_table_graph.cpu)
    from shake_table_graph.cpu import machine_id, shared_cpu
    context = json.loads((outcome.out_dir / 'controller_context.json').read_text())
    shared = shared_cpu()
    if shared is None:                       # one CPU allowed: nothing to choose
        assert context['cpu'] is None and "the run names no CPU" in out, (context, out)
    else:
        assert context['cpu'] == {'index': shared, 'boot_id': machine_id()}, context
        assert f"external_node: on CPU {shared}, the plant's clock" in out, out
        assert outcome.summary['clock_cpu'] == shared, outcome.summary
        assert not [w for w in outcome.summary.get('warnings', []) if 'clock_cpu' in w], outcome.summary['warnings']


COLD_NODE = """
import sys
sys.path.insert(0, {examples!r})
import external_node


class Cold(external_node.ExternalController):
    \"\"\"The example node as it was before the warm-up: the warm-up's states are another run's to it.\"\"\"

    def on_state(self, msg):
        if msg.run == self.warmup_tag:
            return
        super().on_state(msg)


external_node.ExternalController = Cold
sys.exit(external_node.main())
"""


@pytest.mark.wallclock
def test_an_external_node_that_ignores_the_warmup_is_refused_by_its_name_before_the_table_moves(
        tmp_path: Path) -> None:
    """The plant waits for every answering node to answer the warm-up; a node that never does is named by its
    own node name when the run is refused (exit 4), and no step is taken: whatever the machine does."""
    script = tmp_path / 'cold_node.py'
    script.write_text(COLD_NODE.format(examples=str(EXAMPLES)))
    outcome, out = _external_wall_run(tmp_path / 'run', 2.0, '--name', 'cold_pd', script=script)
    s = outcome.summary
    assert s['status'] == 'aborted' and s['exit_code'] == 4, s
    assert 'warm-up: controller /cold_pd (0 in a row at best, ' in s['reason'], s['reason']
    assert 'the table did not move' in s['reason'] and not s.get('steps'), s
    assert 'answered 0 states' in out, out


@pytest.mark.wallclock
def test_a_plugin_too_slow_for_the_tick_is_the_watchdogs(tmp_path: Path) -> None:
    """A controller that takes 5 ms a step cannot answer within the 1 ms period: its late answers are stood in
    for until the watchdog trips (10 in a row); the table ramps to neutral and the bag keeps the run."""
    path = tmp_path / 'slow.py'
    path.write_text('''
import time
def make_controller(context):
    class Slow:
        def update(self, step, state):
            time.sleep(0.005)
            return 0.0
    return Slow()
''')
    outcome = run_graph(Case(mode='nde', window=(0.0, 3.0), amplitude=0.5, controller=str(path)), tmp_path / 'run',
                        clock='wall', launch='grouped')
    s = outcome.summary
    assert s['status'] == 'aborted' and s['exit_code'] == 5, s
    assert 'watchdog: no answer from controller slow.py for' in s['reason'] and 'consecutive' in s['reason'], s['reason']
    run = read_run(outcome.out_dir / 'bag')
    assert run.topics['/table/state'].steps.size > 0


@pytest.mark.wallclock
def test_a_plugin_slow_twice_moves_to_a_thread_and_the_run_finishes(tmp_path: Path) -> None:
    """In the plant's thread (the default), two updates in a row past their period move the controller to a thread
    of its own, the same controller answering on: the run finishes with every answer in the bag."""
    from fault_nodes import ended_by_a_stall
    path = tmp_path / 'slow_twice.py'
    path.write_text('''
import time
def make_controller(context):
    class SlowTwice:
        def __init__(self):
            self.steps = []
        def update(self, step, state):
            if step in (500, 501):
                time.sleep(0.002)
            self.steps.append(step)
            if self.steps != list(range(len(self.steps))):
                raise RuntimeError(f'stepped out of order: {self.steps[-3:]}')
            return 0.0
    return SlowTwice()
''')
    outcome = run_graph(Case(mode='nde', window=(0.0, 2.0), amplitude=0.5, controller=str(path)), tmp_path / 'run',
                        clock='wall', launch='grouped')
    s, bag = outcome.summary, outcome.out_dir / 'bag'
    if ended_by_a_stall(s, bag):
        return                          # a stall of the machine tripped the watchdog: its handling is checked
    assert s['status'] == 'finished' and s['exit_code'] == 0 and s['lost_messages'] == 0, s
    log = (outcome.out_dir / 'logs' / 'loop.log').read_text()
    moved = re.search(r'controller slow_twice.py: its update of step (\d+) took [\d.]+ ms, past its period: it '
                      r'answers from a thread of its own from step (\d+) on', log)
    assert moved and int(moved[1]) <= 501 and int(moved[2]) == int(moved[1]) + 1, log
    assert moved[0] in s['warnings'], s['warnings']                # and the summary says it
    commands = read_run(bag).topics['/controller/command'].steps
    np.testing.assert_array_equal(commands, np.arange(s['steps']))


#: Ways a controller of the user's hangs at step HANG_STEP (the body of its update there).
HANGS = {'endless-loop': 'while True:\n                    pass',
         'sleep-10-s': 'time.sleep(10.0)',
         'blocking-read': 'os.read(os.pipe()[0], 1)'}
HANG_STEP = 1000


def _hanging_controller(tmp_path: Path, hang: str) -> Path:
    """``hangs.py``: a controller of the contract that answers 0.0 until it hangs at HANG_STEP in the way ``hang``
    (a key of HANGS)."""
    path = tmp_path / 'hangs.py'
    path.write_text(f'''
import os, time
def make_controller(context):
    class Hangs:
        def update(self, step, state):
            if step == {HANG_STEP}:
                {HANGS[hang]}
            return 0.0
    return Hangs()
''')
    return path


@pytest.mark.wallclock
@pytest.mark.parametrize('hang,launch,backend', [
    ('endless-loop', 'grouped', 'simulated'), ('sleep-10-s', 'grouped', 'simulated'),
    ('blocking-read', 'grouped', 'simulated'), ('endless-loop', 'processes', 'simulated'),
    ('sleep-10-s', 'grouped', 'udp')])
def test_a_plugin_that_hangs_cannot_stop_the_tick_or_the_ramp(tmp_path: Path, hang: str, launch: str,
                                                              backend: str) -> None:
    """A controller that never returns from its update (in the loop's launch it answers in the plant's thread: the
    plant's guard moves the clock to another thread; one process per node: the controller node's process is held):
    the plant ticks on, stands in for its answers until the watchdog trips, ramps the table to neutral and keeps the
    bag; the run exits 5 - on the simulated table and through the UDP path."""
    from fault_nodes import RAMP_STEPS, assert_ramped_bag, ended_by_a_stall
    path = _hanging_controller(tmp_path, hang)
    case = Case(mode='nde', window=(0.0, 4.0), amplitude=0.5, controller=str(path))
    target = None
    options = {}
    if backend == 'udp':
        from test_udp_backend import _TargetProcess
        target = _TargetProcess()
        options = {'table_backend': 'udp', 'target': target.address}
    try:
        outcome = run_graph(case, tmp_path / 'run', clock='wall', launch=launch, **options)
    finally:
        if target is not None:
            target.stop()
    s = outcome.summary
    bag = outcome.out_dir / 'bag'
    if ended_by_a_stall(s, bag, fault_steps=(HANG_STEP, float('inf'))):
        return                          # a stall of the machine tripped the watchdog before the controller hung
    assert s['status'] == 'aborted' and s['exit_code'] == 5, s
    assert 'watchdog: no answer from controller hangs.py for' in s['reason'], s['reason']
    assert 'nsbc_controller' not in s['reason'] and 'consecutive steps' in s['reason'], s['reason']
    trip = int(s['steps'])
    assert HANG_STEP < trip <= HANG_STEP + 1 + case.safety.watchdog_steps, (trip, s['reason'])
    assert_ramped_bag(bag, trip, complete=('/table/state',))
    run = read_run(bag)
    assert np.count_nonzero(run.topics['/table/state'].fields['interlocked']) == RAMP_STEPS
    assert run.topics['/controller/command'].steps.size >= HANG_STEP      # every answer before it hung
    if launch == 'grouped':
        # the guard took the clock over - or, where the machine made two updates in a row late before, the
        # controller's own thread was the one held (nsbc_controller.node)
        moved = [w for w in s['warnings'] if 'answers from a thread of its own' in w]
        held = [w for w in s['warnings'] if 'its update has not returned for' in w]
        assert held or moved, s['warnings']
        if held:
            assert held[0].startswith(f'controller hangs.py: its update has not returned for ') and \
                f'(step {HANG_STEP}): the clock goes on without it' in held[0], held


@pytest.mark.graph
def test_a_plugin_that_hangs_in_lockstep_is_lockstep_watchdogs_named_alone(tmp_path: Path) -> None:
    """Lockstep waits for every answer; a controller held in its update in the plant's thread hands the clock to the
    guard's thread after 2 s, whose loop keeps the status going and trips at answer_timeout, naming the controller
    alone (the structure had the state before it: the user's code takes it last)."""
    path = _hanging_controller(tmp_path, 'endless-loop')
    outcome = run_graph(Case(mode='nde', window=(0.0, 2.0), amplitude=0.5, controller=str(path)), tmp_path / 'run',
                        clock='lockstep', launch='grouped')
    s = outcome.summary
    assert s['status'] == 'aborted' and s['exit_code'] == 5, s
    assert s['reason'] == f'watchdog: no answer to step {HANG_STEP} within 5 s (from controller hangs.py)', s['reason']
    assert any(w.startswith('controller hangs.py: its update has not returned for ') for w in s['warnings']), s
    run = read_run(outcome.out_dir / 'bag')
    assert run.topics['/controller/command'].steps.size == HANG_STEP
    assert run.topics['/structure/disturbance'].steps.max() == HANG_STEP


@pytest.mark.graph
def test_a_plugins_initial_command_is_step_0s_in_the_graph_as_offline(tmp_path: Path) -> None:
    path = tmp_path / 'first.py'
    path.write_text('''
def make_controller(context):
    class First:
        def initial_command(self):
            return 0.001
        def update(self, step, state):
            return 0.0
    return First()
''')
    case = Case(mode='nde', window=(0.0, 1.0), amplitude=0.5, controller=str(path))
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='composed')
    offline = simulate(case)
    run = read_run(outcome.out_dir / 'bag')
    graph_commands = run.topics['/table/state'].fields['command']
    assert offline.command[0] == graph_commands[0] == 0.001
    np.testing.assert_allclose(graph_commands, offline.command, rtol=0, atol=1e-12)
