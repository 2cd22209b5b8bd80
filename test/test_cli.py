"""End-to-end tests of the README's commands (scripts/shake-table, scripts/run-node)."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from shake_table_bringup.cli import main


@pytest.mark.unit
def test_simulate_json_prints_one_object(capsys):
    assert main(['simulate', '--window', '0', '10', '--amplitude', '0.5', '--json']) == 0
    out = capsys.readouterr().out
    data = json.loads(out)                                  # exactly one JSON document
    for key in ('S_t', 'S_f', 'peak_drift', 'peak_table_displacement', 'peak_command', 'settings'):
        assert key in data
    assert data['settings']['record'] == 'built-in synthetic'
    assert 0.0 < data['S_t'] <= 100.0


@pytest.mark.unit
def test_simulate_json_of_a_run_aborted_at_its_first_step_is_strict_json(capsys, tmp_path):
    """It printed "S_t": NaN, which no strict JSON parser takes."""
    fails = tmp_path / 'fails.py'
    fails.write_text('def make_controller(context):\n    class F:\n        def update(self, step, state):\n'
                     '            return float("nan")\n    return F()\n')
    assert main(['simulate', '--window', '0', '1', '--controller', str(fails), '--json']) == 5
    out = capsys.readouterr().out
    assert 'NaN' not in out
    data = json.loads(out, parse_constant=lambda name: pytest.fail(f'{name} in the JSON'))
    assert data['status'] == 'aborted' and data['S_t'] is None and data['S_f'] is None


@pytest.mark.unit
def test_simulate_human_summary(capsys):
    assert main(['simulate', '--window', '0', '5', '--controller', 'ibc', '--structure', 'linear',
                 '--no-noise']) == 0
    out = capsys.readouterr().out
    assert 'S_f =' in out and 'S_t =' in out and 'IBC' in out


@pytest.mark.unit
def test_simulate_bad_record_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / 'bad.csv'
    bad.write_text('0 1\n0.01 nan\n')
    assert main(['simulate', '--record', str(bad)]) == 2
    err = capsys.readouterr().err
    assert 'bad.csv:2: non-finite' in err


@pytest.mark.graph
def test_script_simulate_with_kobe(kobe_ns):
    """The README command itself, through scripts/shake-table (bootstrap is a no-op by now)."""
    proc = subprocess.run([str(ROOT / 'scripts' / 'shake-table'), 'simulate', '--record', str(kobe_ns),
                           '--amplitude', '0.5', '--window', '0', '20', '--json'],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data['S_t'] > 95.0


@pytest.mark.graph
def test_script_simulate_with_a_controller_file(kobe_ns):
    """The README's own-controller command, through scripts/shake-table, on 20 s of Kobe at 50 %."""
    proc = subprocess.run([str(ROOT / 'scripts' / 'shake-table'), 'simulate', '--mode', 'nde', '--controller',
                           'examples/controllers/tvc.py', '--controller-param', 'kp=1.0', '--record', str(kobe_ns),
                           '--amplitude', '0.5', '--window', '0', '20', '--json'], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data['status'] == 'finished' and data['S_t'] > 90.0, data
    assert data['settings']['controller'] == 'examples/controllers/tvc.py'
    assert data['settings']['controller_params'] == [['kp', 1.0]]


@pytest.mark.graph
def test_help_explains_commands():
    proc = subprocess.run([sys.executable, '-m', 'shake_table_bringup.cli', 'simulate', '--help'],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    assert '--record' in proc.stdout and '--amplitude' in proc.stdout


@pytest.mark.unit
@pytest.mark.parametrize('controller', ['ibc', 'nsbc'])
def test_nde_mode_matches_mounted_on_the_equivalent_table(controller):
    """Eq. 5 with u_d = f_d / k0b is Eq. 3 for the equivalent table: the offline NDE (structure fed back
    through the delayed loop, velocity from Eq. 6 fusion) lands close to the mounted simulation."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.simulation import simulate
    scores = {mode: simulate(Case(controller=controller, mode=mode, window=(0.0, 20.0))).scores
              for mode in ('mounted', 'nde')}
    assert abs(scores['nde'].s_t - scores['mounted'].s_t) < 1.0
    assert scores['nde'].s_t != scores['mounted'].s_t          # the two paths are really different code


@pytest.mark.unit
def test_simulate_has_the_interlocks_of_run(capsys):
    """The same experiment loop: a limit aborts an offline run with run's reason and exit status 3."""
    assert main(['simulate', '--window', '0', '5', '--limit', 'velocity=0.2', '--json']) == 3
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data['status'] == 'aborted' and data['exit_code'] == 3
    assert data['reason'].startswith('velocity limit: |') and '> 0.2 m/s at step' in data['reason']
    assert data['ramp_steps'] == 1000                     # the ramp to neutral, as on the graph
    assert 'the run aborted: velocity limit' in captured.err


@pytest.mark.unit
def test_simulate_refuses_a_prepared_command_beyond_its_limit_like_run(capsys):
    assert main(['simulate', '--amplitude', '5', '--json']) == 2
    assert 'the prepared command of the reference peaks at' in capsys.readouterr().err


def _subparsers():
    import argparse

    from shake_table_bringup.cli import build_parser
    parser = build_parser()
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


@pytest.mark.unit
def test_every_option_is_explained_and_the_help_prints_cleanly():
    for name, sub in _subparsers().items():
        if name == 'target':
            continue
        for action in sub._actions:
            assert action.help, f'{name} {action.option_strings or action.dest} has no help'
        text = sub.format_help()
        assert '%%' not in text and '%' in text or name not in ('simulate', 'run'), name
    run_help = _subparsers()['run'].format_help()
    assert 'exit status: 0 finished; 2 a parameter' in run_help and '8 finished, but the bag misses' in run_help
    for mode in ('mounted:', 'nde:', 'bare:'):
        assert mode in _subparsers()['simulate'].format_help() and mode in run_help


@pytest.mark.unit
def test_the_readme_table_of_options_matches_the_parser():
    import argparse
    import re
    rows = {}
    for line in (ROOT / 'README.md').read_text().splitlines():
        m = re.match(r'\| `(\w+)` \|([^|]*)\|([^|]*)\|$', line)
        if m:
            rows[m.group(1)] = set(re.findall(r'`(--[\w-]+)`', m.group(3)))
    for name, sub in _subparsers().items():
        if name == 'target':
            continue
        options = {a.option_strings[-1] for a in sub._actions
                   if a.option_strings and not isinstance(a, argparse._HelpAction)}
        assert rows.get(name) == options, f'README row of {name}: {rows.get(name)} != {options}'


@pytest.mark.unit
def test_the_first_line_says_which_mode_ran_and_the_json_says_what_ran(capsys):
    assert main(['simulate', '--window', '0', '3', '--amplitude', '0.5', '--controller', 'ibc', '--no-noise']) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith('case      mounted (the structure on the table, simulated as one plant')
    assert main(['simulate', '--window', '0', '3', '--amplitude', '0.5', '--controller', 'ibc', '--json']) == 0
    settings = json.loads(capsys.readouterr().out)['settings']
    assert settings['settings']['kind'] == 'ibc' and settings['structure_params']['nonlinear'] is True


@pytest.mark.unit
def test_a_score_that_is_not_defined_says_why():
    from shake_table_experiment.formatting import format_scores
    assert format_scores({'S_f': 99.5, 'S_t': 98.25, 'steps': 10}) == 'S_f = 99.50 %   S_t = 98.25 %'
    assert format_scores({'S_f': None, 'S_t': 97.0, 'steps': 100}) == (
        'S_f not defined (steps are missing, and a spectrum needs every one)   S_t = 97.00 %')
    assert format_scores({'S_f': None, 'S_t': None, 'steps': 0}).startswith('S_f not defined (no step ran)')


@pytest.mark.unit
def test_units_that_contradict_the_at2_header_are_refused(tmp_path, capsys):
    at2 = tmp_path / 'tiny.AT2'
    values = ' '.join(f'{0.01 * ((i % 20) - 10):.4f}' for i in range(500))
    at2.write_text('PEER\nsomewhere\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=  500, DT=  .0100 SEC\n'
                   + values + '\n')
    assert main(['simulate', '--record', str(at2), '--json']) == 0
    assert 'warning' not in capsys.readouterr().err
    assert main(['simulate', '--record', str(at2), '--units', 'gal', '--json']) == 2
    captured = capsys.readouterr()
    assert '--units gal contradicts the header, which declares g (line 3' in captured.err and not captured.out
    assert main(['simulate', '--record', str(at2), '--units', 'g', '--json']) == 0      # as declared: read


@pytest.mark.unit
def test_signals_csv_names_the_unit_of_every_column(tmp_path):
    from test_analysis import write_bag

    from metrics.analysis import analyze_bag
    write_bag(tmp_path / 'bag', 1000, 1000, finished=True)
    analyze_bag(tmp_path / 'bag', tmp_path / 'out')
    header = (tmp_path / 'out' / 'signals.csv').read_text().splitlines()[0].split(',')
    assert header[:4] == ['step', 'time_s', 'reference_m_s2', 'acceleration_m_s2']
    assert 'restoring_force_N' in header and 'displacement_m' in header


@pytest.mark.unit
def test_a_truncated_bag_is_recovered_and_analyze_says_how(tmp_path, capsys):
    """A finalised bag cut short (a copy, a full disk): its metadata.yaml is there, its MCAP file is not whole."""
    from test_analysis import write_bag
    write_bag(tmp_path / 'bag', 3000, 3000, finished=True)
    mcap = next((tmp_path / 'bag').glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:-300])                # the summary and the footer are gone, the chunk is whole
    assert main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'a')]) == 2
    err = capsys.readouterr().err
    assert 'the bag is cut short' in err and f'shake-table recover {tmp_path / "bag"}' in err
    assert not (tmp_path / 'a').exists()
    assert main(['recover', str(tmp_path / 'bag')]) == 0
    assert 'the original is kept as' in capsys.readouterr().out and (tmp_path / 'bag.truncated').is_dir()
    assert main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'a')]) == 0
    assert main(['recover', str(tmp_path / 'bag')]) == 2
    assert 'finalised and whole' in capsys.readouterr().err


