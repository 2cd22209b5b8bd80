"""The compiled offline loop (``shake_table_experiment.compiled``) gives the Python loop's numbers to the last bit."""

from __future__ import annotations

from dataclasses import replace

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
