"""Output directories: a run's own (unique, held while it is written), never shared with another run or a
campaign (shake_table_experiment.outputs)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from shake_table_bringup.cli import main
from shake_table_experiment.errors import CaseError
from shake_table_experiment.outputs import MARKER, OutputLock, directory_kind, next_run_dir



@pytest.mark.unit
def test_two_runs_started_in_the_same_second_get_directories_of_their_own(tmp_path):
    """The run id's random suffix names the directory, and mkdir claims it: the same id twice still gets two."""
    first = next_run_dir('20261218-101500-aaaaaa', tmp_path)
    second = next_run_dir('20261218-101500-bbbbbb', tmp_path)
    again = next_run_dir('20261218-101500-aaaaaa', tmp_path)
    assert len({first, second, again}) == 3 and all(p.is_dir() for p in (first, second, again))
    assert first.name == '20261218-101500-aaaaaa' and again.name == '20261218-101500-aaaaaa-2'


@pytest.mark.graph
def test_a_directory_held_by_one_command_is_refused_to_another(tmp_path):
    out = tmp_path / 'r'
    # the holder in another process, as a second `run` would meet it
    holder = subprocess.Popen([sys.executable, '-c', (
        'import sys, time\n'
        'from shake_table_experiment.outputs import OutputLock\n'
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


@pytest.mark.unit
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


@pytest.mark.unit
def test_the_bag_estimate_covers_the_measured_bags():
    """The sizes of 20 s runs measured on this machine (metrics.bag): the estimate is above each, within 1.5x."""
    from metrics.bag import estimate_bag_bytes
    for mode, storeys, measured in (('nde', 0, 8_678_502), ('mounted', 0, 6_061_482), ('nde', 3, 9_006_429)):
        estimate = estimate_bag_bytes(21000, mode, storeys, 10 if storeys else 0)
        assert measured < estimate < 1.5 * measured, (mode, storeys, estimate)


@pytest.mark.unit
def test_a_run_that_does_not_fit_on_its_disk_is_refused_before_anything_moves(tmp_path, capsys, monkeypatch):
    import shutil
    from collections import namedtuple
    usage = namedtuple('usage', 'total used free')
    monkeypatch.setattr(shutil, 'disk_usage', lambda path: usage(10**9, 10**9 - 3_000_000, 3_000_000))
    out = tmp_path / 'r'
    assert main(['run', '--clock', 'lockstep', '--duration', '20', '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert "the run's bag (20000 steps and the ramp's 1000) needs about 12.0 MB" in err, err
    assert 'has 3.0 MB free: free 9.0 MB or more, or choose another --out' in err, err
    assert not out.exists(), 'nothing written'
