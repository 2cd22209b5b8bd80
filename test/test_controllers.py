"""Your own table controller (nsbc_controller.contract, .registry): the contract, the three ways in, the built-ins
re-expressed through it (the same bits), and controllers that misbehave."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from nsbc_controller import registry
from nsbc_controller.contract import ContractController, ControllerModel, make_context, parse_answer
from nsbc_controller.errors import ControllerLoadError, ControllerRuntimeError
from nsbc_controller.feedforward import integrated_reference
from shake_table_experiment.case import Case
from shake_table_experiment.errors import CaseError
from shake_table_experiment.simulation import simulate


EXAMPLES = Path(__file__).resolve().parents[1] / 'examples' / 'controllers'
SHORT = (0.0, 12.0)
SERIES = ('acceleration', 'displacement', 'command', 'feedforward', 'feedback', 'disturbance', 'nonlinear_signal',
          'drift', 'restoring_force')


@pytest.mark.parametrize('mode', ['mounted', 'nde'])
@pytest.mark.parametrize('builtin', ['nsbc', 'ibc'])
@pytest.mark.unit
def test_the_plugin_form_of_a_builtin_gives_its_numbers_to_the_last_bit(builtin: str, mode: str) -> None:
    case = Case(window=SHORT, mode=mode, controller=builtin)
    plugin = simulate(Case(window=SHORT, mode=mode, controller=str(EXAMPLES / f'{builtin}_plugin.py')))
    native = simulate(case)                      # the compiled loop
    assert plugin.status == native.status == 'finished'
    for name in SERIES:
        np.testing.assert_array_equal(getattr(plugin, name), getattr(native, name), err_msg=name)
    assert (plugin.scores.s_t, plugin.scores.s_f) == (native.scores.s_t, native.scores.s_f)


@pytest.mark.unit
def test_plugin_parameters_reach_the_context(tmp_path: Path) -> None:
    with_gain = simulate(Case(window=SHORT, mode='nde', controller=str(EXAMPLES / 'nsbc_plugin.py'),
                              controller_params={'error_gain': 0.3}))
    from dataclasses import replace
    native = Case(window=SHORT, mode='nde')
    native = simulate(replace(native, settings=replace(native.settings, error_gain=0.3)))
    np.testing.assert_array_equal(with_gain.command, native.command)


def _write(tmp_path: Path, name: str, body: str) -> str:
    path = tmp_path / name
    path.write_text(body)
    return str(path)


HOLD = '''
def make_controller(context):
    class Hold:
        def update(self, step, state):
            return {value}
    return Hold()
'''


@pytest.mark.unit
def test_a_controller_answering_a_float_drives_the_table_and_the_context_is_the_runs(tmp_path: Path) -> None:
    seen = {}
    path = _write(tmp_path, 'feedforward_only.py', '''
import numpy as np
SEEN = {}
def make_controller(context):
    SEEN.update(dt=context.dt, steps=context.steps, mode=context.mode, params=dict(context.params),
                delay=context.model.delay_s, den=context.model.denominator,
                writable=context.reference_acceleration.flags.writeable)
    d = context.reference_displacement
    class Follow:
        def update(self, step, state):
            assert state.step == step
            return float(d[step + 1]) if step + 1 < d.size else 0.0
    return Follow()
''')
    result = simulate(Case(window=(0.0, 4.0), mode='nde', controller=path, controller_params={'gain': 2}))
    assert result.status == 'finished'
    module = next(m for name, m in __import__('sys').modules.items() if name.startswith('shake_table_controller_'
                                                                                       'feedforward_only'))
    seen = module.SEEN
    assert seen['dt'] == 0.001 and seen['steps'] == 4000 and seen['mode'] == 'nde'
    assert seen['params'] == {'gain': 2} and seen['delay'] == 0.004 and seen['den'][0] == 1.0
    assert seen['writable'] is False
    # the reference displacement as command: the table follows (S_t well above what no command gives)
    assert result.scores.s_t > 50.0
    np.testing.assert_array_equal(result.feedforward, result.command)   # a float answer counts as feed-forward


@pytest.mark.unit
def test_integrated_reference_is_the_velocity_and_displacement_of_a_sine() -> None:
    dt, f = 0.001, 1.5
    t = np.arange(20_000) * dt
    w = 2 * np.pi * f
    window = np.sin(np.pi * t / t[-1]) ** 2                  # starts and ends at rest
    acc = -w ** 2 * np.sin(w * t) * window
    vel, disp = integrated_reference(acc, dt)
    # against a trapezoidal double integration of the same acceleration (the high-pass at 0.05 Hz leaves 1.5 Hz)
    v_ref = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * dt)])
    d_ref = np.concatenate([[0.0], np.cumsum(0.5 * (v_ref[1:] + v_ref[:-1]) * dt)])
    mid = slice(5000, 15000)
    np.testing.assert_allclose(vel[mid], v_ref[mid] - v_ref[mid].mean() + vel[mid].mean(), atol=0.02 * w)
    np.testing.assert_allclose(disp[mid], d_ref[mid] - np.polyval(np.polyfit(t[mid], d_ref[mid], 1), t[mid])
                               + np.polyval(np.polyfit(t[mid], disp[mid], 1), t[mid]), atol=0.02)
    assert abs(vel[0]) < 1e-12 and abs(disp[0]) < 1e-12          # at rest at step 0


@pytest.mark.parametrize('answer, expected', [
    (0.25, (0.25, 0.25, 0.0, {})),
    ({'command': 0.3, 'feedback': 0.1}, (0.3, 0.3 - 0.1, 0.1, {})),
    ({'command': 0.3, 'feedforward': 0.25, 'feedback': 0.05, 'gain': 2.0}, (0.3, 0.25, 0.05, {'gain': 2.0})),
    (np.float64(0.1), (0.1, 0.1, 0.0, {})),
], ids=['float', 'command-and-feedback', 'parts-and-a-diagnostic', 'numpy-float'])
@pytest.mark.unit
def test_an_answer_is_read_into_its_parts(answer, expected) -> None:
    command, feedforward, feedback, diagnostics = parse_answer(answer, 'x')
    assert (command, feedforward, feedback) == pytest.approx(expected[:3])
    assert diagnostics == expected[3]


@pytest.mark.parametrize('answer, message', [
    (float('nan'), 'the answer is nan, not a finite number'),
    ({'feedback': 0.1}, 'the answer has no "command"'),
    ('0.1', 'the answer is str'),
    ({'command': 0.1, 'gain': float('inf')}, '"gain" is inf'),
    (None, 'the answer is NoneType'),
], ids=['nan', 'no-command', 'a-string', 'an-infinite-diagnostic', 'none'])
@pytest.mark.unit
def test_a_malformed_answer_names_the_controller_and_the_step(answer, message) -> None:
    with pytest.raises(ControllerRuntimeError, match=message):
        parse_answer(answer, 'mine.py at step 7')


@pytest.mark.parametrize('body, message', [
    ('raise RuntimeError("no licence")', 'raised on import: RuntimeError: no licence'),
    ('x = 1', 'defines no make_controller'),
    ('def make_controller(context):\n    raise ValueError("bad gain")', 'make_controller raised ValueError: bad gain'),
    ('def make_controller(context):\n    return None', 'make_controller returned None'),
    ('def make_controller(context):\n    return 3', 'returned int, which has no update'),
], ids=['raises-on-import', 'no-make-controller', 'make-controller-raises', 'returns-none', 'no-update'])
@pytest.mark.unit
def test_a_controller_that_cannot_be_made_is_a_clear_error_naming_the_file(tmp_path: Path, body: str,
                                                                           message: str) -> None:
    path = _write(tmp_path, 'broken.py', body + '\n')
    with pytest.raises(ControllerLoadError, match=message) as err:
        simulate(Case(window=(0.0, 1.0), mode='nde', controller=path))
    assert path in str(err.value)


@pytest.mark.parametrize('value, reason', [
    ('float("nan") if step == 1500 else 0.0', 'at step 1500: the answer is nan'),
    ('(1 / 0) if step == 1500 else 0.0', 'raised at step 1500: ZeroDivisionError'),
], ids=['nan-mid-run', 'raises-mid-run'])
@pytest.mark.unit
def test_a_controller_that_fails_mid_run_trips_the_interlock_with_its_reason(tmp_path: Path, value: str,
                                                                             reason: str) -> None:
    path = _write(tmp_path, 'fails.py', HOLD.format(value=value))
    result = simulate(Case(window=(0.0, 3.0), mode='nde', controller=path))
    assert result.status == 'aborted' and result.exit_code == 5
    assert 'controller fails.py failed at step 1500' in result.reason and reason in result.reason, result.reason
    assert 'nsbc_controller' not in result.reason          # it is not the built-in's node
    assert path in result.reason
    assert result.steps == 1501 and result.ramp_displacement.size > 0      # the ramp to neutral follows


@pytest.mark.unit
def test_every_command_of_a_plugin_passes_the_interlocks(tmp_path: Path) -> None:
    path = _write(tmp_path, 'wild.py', HOLD.format(value='0.5 if step > 100 else 0.0'))
    result = simulate(Case(window=(0.0, 2.0), mode='nde', controller=path))
    assert result.status == 'aborted' and 'command' in result.reason, result.reason


@pytest.mark.parametrize('controller, message', [
    ('missing.py', 'controller file missing.py not found'),
    ('pid', "controller 'pid' is not known: the names are ibc, nsbc"),
], ids=['missing-file', 'unknown-name'])
@pytest.mark.unit
def test_an_unknown_controller_is_refused_before_anything_runs(controller: str, message: str) -> None:
    with pytest.raises(CaseError, match=message):
        Case(controller=controller).validate()


@pytest.mark.unit
def test_a_builtin_refuses_plugin_parameters() -> None:
    with pytest.raises(CaseError, match='--controller-param is for a controller of the contract'):
        Case(controller='nsbc', controller_params={'gain': 1.0}).validate()


@pytest.mark.unit
def test_an_installed_package_registers_a_controller_by_entry_point(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """What pip does for a package with [project.entry-points."shake_table.controllers"]: a dist-info beside
    the module, found by importlib.metadata on sys.path."""
    (tmp_path / 'lab_ctrl.py').write_text(HOLD.format(value='0.0'))
    info = tmp_path / 'lab_ctrl-1.0.dist-info'
    info.mkdir()
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: lab-ctrl\nVersion: 1.0\n')
    (info / 'entry_points.txt').write_text('[shake_table.controllers]\nlab_hold = lab_ctrl:make_controller\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert registry.installed()['lab_hold'] == 'lab_ctrl:make_controller'
    assert 'lab_hold' in registry.names()
    result = simulate(Case(window=(0.0, 1.0), mode='nde', controller='lab_hold'))
    assert result.status == 'finished' and not np.any(result.command)


@pytest.mark.parametrize('pairs, files, expected', [
    (['gain=0.5', 'on=true', 'name=tvc', 'n=3'], [], {'gain': 0.5, 'on': True, 'name': 'tvc', 'n': 3}),
    (['gain=2'], ['gain: 1.0\nwindow: 200\n'], {'gain': 2, 'window': 200}),
], ids=['scalars', 'a-file-then-a-pair'])
@pytest.mark.unit
def test_controller_parameters_are_yaml_scalars(tmp_path: Path, pairs, files, expected) -> None:
    paths = []
    for i, text in enumerate(files):
        paths.append(str(tmp_path / f'p{i}.yaml'))
        Path(paths[-1]).write_text(text)
    assert registry.parse_params(pairs, paths) == expected


@pytest.mark.parametrize('pair, message', [('gain', 'expected NAME=VALUE'), ('g=[1, 2]', 'must be a scalar')],
                         ids=['no-value', 'a-list'])
@pytest.mark.unit
def test_a_malformed_controller_parameter_is_refused(pair: str, message: str) -> None:
    with pytest.raises(ControllerLoadError, match=message):
        registry.parse_params([pair])


@pytest.mark.unit
def test_the_diagnostics_are_named_by_the_first_answer() -> None:
    """A controller's own signals keep the order of its first answer; a name missing later is NaN, a new one is
    not kept; ``next_feedforward`` is the stand-in, not a diagnostic."""
    answers = iter([{'command': 0.1, 'gain': 2.0, 'error': -0.5, 'next_feedforward': 0.2},
                    {'command': 0.1, 'error': 0.25, 'extra': 9.0},
                    0.3])

    class Changing:
        def update(self, step, state):
            return next(answers)
    context = make_context(np.ones(10), 0.001, ControllerModel((1.0,), (1.0, 2.0, 3.0), 0.004), 'nde')
    adapter = ContractController(Changing(), context, 'changing')
    first, second, third = (adapter.update(k, 0.0) for k in range(3))
    assert adapter.diagnostic_names == ('gain', 'error')
    assert first.diagnostics == (2.0, -0.5) and first.next_feedforward == 0.2
    assert second.diagnostics[1] == 0.25 and np.isnan(second.diagnostics[0])
    assert len(third.diagnostics) == 2 and np.all(np.isnan(third.diagnostics))


@pytest.mark.unit
def test_the_contract_adapter_reports_the_optional_methods() -> None:
    calls = []

    class Full:
        def initial_command(self):
            return 0.001

        def update(self, step, state):
            return {'command': 0.002, 'nonlinear_signal': 0.5}

        def reset(self):
            calls.append('reset')

        def close(self):
            calls.append('close')
    context = make_context(np.ones(10), 0.001, ControllerModel((1.0,), (1.0, 2.0, 3.0), 0.004), 'nde')
    adapter = ContractController(Full(), context, 'full')
    assert adapter.initial_commands() == [0.001]
    parts = adapter.update(3, 0.1, 0.0, 0.0, 0.0)
    assert (parts.command, parts.nonlinear_signal, parts.diagnostics) == (0.002, 0.5, (0.5,))
    assert adapter.diagnostic_names == ('nonlinear_signal',)
    adapter.reset()
    adapter.close()
    assert calls == ['reset', 'close'] and adapter.diagnostic_names == ('nonlinear_signal',)
    assert math.isclose(parts.feedforward, 0.002)


@pytest.mark.graph
def test_a_campaign_takes_controller_files_relative_to_it_and_runs_them_again_when_they_change(tmp_path: Path) -> None:
    from shake_table_studies.campaign import file_matrix, run_campaign
    (tmp_path / 'ctl').mkdir()
    plugin = tmp_path / 'ctl' / 'mine.py'
    plugin.write_text((EXAMPLES / 'nsbc_plugin.py').read_text())
    spec = tmp_path / 'campaign.yaml'
    spec.write_text('window: [0, 3]\nmode: nde\ncases:\n  - {controller: nsbc}\n'
                    '  - {controller: ctl/mine.py, controller_params: {error_gain: 0.0}}\n')
    items = file_matrix(spec)
    assert [i.case_id for i in items] == ['100pct-nonlinear-nsbc-nde-simulate', '100pct-nonlinear-mine-nde-simulate']
    assert items[1].case.controller == str(plugin.resolve())
    first = run_campaign(items, tmp_path / 'c', jobs=1)
    assert first[0]['S_t'] == first[1]['S_t'] and first[0]['S_f'] == first[1]['S_f']
    plugin.write_text(plugin.read_text().replace("KIND = 'nsbc'", "KIND = 'ibc'"))   # the file changed
    second = run_campaign(file_matrix(spec), tmp_path / 'c', jobs=1)
    assert second[0]['S_t'] == first[0]['S_t'] and second[1]['S_t'] < first[1]['S_t']   # run again, as IBC


@pytest.mark.unit
def test_an_external_controller_runs_in_the_graph_only() -> None:
    with pytest.raises(CaseError, match='--controller external is a node of your own answering in the graph'):
        simulate(Case(window=(0.0, 1.0), mode='nde', controller='external'))


def _example(name: str):
    from nsbc_controller.registry import factory
    factory(str(EXAMPLES / name))           # loaded as the run loads it
    return next(m for key, m in __import__('sys').modules.items()
                if key.startswith(f'shake_table_controller_{Path(name).stem}_'))


@pytest.mark.unit
def test_the_models_inverse_series_is_the_bare_tables_exact_inverse() -> None:
    """For Eq. 1, 1 / G0d = 1 + (c0 / k0) s + (m0 / k0) s^2 exactly; with the delay, e^{s tau} adds tau, tau^2 / 2;
    the fourth term of the bare table's inverse is 0."""
    m0, c0, k0, tau = 120.0, 4000.0, 3.0e5, 0.004
    model = ControllerModel((k0,), (m0, c0, k0), tau)
    np.testing.assert_allclose(model.inverse_series(4), (1.0, c0 / k0, m0 / k0, 0.0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(model.inverse_series(3, delayed=True),
                               (1.0, c0 / k0 + tau, m0 / k0 + tau * c0 / k0 + tau ** 2 / 2), rtol=1e-12)
    with pytest.raises(ControllerLoadError, match='zero at s = 0'):
        ControllerModel((1.0, 0.0), (1.0, 2.0, 3.0), 0.0).inverse_series()


@pytest.mark.parametrize('name', ['tvc.py', 'ats.py'])
@pytest.mark.unit
def test_the_example_controllers_from_the_literature_beat_ibc_on_kobe_in_the_nde(name: str, kobe_ns) -> None:
    """On JMA Kobe NS (80 %, the case they were tuned on: docs/controllers.md) they beat IBC and stay below NSBC;
    on the built-in synthetic motion, richer above 10 Hz, their second-order inverse does not (docs)."""
    case = dict(mode='nde', record=str(kobe_ns), window=(0.0, 40.0), amplitude=0.8)
    ibc, nsbc = simulate(Case(**case, controller='ibc')), simulate(Case(**case, controller='nsbc'))
    result = simulate(Case(**case, controller=str(EXAMPLES / name)))
    assert result.status == 'finished'
    assert ibc.scores.s_t + 10.0 < result.scores.s_t < nsbc.scores.s_t, (ibc.scores, result.scores, nsbc.scores)


@pytest.mark.unit
def test_the_ats_adapts_within_its_bounds_and_without_a_step_in_the_command() -> None:
    ats = _example('ats.py')
    case = Case(mode='nde', window=(0.0, 12.0), amplitude=0.8)
    ref = case.reference().acceleration
    context = case.controller_context(ref)
    controller = ats.make_controller(context)
    result = simulate(Case(mode='nde', window=(0.0, 12.0), amplitude=0.8, controller=str(EXAMPLES / 'ats.py')))
    # offline again, by hand, to look at the coefficients: the states of the run above
    for k in range(result.steps - 1):
        from nsbc_controller.contract import TableStateView
        controller.update(k, TableStateView(k, result.displacement[k], result.acceleration[k], result.command[k],
                                            result.disturbance[k]))
    assert controller.fits > 10
    for value, (lo, hi) in zip(controller.a, controller.bounds):
        assert lo <= value <= hi
    assert controller.a != list(controller.initial)
    assert float(np.max(np.abs(np.diff(result.command)))) / 0.001 < 2.5      # below the command-rate limit


@pytest.mark.unit
def test_the_benchmark_runs_every_controller_on_the_same_cases(kobe_ns) -> None:
    from shake_table_studies.benchmark import benchmark_matrix, controllers_of, group_of
    controllers = controllers_of([str(EXAMPLES / 'tvc.py'), 'nsbc'])
    assert controllers == ['ibc', 'nsbc', str(EXAMPLES / 'tvc.py')]
    items = benchmark_matrix(controllers, samples=3, seed=5, record=str(kobe_ns))
    ids = [i.case_id for i in items]
    assert len(set(ids)) == len(ids)
    per = {g: [i for i in items if group_of(i.case_id) == g] for g in ('table2', 'robustness', 'delay', 'shear3')}
    assert {g: len(v) for g, v in per.items()} == {'table2': 18, 'robustness': 9, 'delay': 15, 'shear3': 3}
    assert all(i.case.mode == 'nde' for i in items)
    # the same robustness draws for every controller
    draws = {}
    for i in per['robustness']:
        draws.setdefault(i.case_id.split('-')[1], set()).add(i.params)
    assert all(len(v) == 1 for v in draws.values())


@pytest.mark.parametrize('runner', ['lockstep', 'wall'])
@pytest.mark.unit
def test_the_benchmark_runs_its_cases_in_the_graph_when_asked(kobe_ns, runner) -> None:
    from shake_table_studies.benchmark import benchmark_matrix
    offline = benchmark_matrix(['ibc', 'nsbc'], samples=2, record=str(kobe_ns))
    graph = benchmark_matrix(['ibc', 'nsbc'], samples=2, record=str(kobe_ns), runner=runner)
    assert [i.case_id for i in graph] == [i.case_id for i in offline]
    assert {i.runner for i in offline} == {'simulate'} and {i.runner for i in graph} == {runner}
    assert [i.case for i in graph] == [i.case for i in offline]
    with pytest.raises(CaseError, match='runner must be one of'):
        benchmark_matrix(['ibc'], record=str(kobe_ns), runner='fast')


@pytest.mark.parametrize('controllers, message', [
    (['external'], 'runs in the graph only'),
    (['pid'], "controller 'pid' is not known"),
], ids=['external', 'unknown'])
@pytest.mark.unit
def test_the_benchmark_refuses_what_it_cannot_run(controllers, message) -> None:
    from shake_table_studies.benchmark import controllers_of
    with pytest.raises(CaseError, match=message):
        controllers_of(controllers)


@pytest.mark.unit
def test_the_scorecard_counts_trips_and_failures_and_summarises_the_finished() -> None:
    from shake_table_studies.benchmark import scorecard
    rows = [{'id': 'table2-50pct-linear-x', 'controller': 'x.py', 'status': 'finished', 'S_t': 90.0, 'S_f': 95.0,
             'J3_peak_error_pct': 10.0},
            {'id': 'table2-80pct-linear-x', 'controller': 'x.py', 'status': 'finished', 'S_t': 80.0, 'S_f': 85.0,
             'J3_peak_error_pct': 30.0},
            {'id': 'table2-100pct-linear-x', 'controller': 'x.py', 'status': 'aborted', 'S_t': 10.0, 'S_f': 20.0},
            {'id': 'shear3-80pct-x', 'controller': 'x.py', 'status': 'failed', 'S_t': None, 'S_f': None},
            # a controller that raised: failed, not tripped (it was counted under "tripped")
            {'id': 'delay-tau020ms-bar020ms-x', 'controller': 'x.py', 'status': 'aborted', 'S_t': 1.0, 'S_f': 1.0,
             'reason': 'controller x.py failed at step 12: x.py raised at step 12: ZeroDivisionError: division by zero'}]
    card = scorecard(rows)['x.py']
    assert (card['table2']['cases'], card['table2']['finished'], card['table2']['tripped']) == (3, 2, 1)
    assert (card['delay']['tripped'], card['delay']['failed']) == (0, 1)
    assert card['table2']['S_t mean'] == 85.0 and card['table2']['S_t min'] == 80.0
    assert card['table2']['J3_peak_error_pct max'] == 30.0
    assert card['shear3']['failed'] == 1 and card['shear3']['S_t mean'] is None


@pytest.mark.graph
def test_the_benchmark_command_writes_its_scorecard(tmp_path: Path, kobe_ns, capsys) -> None:
    from shake_table_bringup.cli import main
    out = tmp_path / 'bench'
    code = main(['benchmark', '--controller', str(EXAMPLES / 'tvc.py'), '--groups', 'delay', '--record',
                 str(kobe_ns), '--jobs', '2', '--out', str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert '| tvc | 5 | 5 | 0 | 0 |' in text and '| NSBC | 5 | 5 | 0 | 0 |' in text, text
    card = json.loads((out / 'scorecard.json').read_text())
    assert set(card['scorecard']) == {'ibc', 'nsbc', str(EXAMPLES / 'tvc.py')}
    assert (out / 'scorecard.png').stat().st_size > 10_000
    row = card['cases'][0]
    assert {'J1_delay_ms', 'J2_rms_error_pct', 'J3_peak_error_pct', 'peak_command_mm'} <= set(row)
    assert main(['report', str(out), '--out', str(tmp_path / 'report')]) == 0       # the scorecard in the report
    md = (tmp_path / 'report' / 'report.md').read_text()
    assert '## benchmark bench' in md and '### delay' in md and '| tvc | 5 | 5 | 0 | 0 |' in md, md
    page = (tmp_path / 'report' / 'report.html').read_text()
    assert '<h3>delay</h3>' in page and '<td>tvc</td>' in page and 'scorecard' in page


@pytest.mark.unit
def test_a_controller_too_slow_for_1_khz_is_told_so_offline(tmp_path: Path) -> None:
    """5 ms a step finished silently: the summary now gives its time per step and warns; the speed line says
    its figure (it read "0x real time")."""
    from shake_table_experiment.formatting import format_summary
    slow = _write(tmp_path, 'slow.py', '''
import time
def make_controller(context):
    class Slow:
        def update(self, step, state):
            time.sleep(0.002)
            return 0.0
    return Slow()
''')
    s = simulate(Case(window=(0.0, 0.2), mode='nde', amplitude=0.5, controller=slow)).summary()
    assert s['controller_update_us_per_step'] > 2000.0
    [warning] = s['warnings']
    assert warning.startswith('controller slow.py takes ') and 'longer than the 1000 us period' in warning
    text = format_summary(s)
    assert 'x real time (slower than real time)' in text and ' 0x real time' not in text
    assert 'controller ' in text and 'us a step in its update' in text
    quick = simulate(Case(window=(0.0, 0.2), mode='nde', amplitude=0.5,
                          controller=_write(tmp_path, 'quick.py', HOLD.format(value='0.0')))).summary()
    assert quick['controller_update_us_per_step'] > 0.0      # measured for every controller of the contract
    assert 'controller_update_us_per_step' not in simulate(Case(window=(0.0, 0.2), mode='nde')).summary()


@pytest.mark.unit
def test_a_limit_on_a_diagnostic_the_controller_does_not_report_is_a_warning_naming_those_it_does(
        growing_gain_case) -> None:
    """--limit diagnostic.gian (a typo of gain) guarded nothing without a word."""
    from dataclasses import replace
    typo = replace(growing_gain_case, safety=replace(growing_gain_case.safety).with_limit('diagnostic.gian', 1.5))
    s = simulate(replace(typo, window=(0.0, 0.5))).summary()
    assert s['status'] == 'finished'
    [warning] = [w for w in s['warnings'] if 'guards nothing' in w]
    assert '--limit diagnostic.gian guards nothing' in warning and 'its diagnostics: gain' in warning
    guarded = simulate(replace(growing_gain_case, window=(0.0, 0.5))).summary()
    assert not any('guards nothing' in w for w in guarded.get('warnings', []))


@pytest.mark.unit
def test_a_controller_is_shown_by_its_name_never_its_path_upper_cased(tmp_path: Path) -> None:
    """A plug-in showed as ../MINE/MY_CONTROLLER.PY in summaries and titles, an external one as EXTERNAL."""
    from shake_table_experiment.formatting import format_summary
    from shake_table_studies.report import _controller
    mine = _write(tmp_path, 'my_controller.py', HOLD.format(value='0.0'))
    text = format_summary(simulate(Case(window=(0.0, 0.2), mode='nde', controller=mine)).summary())
    assert ', my_controller, amplitude' in text and 'MY_CONTROLLER' not in text
    assert ', NSBC, amplitude' in format_summary(simulate(Case(window=(0.0, 0.2), mode='nde')).summary())
    assert _controller({'settings': {'controller': 'external'},
                        'external_nodes': ['structure /numerical_structure', 'controller /external_pd']}) \
        == 'controller /external_pd'
    assert _controller({'settings': {'controller': mine}}) == 'my_controller'


@pytest.mark.unit
def test_the_benchmark_gives_controller_params_to_the_controllers_of_the_contract_only(tmp_path: Path,
                                                                                       kobe_ns) -> None:
    """``benchmark --controller-param``: each examined controller of the contract gets them (a case of its own:
    another key, so a benchmark directory reruns it), IBC and NSBC run as they are; given with the built-ins
    alone they are refused, naming the built-ins' own options."""
    from shake_table_bringup.commands import _with_controller_params
    from shake_table_studies.benchmark import benchmark_matrix, controllers_of
    from shake_table_studies.campaign import case_key
    tvc = str(EXAMPLES / 'tvc.py')
    params = tmp_path / 'p.yaml'
    params.write_text('kp: 2.5\nka: 0.1\n')
    controllers = controllers_of([tvc])
    items = benchmark_matrix(controllers, 2, 1, str(kobe_ns), ('delay',))
    given = _with_controller_params(items, controllers, ['kp=2'], [str(params)])
    for before, after in zip(items, given):
        if after.case.controller == tvc:
            assert dict(after.case.controller_params) == {'kp': 2, 'ka': 0.1}      # the file, then NAME=VALUE
            assert case_key(after) != case_key(before)
        else:
            assert after == before and not after.case.controller_params
    assert sum(item.case.controller == tvc for item in given) == 5
    with pytest.raises(CaseError, match=r'--controller-param is for the controllers of the contract.*'
                                        r'--feedback-gain G and --model MODEL.yaml'):
        _with_controller_params(items, controllers_of([]), ['kp=2'], [])
