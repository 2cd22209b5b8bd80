"""Structure models in the graph: an OpenSeesPy building as the structure node's model, and a model that fails."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import ROOT
from test_structures import EXAMPLES, FAILING

pytest.importorskip('rclpy')


def _graph(code: str) -> subprocess.CompletedProcess:
    """A graph run in a fresh interpreter (one OpenSees model per process; the composed launch spins the nodes in
    the launching process)."""
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, cwd=ROOT)


@pytest.mark.graph
def test_lockstep_graph_with_an_opensees_building_matches_offline(tmp_path):
    """shear3_opensees.py as the structure node's model: the lockstep graph gives the offline run step for step,
    and the bag holds the storeys."""
    code = f'''
import json
import numpy as np
from metrics.analysis import read_run
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph
from shake_table_experiment.simulation import simulate
case = Case(mode='nde', window=(0.0, 4.0), amplitude=1.0, structure_file='{EXAMPLES / 'shear3_opensees.py'}')
offline = simulate(case)
outcome = run_graph(case, __import__('pathlib').Path('{tmp_path}') / 'run', clock='lockstep', launch='grouped')
run = read_run(outcome.out_dir / 'bag')
acc = run.topics['/table/state'].fields['acceleration']
storeys = run.storeys
print(json.dumps({{'status': outcome.summary['status'], 'lost': outcome.summary['lost_messages'],
                  'diff': float(np.max(np.abs(acc - offline.acceleration))), 'storey_steps': storeys.steps.tolist()[:3],
                  'drift_diff': float(np.max(np.abs(storeys.drift - offline.storey_drifts[storeys.steps]))),
                  'kept': outcome.summary['structure_model'],
                  'title': __import__('metrics.analysis').analysis._title(outcome.out_dir, outcome.summary)}}))
'''
    proc = _graph(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['status'] == 'finished' and out['lost'] == 0, out
    assert out['diff'] < 1e-9, out
    # the run directory keeps the model it ran, with its hash; analyze names it, not the unused SDOF parameter
    import hashlib
    source = (EXAMPLES / 'shear3_opensees.py').read_bytes()
    assert out['kept']['copy'] == 'structure_model/shear3_opensees.py'
    assert (tmp_path / 'run' / out['kept']['copy']).read_bytes() == source
    assert out['kept']['sha256'] == hashlib.sha256(source).hexdigest()
    assert out['title'].startswith('nde shear3_opensees.py NSBC 100 %'), out['title']
    assert out['storey_steps'] == [0, 10, 20], out
    assert out['drift_diff'] < 1e-12, out


@pytest.mark.graph
def test_a_structure_model_that_fails_in_the_graph_aborts_the_run_with_its_reason(tmp_path):
    """The node reports the fault, the plant trips the interlock and ramps; the bag keeps the run to the fault."""
    path = tmp_path / 'failing.py'
    path.write_text(FAILING)
    code = f'''
import json
from metrics.analysis import read_run
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph
case = Case(mode='nde', window=(0.0, 3.0), amplitude=0.5, structure_file='{path}', model=Case().controller_model)
outcome = run_graph(case, __import__('pathlib').Path('{tmp_path}') / 'run', clock='lockstep', launch='grouped')
run = read_run(outcome.out_dir / 'bag')
print(json.dumps({{'status': outcome.summary['status'], 'reason': outcome.summary['reason'],
                  'exit': outcome.summary['exit_code'], 'answers': int(run.topics['/structure/disturbance'].steps.size),
                  'states': int(run.topics['/table/state'].steps.size)}}))
'''
    proc = _graph(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['status'] == 'aborted' and out['exit'] == 5, out
    assert 'numerical_structure failed at step 1500' in out['reason'] and str(path) in out['reason'], out
    assert out['answers'] == 1500 and out['states'] >= 1501, out


@pytest.mark.graph
def test_the_plant_carries_an_opensees_building_in_the_mounted_mode(tmp_path):
    """--mode mounted with shear3_opensees.py: the plant node carries the model and publishes its storeys; lockstep
    gives the offline run."""
    code = f'''
import json
import numpy as np
from metrics.analysis import read_run
from shake_table_experiment.case import Case
from shake_table_launch.launch import run_graph
from shake_table_experiment.simulation import simulate
case = Case(mode='mounted', window=(0.0, 4.0), amplitude=1.0, structure_file='{EXAMPLES / 'shear3_opensees.py'}')
offline = simulate(case)
outcome = run_graph(case, __import__('pathlib').Path('{tmp_path}') / 'run', clock='lockstep', launch='grouped')
run = read_run(outcome.out_dir / 'bag')
state = run.topics['/table/state'].fields
print(json.dumps({{'status': outcome.summary['status'], 'lost': outcome.summary['lost_messages'],
                  'diff': float(np.max(np.abs(state['acceleration'] - offline.acceleration))),
                  'drift_diff': float(np.max(np.abs(state['structure_drift'] - offline.drift))),
                  'peak_drift': float(np.max(np.abs(offline.drift))),
                  'storey_diff': float(np.max(np.abs(run.storeys.drift - offline.storey_drifts[run.storeys.steps]))),
                  'storey_steps': run.storeys.steps.tolist()[:3]}}))
'''
    proc = _graph(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out['status'] == 'finished' and out['lost'] == 0, out
    assert out['diff'] < 1e-9 and out['drift_diff'] < 1e-12, out
    assert out['peak_drift'] > 0.005, out
    assert out['storey_steps'] == [0, 10, 20] and out['storey_diff'] < 1e-12, out    # the plant's StoreyResponse