@pytest.mark.unit
def test_the_report_compares_with_the_paper_only_for_its_40_s_case():
    from shake_table_studies.report import _paper_value
    settings = {'record': 'x/RSN1106_KOBE_KJM000.AT2', 'window': [0.0, 40.0], 'mode': 'nde', 'amplitude': 0.5,
                'structure': 'nonlinear', 'controller': 'nsbc'}
    assert _paper_value({'settings': settings, 'steps': 40000}) == ((97.83, 94.53), 'Table 2')
    assert _paper_value({'settings': settings, 'steps': 5000}) == (None, None)        # a 5 s run
    assert _paper_value({'settings': dict(settings, window=[0.0, 20.0]), 'steps': 20000}) == (None, None)


@pytest.mark.graph
def test_a_plain_run_twice_gets_two_directories_and_latest_points_at_the_newest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(['run', '--clock', 'lockstep', '--launch', 'composed', '--duration', '0.3']) == 0
    runs = sorted(p for p in (tmp_path / 'runs').iterdir() if p.name != 'latest')
    assert len(runs) == 2 and all((r / 'summary.json').is_file() for r in runs)
    latest = tmp_path / 'runs' / 'latest'
    assert latest.is_symlink() and latest.resolve() == runs[-1].resolve()
    assert main(['run', '--clock', 'lockstep', '--duration', '0.3', '--out', str(runs[0])]) == 2   # holds a run


