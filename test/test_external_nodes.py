"""``shake-table run --external``: nodes the user starts by hand, by the command the run prints; the run is as
a run of its own nodes (scores, bag, exit statuses), and a second publisher of the structure's answers is refused
before the table moves, as a second controller is."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import LOCKSTEP_RUN
from external_runs import external_controller, finish, printed_commands, start_node, start_run, wait_for_step
from fault_nodes import RunEndedFirst, assert_ramped_bag, ended_by_a_stall
from metrics.analysis import read_run

pytest.importorskip('rclpy')



@pytest.mark.graph
@pytest.mark.parametrize('given,node', [('structure', 'numerical_structure'), ('controller', 'nsbc_controller')])
def test_a_node_started_by_the_printed_command_gives_the_plain_runs_numbers(tmp_path: Path, plain_lockstep_run,
                                                                             given, node) -> None:
    out = tmp_path / 'run'
    run = start_run((*LOCKSTEP_RUN, '--external', given), out)
    [command] = printed_commands(run, out, 1)
    assert command[1:3] == [node, node], command
    assert command[-2:] == ['--params-file', str((out / 'params.yaml').resolve())], command
    proc = start_node(command, tmp_path / 'node.log')
    s = finish(run, out, [proc])
    assert s['_exit'] == 0 and s['status'] == 'finished', s['_output']
    assert proc.returncode == 0, (tmp_path / 'node.log').read_text()
    label = f'{given} /{node}'                  # named by its own node name, as the graph told it
    assert s['external_nodes'] == [label]
    assert f'external  {label}: started by hand' in s['_output']
    assert s['lost_messages'] == 0 and s['steps'] == plain_lockstep_run['steps'] == 2000
    for key in ('S_t', 'S_f'):
        assert abs(s[key] - plain_lockstep_run[key]) < 1e-9, (key, s[key], plain_lockstep_run[key])
    ours, plain = read_run(out / 'bag'), read_run(plain_lockstep_run['_out'] / 'bag')
    for topic, name in (('/structure/disturbance', 'disturbance'), ('/controller/command', 'command'),
                        ('/table/state', 'acceleration')):
        np.testing.assert_array_equal(ours.topics[topic].fields[name], plain.topics[topic].fields[name])


@pytest.mark.graph
def test_two_structures_are_refused_before_the_table_moves(tmp_path: Path) -> None:
    """The printed command run twice (a structure of another session left running, say): the run refuses to
    start, naming both, and the table never moves. The controller is external too, so that the plant cannot start
    before both structures are matched: the refusal is what is tested, not a race."""
    out = tmp_path / 'run'
    run = start_run((*LOCKSTEP_RUN, '--external', 'numerical_structure', '--controller', 'external'), out)
    [command] = printed_commands(run, out, 1)
    logs = [tmp_path / 'first.log', tmp_path / 'second.log']
    structures = [start_node(command, logs[0]), start_node([*command, '-r', '__node:=forgotten_structure'], logs[1])]
    # the plant may refuse as soon as it sees both (before they see it); else the controller completes the peers
    deadline = time.monotonic() + 60
    while run.poll() is None and not all('answer subscribers matched' in log.read_text() for log in logs):
        assert time.monotonic() < deadline, [log.read_text() for log in logs]
        time.sleep(0.1)
    nodes = [*structures, external_controller(out)] if run.poll() is None else structures
    s = finish(run, out, [])
    for node in nodes:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
    assert s['_exit'] == 4, s['_output']
    assert '2 nodes publish /structure/disturbance (/forgotten_structure, /numerical_structure)' in s['reason'], \
        s['reason']
    assert 'a run takes one structure' in s['reason']
    assert not s.get('steps') and not (out / 'bag').exists(), s


@pytest.mark.wallclock
def test_an_external_structure_that_dies_mid_run_ends_it_as_a_local_one_would(tmp_path: Path) -> None:
    """SIGKILL of the hand-started structure past step 1000 of a wall-clock run: the plant's watchdog ends the run
    with the ramp to neutral, exit 5, and the bag holds every step to that point. (One that stalls is the link
    taken down in test_two_hosts; SIGSTOP of it here ended the same way, exit 5 through the watchdog.)"""
    out = tmp_path / 'run'
    run = start_run(('--duration', '6', '--external', 'structure'), out)
    [command] = printed_commands(run, out, 1)
    node = start_node(command, tmp_path / 'structure.log')
    try:
        try:
            stopped_after = wait_for_step(run, out, 1000)
            os.kill(node.pid, signal.SIGKILL)
        except RunEndedFirst:           # a stall of the machine tripped the watchdog before step 1000
            stopped_after = None
        s = finish(run, out)
    finally:
        node.kill()
        node.wait(timeout=30)
    if stopped_after is None:
        assert ended_by_a_stall(s, out / 'bag', plant_exit=s['_exit']), s['_output']
        return
    assert s['_exit'] == 5 and s['status'] == 'aborted', s['_output']
    assert 'watchdog' in s['reason'] and 'numerical_structure' in s['reason'], s['reason']
    assert s['steps'] >= stopped_after, (s['steps'], stopped_after)
    assert_ramped_bag(out / 'bag', int(s['steps']))


@pytest.mark.unit
@pytest.mark.parametrize('args,message', [
    (['--external', 'recorder'], 'recorder runs where shake-table run runs'),
    (['--external', 'plant'], "there is no node 'plant'"),
    (['--external', ','], 'names no node'),
    (['--mode', 'mounted', '--external', 'structure'], 'the mounted mode has no structure node'),
    (['--live-host', '0.0.0.0'], '--live-host is for a run with --live'),
    (['--live', '18765', '--live-host', '10.254.254.254'], 'not an address of this machine'),
    (['--live', '18765', '--live-host', 'no such host'], 'not an address'),
], ids=['recorder', 'unknown', 'empty', 'mounted-structure', 'host-without-live', 'foreign-address', 'bad-host'])
def test_bad_external_and_live_host_options_are_refused_before_anything_runs(tmp_path, capsys, args, message):
    from shake_table_bringup.cli import main
    out = tmp_path / 'run'
    assert main(['run', '--duration', '1', '--out', str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
