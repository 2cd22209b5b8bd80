"""Integration tests of the NDE graph: the real nodes, composed in-process and one process per node."""

from __future__ import annotations

import json
import subprocess
import time

import numpy as np
import pytest
import yaml

from conftest import ROOT
from fault_nodes import assert_finished_or_watchdog
from metrics.analysis import read_run, summarize
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph
from shake_table_launch.node_parameters import graph_parameters
from shake_table_experiment.simulation import simulate

pytest.importorskip('rclpy')

SHORT = (0.0, 6.0)       # 6000 steps of the built-in motion at 50 %: the structure yields past delta12


def _assert_bag_complete(bag, steps: int, topics: tuple[str, ...]) -> None:
    run = read_run(bag)
    for topic in topics:
        data = run.topics[topic]
        assert data.duplicates == 0, topic
        assert data.steps.size == steps, topic
        assert not np.any(np.isnan(data.stamps)), f'{topic} misses steps'
    assert run.status == 'finished'


@pytest.mark.graph
@pytest.mark.parametrize('mode,controller', [('nde', 'nsbc'), ('nde', 'ibc'), ('mounted', 'nsbc')],
                         ids=['nde-nsbc', 'nde-ibc', 'mounted-nsbc'])
def test_lockstep_composed_matches_offline_simulation(tmp_path, mode, controller):
    case = Case(mode=mode, controller=controller, window=SHORT, amplitude=0.5)
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='composed')
    offline = simulate(case)
    s = outcome.summary
    assert s['status'] == 'finished'
    assert all(code == 0 for code in outcome.exit_codes.values()), outcome.exit_codes
    assert s['S_t'] == pytest.approx(offline.scores.s_t, abs=0.05)
    assert s['S_f'] == pytest.approx(offline.scores.s_f, abs=0.05)
    # the online scorer and the bag agree
    assert s['online_score']['S_t'] == pytest.approx(s['S_t'], abs=1e-6)
    assert s['online_score']['S_f'] == pytest.approx(s['S_f'], abs=1e-6)
    topics = ('/table/state', '/controller/command') + (('/structure/disturbance',) if mode == 'nde' else ())
    _assert_bag_complete(outcome.out_dir / 'bag', offline.steps, topics)
    assert s['lost_messages'] == 0 and s['late_steps'] == 0
    # the recorded time histories are the offline ones, step for step
    run = read_run(outcome.out_dir / 'bag')
    np.testing.assert_allclose(run.topics['/table/state'].fields['acceleration'], offline.acceleration,
                               rtol=0, atol=1e-9)


