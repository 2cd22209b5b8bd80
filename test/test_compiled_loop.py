"""The compiled offline loop (``shake_table_experiment.compiled``) gives the Python loop's numbers to the last bit."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from numerical_structure.sdof import StructureParameters
from shake_table_experiment import compiled
from shake_table_experiment.case import Case
from shake_table_experiment.simulation import simulate
from table_plant.models import TableParameters
from table_plant.noise import SensorNoise
from table_plant.safety import SafetySettings

pytestmark = pytest.mark.unit

SERIES = ('reference', 'acceleration', 'displacement', 'command', 'feedforward', 'feedback', 'disturbance', 'drift',
          'restoring_force', 'nonlinear_signal', 'ramp_displacement', 'storey_drifts', 'storey_shears')
SHORT = (0.0, 12.0)         # of the built-in motion: its strong part, with yielding

CASES = {
    'mounted-nonlinear-nsbc': Case(window=SHORT),
    'mounted-linear-ibc': Case(window=SHORT, structure='linear', controller='ibc'),
    'mounted-nonlinear-ibc-no-noise': Case(window=SHORT, controller='ibc', noise=None),
    'nde-nonlinear-nsbc': Case(window=SHORT, mode='nde'),
    'nde-linear-nsbc-amplitude-0.5': Case(window=SHORT, mode='nde', structure='linear', amplitude=0.5),
    'nde-nonlinear-ibc-inner-loop-friction': Case(window=SHORT, mode='nde', controller='ibc', table=TableParameters(
        fidelity='inner-loop', friction=20.0)),
    'mounted-nonlinear-nsbc-error-feedback': Case(window=SHORT, settings=replace(Case().settings, error_gain=0.3)),
    'mounted-no-delay-other-structure': Case(window=SHORT, table=TableParameters(delay=0.0), structure_params=(
        StructureParameters(m1=150.0, c1=80.0, k1=30000.0, nonlinear=True))),
    'nde-seed-7': Case(window=SHORT, mode='nde', noise=SensorNoise(1e-5, 0.027, seed=7)),
}


def _assert_same(python, fast) -> None:
    for name in SERIES:
        a, b = getattr(python, name), getattr(fast, name)
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert (python.scores, python.status, python.reason, python.exit_code, python.yielded_steps) == (
        fast.scores, fast.status, fast.reason, fast.exit_code, fast.yielded_steps)


def test_the_compiled_loop_is_built() -> None:
    assert compiled.available(), 'shake_table_experiment._offline_loop is not built: run scripts/bootstrap'


@pytest.fixture
def kernel_runs(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """Whether each compiled run of the test went through to the end (True) or stopped before an interlock."""
    runs: list[bool] = []
    run = compiled.run_kernel

    def spy(*args, **kwargs):
        result = run(*args, **kwargs)
        runs.append(result is not None)
        return result
    monkeypatch.setattr(compiled, 'run_kernel', spy)
    return runs


@pytest.mark.parametrize('name', CASES)
def test_compiled_loop_equals_python_loop(name: str, kernel_runs: list[bool]) -> None:
    case = CASES[name]
    python = simulate(case, compiled=False)
    assert kernel_runs == []
    fast = simulate(case)
    assert kernel_runs == [True]
    assert python.status == 'finished'
    _assert_same(python, fast)


def test_the_paper_case_yields_and_is_covered() -> None:
    case = CASES['mounted-nonlinear-nsbc']
    result = simulate(case)
    assert result.yielded_steps > 0
    from shake_table_experiment.simulation import _parts
    ref = case.reference().acceleration
    assert compiled.kernel_spec(case, ref, *_parts(case, ref)) is not None


@pytest.mark.parametrize('case', [
    pytest.param(Case(window=SHORT, safety=SafetySettings().with_limit('velocity', 0.2)), id='velocity-limit-trips'),
    pytest.param(Case(window=SHORT, mode='nde', safety=SafetySettings().with_limit('command', 0.05, 'indicate')),
                 id='command-limit-indicates'),
    pytest.param(Case(window=SHORT, amplitude=3.0, stroke=0.1, safety=SafetySettings().with_limit(
        'displacement', 1.0).with_limit('command', 1.0).with_limit('velocity', 10.0)), id='stroke'),
])
def test_a_run_leaving_the_fast_path_is_the_python_run(case: Case, kernel_runs: list[bool]) -> None:
    """An interlock trips or indicates: the compiled loop stops and the Python loop runs the case."""
    python, fast = simulate(case, compiled=False), simulate(case)
    assert kernel_runs == [False]
    assert python.status == 'aborted' or 'indicated' in python.reason, (python.status, python.reason)
    _assert_same(python, fast)


def test_cases_it_does_not_cover_run_in_python() -> None:
    from shake_table_experiment.simulation import _parts
    case = Case(window=SHORT, safety=replace(SafetySettings(), growth_factor=1.5))
    ref = case.reference().acceleration
    assert compiled.kernel_spec(case, ref, *_parts(case, ref)) is None
    _assert_same(simulate(case, compiled=False), simulate(case))


# -- a controller of the contract (a user's file) in the compiled loop ------------------------------------------
EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'


@pytest.mark.parametrize('mode', ['nde', 'mounted'])
@pytest.mark.parametrize('name', ['nsbc_plugin', 'tvc', 'ats'])
def test_a_controller_file_in_the_compiled_loop_equals_the_python_loop(name: str, mode: str,
                                                                       kernel_runs: list[bool]) -> None:
    """Issue 40, point 1: the compiled loop calls the controller's own update each step, and its numbers are the
    Python loop's to the last bit."""
    case = Case(window=SHORT, mode=mode, controller=str(EXAMPLES / f'{name}.py'))
    python = simulate(case, compiled=False)
    fast = simulate(case)
    assert kernel_runs == [True]
    assert python.status == 'finished'
    _assert_same(python, fast)
    assert fast.extra['controller_update_s_per_step'] > 0.0