def _figure_of(monkeypatch, draw):
    """The matplotlib figure ``draw()`` saves, kept from being closed."""
    import matplotlib.pyplot as plt
    figures = []
    monkeypatch.setattr(plt, 'close', figures.append)
    draw()
    return figures[-1]


@pytest.mark.unit
def test_the_coherence_axis_of_frf_png_is_readable_when_the_coherence_is_one(tmp_path, monkeypatch):
    import numpy as np

    from nsbc_controller.identification import FittedModel, FrequencyResponse
    from shake_table_studies.sysid import _plot
    f = np.linspace(0.1, 50.0, 500)
    model = FittedModel(np.array([1567.0]), np.array([1.0, 98.96, 1567.0]), 0.0035, 0.001)
    frf = FrequencyResponse(f, model.response(f), np.full(f.size, 1.0 - 1e-12))
    fig = _figure_of(monkeypatch, lambda: _plot(frf, model, (0.1, 50.0), tmp_path / 'frf.png', 'bare table'))
    coherence = fig.axes[2]
    fig.canvas.draw()
    assert coherence.get_ylim() == (0.0, 1.05)
    assert coherence.yaxis.get_offset_text().get_text() == '', 'an offset axis ("1e-12+1") is unreadable'


@pytest.mark.unit
def test_table_png_has_a_title_and_its_legend_stays_off_the_bars(tmp_path, monkeypatch):
    from shake_table_studies.campaign import write_tables
    rows = [{'amplitude': a, 'label': 'nonlinear', 'controller': 'nsbc', 'mode': 'mounted', 'runner': 'simulate',
             'S_f': 99.8, 'S_t': 99.5, 'status': 'finished'} for a in (0.5, 0.8, 1.0)]
    fig = _figure_of(monkeypatch, lambda: write_tables(rows, tmp_path, None))
    fig.canvas.draw()
    assert 'S_f and S_t of 3 cases' in fig._suptitle.get_text()
    assert not any(ax.get_legend() for ax in fig.axes), 'one legend for the figure, not one over each plot'
    legend = fig.legends[0].get_window_extent()
    assert all(legend.y1 <= ax.get_window_extent().y0 for ax in fig.axes), 'the legend lies below the plots'