@pytest.mark.wallclock
def test_each_node_as_its_own_process_through_run_node(tmp_path):
    """scripts/run-node per node, wall clock, 2 s: every process exits 0 and the bag holds every step (or a stall of
    the machine ends the run through the watchdog: the plant exits 5, the table ramped, the bag kept)."""
    case = Case(mode='nde', window=(0.0, 2.0), amplitude=0.5)
    params = graph_parameters(case, 'wall', 2000, tmp_path / 'bag')
    # One process per node stalls for 10-90 ms now and then on 2 cores: this test is about the per-process path,
    # not the 10 ms watchdog (test_faults.py), so the watchdog gets 100 steps.
    params['table_plant']['watchdog_steps'] = 100
    params_file = tmp_path / 'params.yaml'
    params_file.write_text(yaml.safe_dump({n: {'ros__parameters': p} for n, p in params.items()}))
    nodes = [('metrics', 'recorder'), ('metrics', 'scorer'), ('numerical_structure', 'numerical_structure'),
             ('nsbc_controller', 'nsbc_controller'), ('table_plant', 'table_plant')]
    procs = {exe: subprocess.Popen([str(ROOT / 'scripts' / 'run-node'), pkg, exe, '--ros-args', '--params-file',
                                    str(params_file)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for pkg, exe in nodes}
    outputs = {}
    deadline = time.monotonic() + 120
    try:
        for exe, proc in procs.items():
            outputs[exe], _ = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    finally:                                  # none left to hold the domain against the next test
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    for exe, proc in procs.items():
        if exe != 'table_plant':
            assert proc.returncode == 0, f'{exe}:\n{outputs[exe]}'
    topics = ('/table/state', '/controller/command', '/structure/disturbance')
    s = summarize(read_run(tmp_path / 'bag'))
    if not assert_finished_or_watchdog(s, tmp_path / 'bag', topics, plant_exit=procs['table_plant'].returncode):
        return
    _assert_bag_complete(tmp_path / 'bag', 2000, topics)
    # Once in CI the bag had every step but no score: the scorer's and the recorder's own words say why
    assert s['online_score'] is not None, f'scorer:\n{outputs["scorer"]}\nrecorder:\n{outputs["recorder"]}'
    assert 'S_f =' in outputs['scorer']


@pytest.mark.graph
def test_missing_peer_is_a_clear_error_not_a_hang(tmp_path):
    proc = subprocess.run([str(ROOT / 'scripts' / 'run-node'), 'table_plant', 'table_plant', '--ros-args',
                           '-p', 'peer_timeout:=1.0', '-p', 'linger:=0.0'],
                          capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 4, out
    assert 'peers missing after 1 s' in out
    assert '/controller/command publisher (nsbc_controller)' in out


@pytest.mark.graph
def test_run_command_writes_bag_and_summary(tmp_path, capfd):
    from shake_table_bringup.cli import main
    out = tmp_path / 'r'
    assert main(['run', '--clock', 'lockstep', '--launch', 'composed', '--duration', '1', '--out', str(out)]) == 0
    summary = json.loads((out / 'summary.json').read_text())
    for key in ('S_t', 'S_f', 'steps', 'late_steps', 'lost_messages', 'period_p50_ms', 'period_p99_ms',
                'status'):
        assert key in summary
    assert summary['steps'] == 1000 and summary['status'] == 'finished'
    assert (out / 'bag' / 'metadata.yaml').is_file()
    captured = capfd.readouterr()
    assert "S_f =" in captured.out
    # issue 39, item 12: a run on a machine whose /dev/shm is the project's own prints no red Fast DDS line
    # (README, "A red Fast DDS line"); the nodes of the composed launch log into this process
    assert 'RTPS_TRANSPORT_SHM' not in captured.err, captured.err


@pytest.mark.unit
def test_run_refuses_to_overwrite_a_bag(tmp_path):
    from shake_table_bringup.cli import main
    (tmp_path / 'bag').mkdir()
    assert main(['run', '--out', str(tmp_path), '--duration', '1']) == 2


@pytest.mark.wallclock
def test_wall_clock_run_publishes_diagnostics_and_hop_latency(tmp_path):
    """Wall clock, composed, 2.5 s: timing on /diagnostics in the bag, hop latencies in the summary (their values
    are the machine's: bench/loop_timing.py measures them)."""
    from rosbags.rosbag2 import Reader

    from metrics.bag import project_typestore
    case = Case(mode='nde', window=(0.0, 2.5), amplitude=0.5)
    outcome = run_graph(case, tmp_path / 'run', clock='wall', launch='composed')
    s = outcome.summary
    if not assert_finished_or_watchdog(s, outcome.out_dir / 'bag'):
        return
    assert s['steps'] == 2500
    for hop in ('hop_controller_p50_ms', 'hop_structure_p50_ms'):   # measured (a stamped answer after its state)
        assert 0.0 < s[hop] < float('inf'), (hop, s[hop])
    store = project_typestore()
    diagnostics = []
    with Reader(outcome.out_dir / 'bag') as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == '/diagnostics':
                diagnostics.append(store.deserialize_cdr(raw, conn.msgtype))
    assert len(diagnostics) >= 2
    keys = {v.key for v in diagnostics[0].status[0].values}
    assert {'rate_hz', 'period_p50_ms', 'period_p99_ms', 'late_steps'} <= keys


@pytest.mark.graph
def test_grouped_launch_runs_the_loop_and_the_metrics_in_two_processes(tmp_path):
    outcome = run_graph(Case(mode='nde', window=(0.0, 2.0), amplitude=0.5), tmp_path / 'run', clock='lockstep',
                        launch='grouped')
    assert outcome.exit_codes == {'loop': 0, 'metrics': 0}
    offline = simulate(Case(mode='nde', window=(0.0, 2.0), amplitude=0.5))
    assert outcome.summary['S_t'] == pytest.approx(offline.scores.s_t, abs=0.05)
    _assert_bag_complete(outcome.out_dir / 'bag', offline.steps,
                         ('/table/state', '/controller/command', '/structure/disturbance'))


@pytest.mark.graph
def test_compose_entry_point_rejects_unknown_nodes():
    import sys
    proc = subprocess.run([sys.executable, '-m', 'shake_table_graph.compose', 'table_plant', 'nonsense'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'unknown: nonsense' in proc.stderr


@pytest.mark.graph
def test_a_physical_table_in_the_graph_gives_its_offline_numbers(tmp_path):
    """--table-model in the graph: the plant reads the model the run directory keeps (RUN/table_model.yaml) and
    the lockstep run gives the offline scores and time histories to 1e-9."""
    from dataclasses import replace

    from table_plant.physical import read_table_model
    model = read_table_model(ROOT / 'examples' / 'tables' / 'paper_electrodynamic.yaml')
    case = replace(Case(mode='nde', window=(0.0, 2.0), amplitude=0.5), table_model=model, noise=None)
    outcome = run_graph(case, tmp_path / 'run', clock='lockstep', launch='composed')
    offline = simulate(case)
    s = outcome.summary
    assert s['status'] == 'finished', s
    assert read_table_model(tmp_path / 'run' / 'table_model.yaml') == model
    assert abs(s['S_t'] - offline.scores.s_t) < 1e-9 and abs(s['S_f'] - offline.scores.s_f) < 1e-9, s
    run = read_run(outcome.out_dir / 'bag')
    np.testing.assert_allclose(run.topics['/table/state'].fields['acceleration'], offline.acceleration,
                               rtol=0, atol=1e-9)
