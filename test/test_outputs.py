"""Output directories: a run's own (unique, held while it is written), never shared with another run or a
campaign (shake_table_bringup.outputs)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from shake_table_bringup.cli import main
from shake_table_bringup.errors import CaseError
from shake_table_bringup.outputs import MARKER, OutputLock, directory_kind, next_run_dir

pytestmark = pytest.mark.unit


def test_two_runs_started_in_the_same_second_get_directories_of_their_own(tmp_path):
    """The run id's random suffix names the directory, and mkdir claims it: the same id twice still gets two."""
    first = next_run_dir('20261218-101500-aaaaaa', tmp_path)
    second = next_run_dir('20261218-101500-bbbbbb', tmp_path)
    again = next_run_dir('20261218-101500-aaaaaa', tmp_path)
    assert len({first, second, again}) == 3 and all(p.is_dir() for p in (first, second, again))
    assert first.name == '20261218-101500-aaaaaa' and again.name == '20261218-101500-aaaaaa-2'


def test_a_directory_held_by_one_command_is_refused_to_another(tmp_path):
    out = tmp_path / 'r'
    # the holder in another process, as a second `run` would meet it
    holder = subprocess.Popen([sys.executable, '-c', (
        'import sys, time\n'
        'from shake_table_bringup.outputs import OutputLock\n'
        f'with OutputLock({str(out)!r}, "run", "20261218-101500-abcdef"):\n'
        '    print("held", flush=True)\n'
        '    sys.stdin.readline()\n')], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with pytest.raises(CaseError, match=r'--out .*r: the directory is being written by another run '
                                            r'\(20261218-101500-abcdef, pid \d+'):
            with OutputLock(out, 'campaign', 'table1'):
                pass
    finally:
        holder.communicate('\n', timeout=30)
    with OutputLock(out, 'run', 'next'):     # free again once its holder ended
        pass
    assert not out.exists(), 'the lock needs no directory: nothing is written'


def test_run_refuses_a_campaign_directory_and_campaign_a_run_directory(tmp_path, capsys):
    campaign = tmp_path / 'campaign'
    (campaign / 'cases').mkdir(parents=True)            # a campaign of an earlier version: known by cases/
    assert main(['run', '--clock', 'lockstep', '--duration', '1', '--out', str(campaign)]) == 2
    assert 'the directory holds a campaign' in capsys.readouterr().err
    run = tmp_path / 'run'
    run.mkdir()
    (run / MARKER).write_text(json.dumps({'kind': 'run', 'id': 'x'}))
    assert directory_kind(run) == 'run' and directory_kind(campaign) == 'campaign'
    spec = tmp_path / 'm.yaml'
    spec.write_text('window: [0, 2]\ncases:\n  - {amplitude: 0.5, controller: ibc}\n')
    assert main(['campaign', '--matrix', str(spec), '--out', str(run)]) == 2
    assert 'the directory holds a run' in capsys.readouterr().err
    assert sorted(p.name for p in run.iterdir()) == [MARKER], 'nothing written into it'