@pytest.mark.graph
def test_the_parser_imports_no_numpy_scipy_or_rclpy():
    """``shake-table --help`` answers at once because the parser needs none of them (bench/startup.py times it)."""
    import subprocess
    import sys
    code = ('import sys; from shake_table_bringup.cli import build_parser; build_parser(); '
            'import shake_table_bringup.commands, table_plant.target; '    # what `target --help` loads
            'print(sorted(m for m in ("numpy", "scipy", "rclpy", "matplotlib", "rosbags") if m in sys.modules))')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == '[]', proc.stdout + proc.stderr


@pytest.mark.unit
def test_target_options_reach_the_target_and_other_commands_refuse_unknown_ones(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['target', '--help'])
    assert exc.value.code == 0 and '--listen HOST:PORT' in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(['simulate', '--listen', 'x'])
    assert exc.value.code == 2 and 'unrecognized arguments: --listen x' in capsys.readouterr().err


@pytest.mark.graph
def test_simulate_of_a_record_imports_no_scipy(tmp_path):
    """A record's ``simulate`` designs its filters and holds with ``discrete_time`` (scipy's import alone would
    cost it most of its time, bench/offline_speed.py) and runs the compiled step loop."""
    t = np.arange(1500) * 0.01
    record = tmp_path / 'sine.csv'
    record.write_text(''.join(f'{ti:.2f},{0.5 * np.sin(2 * np.pi * 1.5 * ti) * min(ti, 1.0):.6f}\n' for ti in t))
    code = ('import sys, json; from shake_table_bringup.cli import main; import io, contextlib; out = io.StringIO()\n'
            f'with contextlib.redirect_stdout(out): code = main(["simulate", "--record", {str(record)!r}, "--json"])\n'
            'summary = json.loads(out.getvalue().splitlines()[-1])\n'
            'print(code, summary["status"], sorted(m.split(".")[0] for m in sys.modules if m.split(".")[0] in '
            '("scipy", "rclpy", "matplotlib")), "shake_table_experiment._offline_loop" in sys.modules)')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['0', 'finished', '[]', 'True'], proc.stdout + proc.stderr


@pytest.mark.unit
def test_a_live_port_in_use_is_named_before_anything_runs(tmp_path, capsys):
    import socket
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(['run', '--live', str(port), '--out', str(tmp_path / 'r')]) == 2
    err = capsys.readouterr().err
    assert f'--live {port}: the port is in use on 127.0.0.1' in err and 'choose another --live PORT' in err
    assert not (tmp_path / 'r').exists()


@pytest.mark.unit
def test_the_progress_line_writes_each_value_once_to_a_log():
    import io
    from shake_table_experiment.formatting import ProgressLine
    log = io.StringIO()
    line = ProgressLine(log)
    for text in ('step 1', 'step 1', 'step 2', 'step 2', 'step 2', 'step 3'):
        line(text)
    assert log.getvalue().splitlines() == ['step 1', 'step 2', 'step 3']