def _controller_file(tmp_path: Path, answer: str, name: str = 'mine.py') -> str:
    """A controller of the contract whose update answers ``answer`` (an expression of ``step``, ``state`` and
    ``np``), around the reference's feed-forward (the IBC-like ``ff`` of the model's series)."""
    path = tmp_path / name
    path.write_text(f'''
import numpy as np


class Mine:
    def __init__(self, context):
        q0, q1, q2 = context.model.inverse_series(3)
        d, v, a = context.reference_displacement, context.reference_velocity, context.reference_acceleration
        self.ff = (q0 * d + q1 * v + q2 * a).tolist() + [0.0]

    def update(self, step, state):
        ff = self.ff[min(step + 1, len(self.ff) - 1)]
        fb = 0.1 * (state.command - state.displacement)
        return {answer}


def make_controller(context):
    return Mine(context)
''')
    return str(path)


@pytest.mark.parametrize('answer', [
    pytest.param('ff + fb', id='a-float'),
    pytest.param('np.float64(ff + fb)', id='a-numpy-float'),
    pytest.param('0 if step < 5 else ff', id='an-int-at-first'),
    pytest.param("{'command': ff + fb, 'feedforward': ff, 'feedback': fb, 'nonlinear_signal': 0.5 * fb, "
                 "'my_error': state.displacement}", id='a-dict-with-diagnostics'),
    pytest.param("{'command': ff + fb, 'feedback': fb}", id='a-dict-without-feedforward'),
])
def test_every_answer_the_contract_takes_runs_in_the_compiled_loop(tmp_path: Path, answer: str,
                                                                   kernel_runs: list[bool]) -> None:
    case = Case(window=SHORT, mode='nde', controller=_controller_file(tmp_path, answer))
    python, fast = simulate(case, compiled=False), simulate(case)
    assert kernel_runs == [True]
    assert python.status == 'finished', python.reason
    _assert_same(python, fast)


