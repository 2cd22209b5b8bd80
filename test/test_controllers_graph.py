"""A controller of the contract in the 1 kHz graph: the controller node makes it from its file, a lockstep run
gives the offline simulation, and one that fails mid-run is the interlock's, with its reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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
    assert 'nsbc_controller failed at step 1500' in s['reason'] and str(path) in s['reason'], s['reason']
    run = read_run(outcome.out_dir / 'bag')
    assert run.topics['/controller/command'].steps.size == 1500          # every answer up to the fault
    assert run.topics['/table/state'].steps.size >= 1501
