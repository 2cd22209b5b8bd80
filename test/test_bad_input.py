"""Bad input: malformed records and parameter sets each give one clear message, a non-zero exit and no files.

Every case goes through ``shake-table run`` (pre-flight, before any node starts), or through a node started by
``scripts/run-node`` with bad ROS parameters.
"""

from __future__ import annotations

import subprocess

import pytest

from conftest import ROOT
from shake_table_bringup.cli import main

GOOD_CSV = ''.join(f'{i * 0.01:.2f},{0.1 * (i % 7 - 3):.3f}\n' for i in range(400))

#: (id, file name, file text or None for no file, extra options, expected message)
RECORDS = [
    ('missing-file', 'nothing.csv', None, [], 'record file not found'),
    ('empty-file', 'empty.csv', '', [], 'the file is empty'),
    ('not-a-number', 'text.csv', '0.0,0.1\n0.01,abc\n', [], ':2: not a number'),
    ('nan-value', 'nan.csv', '0.0,0.1\n0.01,nan\n0.02,0.0\n', [], ':2: non-finite value'),
    ('three-columns', 'cols.csv', '0.0,0.1,5\n0.01,0.2,5\n', [], ':1: expected 2 columns'),
    ('time-goes-back', 'back.csv', '0.0,0.1\n0.01,0.2\n0.005,0.3\n', [], ':3: time 0.005 does not increase'),
    ('one-sample', 'one.csv', '0.0,0.1\n', [], 'needs at least 2 samples'),
    ('uneven-time-step', 'uneven.csv', '0.0,0.1\n0.01,0.2\n0.03,0.3\n0.04,0.1\n', [], 'time step is not uniform'),
    ('at2-bad-header', 'bad.AT2', 'a\nb\nc\nnot a header\n0.1 0.2\n', [], ':4: expected "NPTS = n, DT = dt SEC"'),
    ('at2-npts-mismatch', 'short.AT2', 'a\nb\nc\nNPTS=   5, DT=   .0100 SEC\n0.1 0.2 0.3\n', [],
     'header says NPTS = 5 but the file holds 3 values'),
    ('at2-zero-dt', 'dt.AT2', 'a\nb\nc\nNPTS=   2, DT=   0.0 SEC\n0.1 0.2\n', [], ':4: DT must be > 0 s'),
    ('window-past-the-end', 'good.csv', GOOD_CSV, ['--window', '10', '12'], 'window starts at 10.0 s but the record'),
    ('window-ends-after-the-record', 'good.csv', GOOD_CSV, ['--window', '1', '12'],
     'window 1-12 s ends after the record, which lasts 4.000 s: use T1 <= 4.000'),
    ('unknown-units', 'good.csv', GOOD_CSV, ['--units', 'furlongs'], None),
]


@pytest.mark.unit
@pytest.mark.parametrize('name,text,options,message', [r[1:] for r in RECORDS], ids=[r[0] for r in RECORDS])
def test_malformed_record_is_refused_before_anything_runs(tmp_path, capfd, name, text, options, message):
    record = tmp_path / name
    if text is not None:
        record.write_text(text)
    out = tmp_path / 'run'
    if message is None:                                  # argparse rejects it: exit 2 with the allowed choices
        with pytest.raises(SystemExit) as exc:
            main(['run', '--record', str(record), '--out', str(out), *options])
        assert exc.value.code == 2
        assert "invalid choice: 'furlongs'" in capfd.readouterr().err
    else:
        assert main(['run', '--record', str(record), '--out', str(out), *options]) == 2
        err = capfd.readouterr().err
        assert message in err, err
        assert str(record) in err, 'the message names the file'
    assert not out.exists(), 'nothing may be written for a refused run'


#: (id, options, expected message)
PARAMETERS = [
    ('amplitude-zero', ['--amplitude', '0'], 'amplitude must be in (0, 10]'),
    ('command-beyond-stroke', ['--amplitude', '3'], 'the prepared command of the reference peaks at'),
    ('duration-negative', ['--duration', '-1'], 'duration must be > 0 s'),
    ('limit-negative', ['--limit', 'velocity=-1'], 'limit_velocity must be a finite bound > 0 m/s'),
    ('limit-unknown', ['--limit', 'speed=1'], 'NAME one of displacement, velocity'),
    ('limit-diagnostic-not-a-name', ['--limit', 'diagnostic.2x=1'], 'or diagnostic.NAME for a diagnostic NAME'),
    ('limit-diagnostic-negative', ['--limit', 'diagnostic.gain=-1'], 'limit_diagnostic.gain must be a finite bound'),
    ('limit-not-a-number', ['--limit', 'velocity=fast'], 'BOUND must be a number in m/s'),
    ('limit-beyond-stroke', ['--limit', 'displacement=0.5'], 'limit_displacement 0.5 m is beyond the stroke 0.3 m'),
    ('limit-bad-action', ['--limit', 'command=0.2:hold'], 'ACTION must be one of indicate, abort'),
    ('ramp-time-zero', ['--ramp-time', '0'], 'abort_ramp_time must be >= one step'),
    ('watchdog-zero', ['--watchdog-steps', '0'], 'watchdog_steps must be >= 1'),
    ('feedback-gain-huge', ['--feedback-gain', '20'], 'feedback_gain must be in [-10, 10]'),
    ('command-rate-of-the-part-that-runs', ['--actual', '--mode', 'mounted', '--clock', 'lockstep', '--duration', '5'],
     'the prepared command of the first 5 s of the reference changes at 4.06 m/s at t = 3.355 s, beyond the '
     'command-rate limit 2.5 m/s'),
    ('unresolvable-target', ['--table-backend', 'udp', '--target', 'no.such.host.invalid:9870'],
     "--target no.such.host.invalid:9870: cannot resolve the host 'no.such.host.invalid'"),
]


