"""End-to-end tests of the README's commands (scripts/shake-table, scripts/run-node)."""

from __future__ import annotations

import json
import subprocess
import sys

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


@pytest.mark.unit
def test_script_simulate_with_kobe(kobe_ns):
    """The README command itself, through scripts/shake-table (bootstrap is a no-op by now)."""
    proc = subprocess.run([str(ROOT / 'scripts' / 'shake-table'), 'simulate', '--record', str(kobe_ns),
                           '--amplitude', '0.5', '--window', '0', '20', '--json'],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data['S_t'] > 95.0


@pytest.mark.unit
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
    from shake_table_bringup.case import Case
    from shake_table_bringup.simulation import simulate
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
    assert 'the prepared command peaks at' in capsys.readouterr().err
