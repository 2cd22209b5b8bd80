"""Every wait of ``shake-table run`` is bounded and every failure named (shake_table_launch.supervisor): node
processes that die, hang in their shutdown or stay up; signals before the run; a second experiment on the domain;
a recorder slower than lockstep. Faults are injected into the real node processes (test/fault_injection)."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from fault_nodes import Run, assert_finished_or_watchdog, ended_by_a_stall, wait_for_status
from metrics.analysis import read_run

pytest.importorskip('rclpy')

WAITING, RUNNING = 0, 1


def _bag_complete(bag, steps: int) -> None:
    run = read_run(bag)
    for topic in ('/table/state', '/controller/command', '/structure/disturbance'):
        assert np.count_nonzero(~np.isnan(run.topics[topic].stamps[:steps])) == steps, topic


@pytest.mark.graph
def test_a_loop_process_that_dies_before_stepping_ends_the_run_within_seconds(tmp_path):
    run = Run(tmp_path / 'r', '--clock', 'lockstep', '--duration', '2', fault='die-at-start:table_plant')
    code = run.wait(90)
    assert code == 5, run.output
    assert 'loop exited with status 1 before the run started' in run.output
    # Stopped by the launcher once the loop had died, not left to wait for a status that never came (what a
    # machine's speed cannot change; how long it took is the machine's).
    metrics = (tmp_path / 'r' / 'logs' / 'metrics.log').read_text()
    assert '[recorder]: shutting down (SIGINT)' in metrics and '[scorer]: shutting down (SIGINT)' in metrics, metrics
    assert 'injected fault: TablePlantNode cannot start' in run.output       # its last log lines, printed
    s = run.summary
    assert s['status'] == 'aborted' and s['reason'].startswith('loop exited with status 1 before the run started')
    assert s['exit_code'] == 5 and not (tmp_path / 'r' / 'bag').exists(), 'no bag that looks like a run'


@pytest.mark.graph
def test_a_node_that_hangs_in_its_shutdown_cannot_hang_the_run(tmp_path):
    run = Run(tmp_path / 'r', '--clock', 'lockstep', '--launch', 'processes', '--duration', '2',
              fault='hang-in-shutdown:recorder')
    code = run.wait(120)
    assert code == 0, run.output
    assert 'status    finished' in run.output
    s = run.summary
    assert s['status'] == 'finished' and s['exit_codes']['recorder'] == 1
    assert any('recorder exited with status 1 after the run had finished' in w for w in s['warnings'])
    log = (tmp_path / 'r' / 'logs' / 'recorder.log').read_text()
    assert 'bag finalised' in log and 'hangs in its shutdown' in log
    assert 'Timeout (0:00:05)!' in log and 'destroy_node' in log     # where it hung, from faulthandler
    _bag_complete(tmp_path / 'r' / 'bag', 2000)


@pytest.mark.graph
def test_a_node_still_up_after_the_end_is_stopped_and_named(tmp_path):
    run = Run(tmp_path / 'r', '--clock', 'lockstep', '--launch', 'processes', '--duration', '2',
              fault='never-done:scorer')
    code = run.wait(120)
    assert code == 0, run.output
    s = run.summary
    assert s['status'] == 'finished'
    assert s['stopped_by_launcher'] == {'scorer': 'still up 10 s after the run finished'}
    assert 'warning: stopped by the launcher: scorer (still up 10 s after the run finished)' in run.output
    _bag_complete(tmp_path / 'r' / 'bag', 2000)


@pytest.mark.graph
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_before_the_run_started_ends_it_at_once(tmp_path, sig):
    """The controller's process takes 30 s to start, so the plant is WAITING when the signal comes: the run
    ends at once - before that process has started, which the launcher then stops."""
    run = Run(tmp_path / 'r', '--launch', 'processes', '--duration', '5', fault='slow-import:nsbc_controller')
    wait_for_status(lambda m: m.state == WAITING, 60.0, lambda: run.output, 'WAITING status')
    run.proc.send_signal(sig)
    code = run.wait(60)
    name = signal.Signals(sig).name
    assert code == 6, run.output
    controller = (tmp_path / 'r' / 'logs' / 'nsbc_controller.log').read_text()
    assert 'nsbc_controller ready' not in controller and 'KeyboardInterrupt' in controller, controller
    s = run.summary
    assert s['status'] == 'aborted' and s['reason'].startswith(f'{name} received before the run started'), s
    assert not (tmp_path / 'r' / 'bag').exists()
    assert f'the run aborted: {name} received before the run started' in run.output


@pytest.mark.graph
def test_a_signal_while_the_nodes_start_ends_the_run_at_once(tmp_path):
    run = Run(tmp_path / 'r', '--duration', '5')
    while not (tmp_path / 'r' / 'logs').is_dir() and time.monotonic() - run.t0 < 30:
        time.sleep(0.05)                                 # the node processes exist, still importing
    run.proc.send_signal(signal.SIGINT)
    code = run.wait(60)
    assert code == 6, run.output
    s = run.summary
    assert s['status'] == 'aborted' and 'SIGINT received before the run started' in s['reason'], s
    assert not (tmp_path / 'r' / 'bag').exists()


@pytest.mark.graph
def test_lockstep_is_paced_by_a_slow_recorder_and_loses_nothing(tmp_path):
    """The recorder takes 1 ms per state (a third of the lockstep rate here): without back-pressure its
    1000-deep queues overflow within seconds; with it, the run waits for the recorder and keeps every message."""
    run = Run(tmp_path / 'r', '--clock', 'lockstep', '--duration', '6', fault='slow-recorder:recorder')
    code = run.wait(180)
    assert code == 0, run.output
    s = run.summary
    assert s['status'] == 'finished' and s['lost_messages'] == 0 and s['steps'] == 6000
    assert s['mean_rate_hz'] < 1000.0, 'the run was paced by the recorder'
    _bag_complete(tmp_path / 'r' / 'bag', 6000)


@pytest.mark.wallclock
def test_a_second_experiment_is_refused_while_one_runs_and_the_first_is_untouched(tmp_path):
    first = Run(tmp_path / 'a', '--duration', '10')
    running = wait_for_status(lambda m: m.state == RUNNING, 60.0, lambda: first.output, 'RUNNING status')
    second = Run(tmp_path / 'b', '--clock', 'lockstep', '--duration', '3')
    second_code = second.wait(90)
    first_code = first.wait(90)
    # The first's launcher holds the domain's lock from its start to its end: a second that asked while the first
    # ran was refused by it, before anything was written.
    if second_code != 4:
        # Not refused: either the second asked only once the first had ended - it took the first's 10 s to start
        # (seen in a fresh-clone CI run beside other work) - or a stall of the machine had ended the first early.
        ended = [t for t, line in first.lines if line.strip().startswith('step') and 'of 10000' in line][-1]
        if second.when('of 3000') > ended:
            assert second_code == 0 and first.summary['status'] in ('finished', 'aborted'), second.output
            print('the second run started after the first had ended: the refusal was not exercised')
            return
        assert ended_by_a_stall(first.summary, tmp_path / 'a' / 'bag', plant_exit=first_code), (first.output,
                                                                                                second.output)
        return
    assert f'is held by experiment {running.run_id} (shake-table run, pid {first.proc.pid}' in second.output
    assert not (tmp_path / 'b').exists()
    assert not any(line.strip().startswith('step') and 'of 3000' in line for _, line in first.lines)
    a = first.summary
    assert a['run_id'] == running.run_id
    # first_code is the run's exit status, not the plant's (a run a stall left incomplete exits 8, its plant 0)
    assert first_code == a['exit_code'], (first_code, a)
    if assert_finished_or_watchdog(a, tmp_path / 'a' / 'bag'):
        _bag_complete(tmp_path / 'a' / 'bag', 10000)


@pytest.mark.graph
def test_two_runs_started_in_the_same_second_keep_their_own_directories(tmp_path):
    """Two `run`s without --out at once (each on a ROS domain of its own): each has its directory, its summary
    and its bag; neither overwrites the other (the second died, 'bag exists already', after overwriting the
    first's summary.json, params.yaml and logs)."""
    import json
    import os
    import subprocess
    from conftest import ROOT
    procs = []
    for domain in (71, 72):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        procs.append(subprocess.Popen([str(ROOT / 'scripts' / 'shake-table'), 'run', '--clock', 'lockstep',
                                       '--duration', '1'], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True))
    outputs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    runs = sorted(d for d in (tmp_path / 'runs').iterdir() if not d.is_symlink())
    assert len(runs) == 2, [d.name for d in runs]
    ids = {json.loads((d / 'summary.json').read_text())['run_id'] for d in runs}
    assert ids == {d.name for d in runs}, 'each directory is named by its own run id'
    for d in runs:
        assert json.loads((d / 'summary.json').read_text())['status'] == 'finished'
        assert (d / 'bag' / 'metadata.yaml').is_file()
    assert (tmp_path / 'runs' / 'latest').resolve() in {d.resolve() for d in runs}