@pytest.mark.unit
@pytest.mark.parametrize('options,message', [p[1:] for p in PARAMETERS], ids=[p[0] for p in PARAMETERS])
def test_bad_parameters_are_refused_before_anything_runs(tmp_path, capfd, options, message):
    out = tmp_path / 'run'
    assert main(['run', '--out', str(out), *options]) == 2
    err = capfd.readouterr().err
    assert message in err, err
    assert not out.exists(), 'nothing may be written for a refused run'


@pytest.mark.unit
def test_bad_model_file_is_named(tmp_path, capfd):
    model = tmp_path / 'model.yaml'
    model.write_text('numerator: [1.0]\ndenominator: [1.0, -1.0, 100.0]\ndelay_s: 0.004\n')
    out = tmp_path / 'run'
    assert main(['run', '--model', str(model), '--out', str(out)]) == 2
    err = capfd.readouterr().err
    assert 'model.yaml' in err and 'not stable' in err, err
    assert not out.exists()


#: (id, node, parameter assignment, expected message)
NODE_PARAMETERS = [
    ('plant-negative-mass', 'table_plant', 'm0:=-1.0', 'm0'),
    ('plant-unknown-action', 'table_plant', 'limit_velocity_action:=hold', "limit_velocity_action = 'hold' is not one "
                                                                         "of ('indicate', 'abort')"),
    ('controller-band-beyond-nyquist', 'nsbc_controller', 'feedback_high_hz:=600.0',
     'feedback band must satisfy 0 < low < high < Nyquist (500 Hz)'),
    ('plant-bad-target-address', 'table_plant', 'target:=192.168.1.5', "address '192.168.1.5': expected HOST:PORT"),
]


@pytest.mark.graph
@pytest.mark.parametrize('node,assignment,message', [p[1:] for p in NODE_PARAMETERS],
                         ids=[p[0] for p in NODE_PARAMETERS])
def test_node_started_with_bad_parameters_exits_2_naming_the_parameter(node, assignment, message):
    pytest.importorskip('rclpy')
    extra = ['-p', 'table_backend:=udp'] if assignment.startswith('target:=') else []
    proc = subprocess.run([str(ROOT / 'scripts' / 'run-node'), node, node, '--ros-args', '-p', assignment, *extra],
                          capture_output=True, text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert message in out, out
    assert 'Traceback' not in out, 'one clear message, not a traceback'


@pytest.mark.unit
def test_only_the_part_of_the_reference_that_will_run_is_checked(kobe_ns):
    """JMA Kobe NS at 500 %: the prepared command passes the stroke at 8.4 s, which a 5 s run never reaches."""
    from shake_table_experiment.case import Case
    from shake_table_experiment.errors import PreflightError
    from shake_table_experiment.preflight import preflight
    case = Case(mode='nde', record=str(kobe_ns), amplitude=5.0)
    assert preflight(case, duration=5.0).steps == 5000
    with pytest.raises(PreflightError, match=r'peaks at 1065.9 mm at t = 8.433 s'):
        preflight(case)


@pytest.mark.unit
def test_sysid_order_is_checked_before_anything_runs(tmp_path, capfd):
    out = tmp_path / 'sid'
    assert main(['sysid', '--order', '0', '--out', str(out)]) == 2
    assert '--order must be in [1, 8], got 0' in capfd.readouterr().err
    assert not out.exists()


def _campaign_file(tmp_path):
    spec = tmp_path / 'm.yaml'
    spec.write_text('window: [0, 1]\ncases:\n  - {amplitude: 0.5}\n')
    return spec


#: Every command that writes an --out, with what it needs besides.
OUT_COMMANDS = {
    'run': lambda tmp, out: ['run', '--clock', 'lockstep', '--duration', '1', '--out', out],
    'analyze': lambda tmp, out: ['analyze', str(tmp / 'no-bag'), '--out', out],
    'sysid': lambda tmp, out: ['sysid', '--duration', '5', '--out', out],
    'campaign': lambda tmp, out: ['campaign', '--matrix', str(_campaign_file(tmp)), '--out', out],
    'report': lambda tmp, out: ['report', str(tmp / 'no-run'), '--out', out],
}
#: (id, the --out, the text of the one line)
BAD_OUTS = [
    ('existing-file', lambda tmp: tmp / 'a-file', 'is a file, not a directory'),
    ('under-a-file', lambda tmp: tmp / 'a-file' / 'out', 'is a file, not a directory'),
    ('unwritable-directory', lambda tmp: '/proc/1/out', 'nothing can be written under /proc/1'),
]


@pytest.mark.unit
@pytest.mark.parametrize('command', OUT_COMMANDS)
@pytest.mark.parametrize('out,message', [b[1:] for b in BAD_OUTS], ids=[b[0] for b in BAD_OUTS])
def test_an_output_directory_that_cannot_be_used_is_one_line_and_nothing_is_written(tmp_path, capfd, command, out,
                                                                                    message):
    (tmp_path / 'a-file').write_text('not a directory')
    argv = OUT_COMMANDS[command](tmp_path, str(out(tmp_path)))
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == 2
    captured = capfd.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0] and 'Traceback' not in captured.err, captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == before, 'something was written'
    assert (tmp_path / 'a-file').read_text() == 'not a directory'