@pytest.mark.unit
def test_simulate_duration_runs_the_first_seconds(capsys):
    assert main(['simulate', '--duration', '3', '--json']) == 0
    s = json.loads(capsys.readouterr().out)
    assert s['steps'] == 3000 and s['duration_s'] == 3.0


@pytest.mark.parametrize('answer,message', [
    ('echo "3.10 /opt/fake/python3.10"', 'is Python 3.10; supported: 3.13 3.12 3.11'),
    ('exit 1', 'does not run as a Python interpreter'),
], ids=['unsupported-version', 'not-python'])
@pytest.mark.graph
def test_bootstrap_refuses_an_interpreter_it_does_not_support(tmp_path, answer, message):
    """SHAKE_TABLE_PYTHON naming Python 3.10, or no Python at all: one line naming the supported versions, and the
    workspace is left as it is (the check comes before the venv)."""
    fake = tmp_path / 'python'
    fake.write_text(f'#!/bin/sh\n{answer}\n')
    fake.chmod(0o755)
    import os
    proc = subprocess.run([str(ROOT / 'scripts' / 'bootstrap')], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ, SHAKE_TABLE_PYTHON=str(fake)))
    assert proc.returncode == 1, proc.stderr
    assert message in proc.stderr and f'SHAKE_TABLE_PYTHON={fake}' in proc.stderr, proc.stderr


ONE_TEST = 'test/test_loop.py::test_lockstep_answer_timeout_names_the_missing_peer'


@pytest.mark.graph
@pytest.mark.parametrize('args,expected', [
    ((ONE_TEST,), '1 passed in'),
    (('test/test_loop.py', '-k', 'lockstep_answer_timeout_names'), '1 passed, '),
    (('-k', 'lockstep_answer_timeout_names', '--basetemp', 'BASETEMP'), '1 passed, '),
], ids=['node-id', 'file-and-k', 'k-only-with-an-option-value-that-is-a-path'])
def test_the_test_command_runs_what_it_is_given(tmp_path, args, expected):
    """scripts/test: a path or a node id runs that and nothing else (issue 41: a node id ran the whole suite beside
    it); without one, the default ``test`` - an option's value that happens to be a path is not taken for one."""
    (tmp_path / 'base').mkdir()                 # an existing directory, as the value of --basetemp
    args = [str(tmp_path / 'base') if a == 'BASETEMP' else a for a in args]
    proc = subprocess.run([str(ROOT / 'scripts' / 'test'), '-q', '-p', 'no:cacheprovider', *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT,
                          env={**os.environ, 'SHAKE_TABLE_TEST_JOBS': '1'})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = proc.stdout.strip().splitlines()[-1]
    assert expected in summary, summary


@pytest.mark.unit
def test_an_unknown_option_of_a_subcommand_prints_that_subcommands_usage(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(['benchmark', '--controller-parm', 'kp=2', '--out', 'x'])
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert err.startswith('usage: shake-table benchmark ') and 'unrecognized arguments: --controller-parm' in err


@pytest.mark.unit
def test_the_help_names_only_options_the_command_has(capsys):
    from shake_table_bringup.cli import build_parser
    parser = build_parser()
    subcommands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for name, sub in subcommands.items():
        text = sub.format_help()
        assert '%%' not in text, name
        options = {o for action in sub._actions for o in action.option_strings}
        # the options of the case that some commands lack (other programs' options may be named: run-node's
        # --params-file, a Dask worker's --resources, simulate's --case)
        for option in {'--no-noise', '--noise-seed', '--controller-param', '--controller-params', '--watchdog-steps'}:
            if re.search(rf'(?<![\w-]){option}(?![\w-])', text):
                assert option in options, f'shake-table {name} --help names {option}, which it does not take'


@pytest.mark.unit
def test_a_builtins_refusal_of_controller_params_names_options_simulate_takes(capsys):
    assert main(['simulate', '--controller', 'nsbc', '--controller-param', 'kp=2', '--window', '0', '1']) == 2
    err = capsys.readouterr().err
    named = re.findall(r'(--[a-z][a-z-]+)', err.split('takes its settings as options', 1)[1])
    assert named, err
    from shake_table_bringup.cli import build_parser
    simulate = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices['simulate']
    options = {o for action in simulate._actions for o in action.option_strings}
    assert all(option in options for option in named), (named, err)