@pytest.mark.parametrize('answer,reason', [
    pytest.param('ff if step < 3000 else 1 / 0', 'ZeroDivisionError', id='raises'),
    pytest.param("ff if step < 3000 else float('nan')", 'not a finite number', id='not-finite'),
    pytest.param('ff if step < 3000 else True', 'bool', id='a-bool'),
    pytest.param("ff if step < 3000 else {'feedback': 0.0}", 'no "command"', id='no-command'),
    pytest.param("ff if step < 3000 else [ff]", 'not a number', id='a-list'),
    pytest.param("ff if step < 3000 else {'command': ff, 'my_error': 'big'}", 'not a number', id='a-string-value'),
])
def test_an_answer_the_contract_refuses_leaves_the_compiled_loop_for_the_python_run(
        tmp_path: Path, answer: str, reason: str, kernel_runs: list[bool]) -> None:
    """The compiled loop stops at the answer and the case runs again in Python with a controller made anew, which
    trips as the graph's plant does, naming the controller and the step."""
    case = Case(window=SHORT, mode='nde', controller=_controller_file(tmp_path, answer))
    python, fast = simulate(case, compiled=False), simulate(case)
    assert kernel_runs == [False]
    assert python.status == 'aborted' and reason in python.reason and 'at step 3000' in python.reason, python.reason
    _assert_same(python, fast)


def test_a_limit_on_a_controllers_diagnostic_runs_in_python(tmp_path: Path) -> None:
    from shake_table_experiment.simulation import _parts
    answer = "{'command': ff, 'my_error': state.displacement}"
    case = Case(window=SHORT, mode='nde', controller=_controller_file(tmp_path, answer),
                safety=SafetySettings().with_limit('diagnostic.my_error', 1.0))
    ref = case.reference().acceleration
    assert compiled.kernel_spec(case, ref, *_parts(case, ref)) is None


def test_the_states_a_controller_keeps_are_the_python_loops(tmp_path: Path) -> None:
    """The compiled loop fills each TableStateView in place (its slots, no __init__ call): a controller that keeps
    every state it was given sees the same states, each its own object, as from the Python loop."""
    path = tmp_path / 'keeper.py'
    path.write_text('''
import json
from nsbc_controller.contract import TableStateView


class Keeper:
    def __init__(self, context):
        self.out = context.params['out']
        self.seen = []

    def update(self, step, state):
        assert type(state) is TableStateView and state.step == step
        self.seen.append(state)
        return 0.001 * state.step / 1000.0 - 0.1 * state.displacement

    def close(self):
        with open(self.out, 'w') as f:
            json.dump([[s.step, s.displacement, s.acceleration, s.command, s.disturbance] for s in self.seen], f)


def make_controller(context):
    return Keeper(context)
''')
    import json
    kept = {}
    for name, fast in (('python', False), ('compiled', True)):
        out = tmp_path / f'{name}.json'
        case = Case(window=(0.0, 3.0), mode='nde', controller=str(path), controller_params={'out': str(out)})
        assert simulate(case, compiled=fast).status == 'finished'
        kept[name] = json.loads(out.read_text())
    assert len(kept['python']) == 2999 and kept['compiled'] == kept['python']


@pytest.mark.parametrize('fast', [False, True], ids=['python-loop', 'compiled-loop'])
def test_ctrl_c_in_a_controllers_update_is_the_callers(tmp_path: Path, fast: bool) -> None:
    """A KeyboardInterrupt raised in the controller's code (Ctrl-C while it runs) is not its failure: it ends the
    simulation as from anywhere else, in both loops (the compiled one does not take it for an answer to rerun)."""
    case = Case(window=SHORT, mode='nde',
                controller=_controller_file(tmp_path, 'ff if step < 3000 else (_ for _ in ()).throw(KeyboardInterrupt)'))
    with pytest.raises(KeyboardInterrupt):
        simulate(case, compiled=fast)
