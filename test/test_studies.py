"""The campaign engine on dask.distributed and the studies: same tables on every engine, seeded draws, a lost
worker, failed cases, resume."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from shake_table_studies.campaign import file_matrix, paper_matrix, run_campaign
from shake_table_experiment.case import Case, read_case
from shake_table_experiment.choices import DT
from shake_table_bringup.cli import main
from shake_table_experiment.errors import CaseError
from shake_table_experiment.simulation import simulate
from shake_table_studies.studies import (DEFAULT_SIGMA, Study, draw_sample, read_study, statistics, study_matrix,
                                         study_writer)
from shake_table_paper.results import TABLE1


class DaskCluster:
    """A ``dask scheduler`` and ``dask worker`` processes on this machine (as on a cluster), stopped at the end."""

    def __init__(self, tmp: Path, workers: int, worker_env: dict | None = None) -> None:
        self.tmp = tmp
        self.file = tmp / 'scheduler.json'
        dask = [sys.executable, '-m', 'dask']
        self.scheduler = subprocess.Popen([*dask, 'scheduler', '--host', '127.0.0.1', '--port', '0',
                                           '--dashboard-address', ':0', '--scheduler-file', str(self.file)],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while not self.file.is_file():
            assert time.monotonic() < deadline, 'dask scheduler did not write its file within 60 s'
            assert self.scheduler.poll() is None, 'dask scheduler exited'
            time.sleep(0.2)
        self.address = json.loads(self.file.read_text())['address']
        # --no-nanny: a killed worker stays dead (a nanny would restart it), as a machine that is lost
        self.workers = [subprocess.Popen([*dask, 'worker', self.address, '--nthreads', '1', '--no-nanny',
                                          '--no-dashboard', '--resources', 'ros_graph=1', '--name', f'w{i}'],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=worker_env)
                        for i in range(workers)]
        from distributed import Client
        with Client(self.address, timeout=30) as client:
            client.wait_for_workers(workers, timeout=60)

    def stop(self) -> None:
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


@pytest.fixture
def dask_cluster(tmp_path):
    cluster = DaskCluster(tmp_path, workers=2)
    try:
        yield cluster
    finally:
        cluster.stop()


@pytest.mark.graph
def test_table1_gives_the_same_table_csv_on_every_engine(tmp_path, kobe_ns, dask_cluster):
    items = paper_matrix('table1', str(kobe_ns))
    run_campaign(items, tmp_path / 'local', paper=TABLE1)                     # one worker per core
    run_campaign(items, tmp_path / 'one', jobs=1, paper=TABLE1)
    run_campaign(items, tmp_path / 'cluster', paper=TABLE1, scheduler=dask_cluster.address)
    tables = {name: (tmp_path / name / 'table.csv').read_text() for name in ('local', 'one', 'cluster')}
    assert tables['local'] == tables['one'] == tables['cluster']
    assert tables['local'].count('\n') == 10
    rows = [json.loads((tmp_path / 'cluster' / 'cases' / i.case_id / 'result.json').read_text()) for i in items]
    for item, row in zip(items, rows):          # each case as simulate gives it, and its case file is the case
        direct = simulate(item.case).scores
        assert (row['S_t'], row['S_f']) == (direct.s_t, direct.s_f), item.case_id
        assert read_case(tmp_path / 'cluster' / 'cases' / item.case_id / 'case.json') == item.case
    table = (tmp_path / 'local' / 'table.md').read_text()
    assert '| 80 % | nonlinear | IBC | mounted | simulate |' in table and '71.78 / 73.90' in table
    assert (tmp_path / 'local' / 'table.png').stat().st_size > 10_000


@pytest.mark.graph
def test_a_worker_killed_mid_study_loses_no_case_and_a_rerun_does_no_work(tmp_path, kobe_ns, dask_cluster):
    from distributed import Client
    study = Study(kind='robustness', samples=6, seed=3, record=str(kobe_ns), window=(0.0, 20.0))
    items = study_matrix(study)
    killed: dict = {}

    def kill_one_busy_worker(progress) -> None:
        if killed or progress.done < 1:
            return
        with Client(dask_cluster.address, timeout=30) as client:
            busy = {addr: keys for addr, keys in client.processing().items() if keys}
            names = {addr: w['name'] for addr, w in client.scheduler_info(n_workers=-1)['workers'].items()}
        assert busy, 'no worker was running a case to kill'
        addr = sorted(busy)[0]
        victim = dask_cluster.workers[int(str(names[addr])[1:])]
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
        killed.update(address=addr, running=list(busy[addr]))

    rows = run_campaign(items, tmp_path / 's', scheduler=dask_cluster.address, progress=kill_one_busy_worker,
                        writer=study_writer(study))
    assert killed['running'], 'the killed worker was running a case'
    assert [r['id'] for r in rows] == [i.case_id for i in items]
    assert all(r['status'] == 'finished' for r in rows), [(r['id'], r['status'], r.get('error')) for r in rows]
    for item in items:
        assert (tmp_path / 's' / 'cases' / item.case_id / 'result.json').is_file()
    # the case the killed worker was running was run again elsewhere, to the same numbers as alone
    lost = next(i for i in items if any(k.startswith(f'case-{i.case_id}-') for k in killed['running']))
    again = simulate(lost.case).scores
    row = next(r for r in rows if r['id'] == lost.case_id)
    assert (row['S_t'], row['S_f']) == (again.s_t, again.s_f)
    # the second run does no work: no cluster is needed (a scheduler address that answers nothing)
    seen = []
    second = run_campaign(items, tmp_path / 's', scheduler='tcp://127.0.0.1:1', progress=seen.append,
                          writer=study_writer(study))
    assert seen[-1].kept == len(items) and seen[-1].todo == 0
    assert [(r['S_t'], r['S_f']) for r in second] == [(r['S_t'], r['S_f']) for r in rows]


@pytest.mark.graph
def test_a_case_that_raises_is_recorded_failed_and_the_study_goes_on(tmp_path, capsys):
    records = tmp_path / 'records'
    records.mkdir()
    t = np.arange(0, 3.0, 0.01)
    np.savetxt(records / 'sine.txt', np.column_stack([t, 2.0 * np.sin(2 * np.pi * 1.5 * t)]))
    (records / 'broken.txt').write_text('time acceleration\nthis is not a record\n')
    code = main(['campaign', '--matrix', 'records', str(records), '--amplitudes', '0.5', '--jobs', '1',
                 '--out', str(tmp_path / 'c')])
    out, err = capsys.readouterr()
    assert code == 3
    table = (tmp_path / 'c' / 'table.csv').read_text().splitlines()
    assert table[0].startswith('id,controller,mode,runner,amplitude,record,S_t'), 'one amplitude column'
    by_id = {line.split(',')[0]: line for line in table[1:]}
    assert set(by_id) == {'broken-50pct-ibc', 'broken-50pct-nsbc', 'sine-50pct-ibc', 'sine-50pct-nsbc'}
    assert ',failed,' in by_id['broken-50pct-nsbc'] and 'broken.txt' in by_id['broken-50pct-nsbc']
    assert ',finished,' in by_id['sine-50pct-nsbc']
    assert 'not finished: broken-50pct-ibc: failed:' in err
    summary = json.loads((tmp_path / 'c' / 'summary.json').read_text())
    assert summary['controllers']['nsbc 50 %']['failed'] == 1 and summary['controllers']['nsbc 50 %']['finished'] == 1
    assert (tmp_path / 'c' / 'records.png').stat().st_size > 5_000
    # a failed case is run again on resume (it may have failed for a reason that is gone); a finished one is not
    np.savetxt(records / 'broken.txt', np.column_stack([t, 2.0 * np.sin(2 * np.pi * 2.5 * t)]))
    assert main(['campaign', '--matrix', 'records', str(records), '--amplitudes', '0.5', '--jobs', '1',
                 '--out', str(tmp_path / 'c')]) == 0
    assert '2 kept from an earlier run' in capsys.readouterr().err


@pytest.mark.unit
def test_robustness_draws_are_seeded_per_sample():
    nominal = Case()
    study = Study(kind='robustness', samples=500, seed=1)
    first = [draw_sample(study, nominal, i) for i in range(50)]
    assert first == [draw_sample(Study(kind='robustness', samples=50, seed=1), nominal, i) for i in range(50)]
    assert first != [draw_sample(replace(study, seed=2), nominal, i) for i in range(50)]
    draws = [draw_sample(study, nominal, i) for i in range(500)]
    k0 = np.array([d['k0'] for d in draws])
    assert abs(k0.mean() / nominal.table.k0 - 1.0) < 3 * DEFAULT_SIGMA['k0'] / np.sqrt(500)
    assert k0.std(ddof=1) / nominal.table.k0 == pytest.approx(DEFAULT_SIGMA['k0'], rel=0.15)
    delays = np.array([d['delay'] for d in draws])
    np.testing.assert_allclose(delays / DT, np.round(delays / DT), atol=1e-9)       # whole steps
    assert (delays >= 0).all() and len(set(delays)) > 3
    ratio = np.array([d['delta12'] / d['delta11'] for d in draws])                   # scaled together
    np.testing.assert_allclose(ratio, nominal.structure_params.trilinear.delta12
                               / nominal.structure_params.trilinear.delta11)
    assert all(min(d['k0'], d['c0'], d['k1'], d['c1'], d['delta11']) > 0 for d in draws)


@pytest.mark.unit
def test_robustness_cases_share_draws_and_the_nominal_model(kobe_ns):
    study = Study(kind='robustness', samples=3, record=str(kobe_ns))
    items = study_matrix(study)
    assert [i.case_id for i in items][:2] == ['robustness-s00000-ibc', 'robustness-s00000-nsbc']
    ibc, nsbc = items[0].case, items[1].case
    assert replace(ibc, controller='nsbc') == nsbc                  # IBC and NSBC on the same plant
    nominal = Case(record=str(kobe_ns), amplitude=0.8, window=(0.0, 40.0))
    assert ibc.controller_model == nominal.controller_model        # the controller's model is the nominal one
    assert ibc.settings.model_delay == nominal.settings.model_delay
    assert ibc.table.k0 != nominal.table.k0 and ibc.table.k0 == dict(items[0].params)['k0']


@pytest.mark.unit
def test_delay_mismatch_matrix(kobe_ns):
    study = Study(kind='delay-mismatch', record=str(kobe_ns), model_delays_ms=(2, 4, 6), table_delays_ms=(4, 5))
    items = study_matrix(study)
    assert len(items) == 2 * 3 * 2
    p = dict(items[-1].params)
    assert (p['table_delay_ms'], p['model_delay_ms'], p['mismatch_ms']) == (5, 6, 1)
    assert items[-1].case.table.delay == pytest.approx(0.005)
    assert items[-1].case.settings.model_delay == pytest.approx(0.006)


@pytest.mark.graph
def test_delay_mismatch_study_file_runs_and_writes_its_figure(tmp_path, kobe_ns, capsys):
    spec = tmp_path / 'delay.yaml'
    spec.write_text(f'study: delay-mismatch\nrecord: {kobe_ns}\nwindow: [0, 4]\nmodel_delays_ms: [2, 4]\n'
                    'controllers: [nsbc]\nnoise: false\n')
    assert main(['campaign', '--matrix', str(spec), '--jobs', '1', '--out', str(tmp_path / 'd')]) == 0
    out = capsys.readouterr().out
    assert '| NSBC | 2 | 2 | 0 |' in out
    table = (tmp_path / 'd' / 'table.csv').read_text().splitlines()
    assert table[0] == ('id,controller,mode,runner,amplitude,table_delay_ms,model_delay_ms,mismatch_ms,S_t,S_f,'
                        'status,error')
    matched = Case(record=str(kobe_ns), amplitude=0.8, window=(0.0, 4.0), noise=None)
    assert table[2].startswith('delay-tau004ms-bar004ms-nsbc,nsbc,mounted,simulate,0.8,4,4,0,'
                               f'{simulate(matched).scores.s_t:.6f},')
    assert (tmp_path / 'd' / 'delay_mismatch.png').stat().st_size > 5_000


@pytest.mark.unit
def test_statistics_match_numpy():
    values = [99.1, 98.7, None, 97.2, float('nan'), 99.9, 95.0]
    s = statistics(values)
    v = np.array([99.1, 98.7, 97.2, 99.9, 95.0])
    assert s == {'n': 5, 'mean': pytest.approx(v.mean()), 'std': pytest.approx(v.std(ddof=1)),
                 'p5': pytest.approx(np.percentile(v, 5)), 'worst': 95.0}
    assert statistics([None])['mean'] is None


@pytest.mark.parametrize('text,match', [
    ('study: robust\n', 'study must be one of'),
    ('study: robustness\ncolour: red\n', r"unknown field\(s\) \['colour'\]"),
    ('study: robustness\nsigma: {k9: 0.1}\n', r"sigma: unknown parameter\(s\) \['k9'\]"),
    ('study: robustness\nsigma: {delay: 0.5}\n', r'in \[0, 0.1\] s for delay'),
    ('study: robustness\nsamples: 0\n', r'samples must be a whole number in \[1, 1000000\]'),
    ('study: robustness\ncontrollers: [pid]\n', 'controllers must be a non-empty list'),
    ('study: records\n', 'the records study needs a directory'),
    ('study: robustness\ncontrollers: nsbc\n', 'controllers must be a list'),
    ('samples: 3\n', 'a study file needs "study:'),
], ids=['kind', 'unknown-field', 'sigma-name', 'sigma-range', 'samples', 'controller', 'records-dir', 'not-a-list',
        'no-study'])
@pytest.mark.unit
def test_bad_study_files(tmp_path, text, match):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(text)
    with pytest.raises(CaseError, match=match) as info:
        read_study(spec)
    assert str(spec) in str(info.value)


@pytest.mark.unit
def test_campaign_command_line_errors(tmp_path, capsys):
    assert main(['campaign', '--matrix', 'table1', '--samples', '5', '--out', str(tmp_path / 'a')]) == 2
    assert '--samples is for the studies' in capsys.readouterr().err
    assert main(['campaign', '--matrix', 'records', '--out', str(tmp_path / 'b')]) == 2
    assert 'records DIR: give the directory' in capsys.readouterr().err
    assert main(['campaign', '--matrix', 'robustness', '--samples', '0', '--out', str(tmp_path / 'c')]) == 2
    assert 'samples must be a whole number' in capsys.readouterr().err
    assert not (tmp_path / 'c').exists()                                   # nothing half-written


@pytest.mark.graph
def test_simulate_case_file_reruns_the_case_and_refuses_other_case_options(tmp_path, capsys):
    spec = tmp_path / 'm.yaml'
    spec.write_text('window: [0, 3]\ncases:\n  - {amplitude: 0.5, structure: nonlinear, controller: ibc}\n')
    items = file_matrix(spec)
    row = run_campaign(items, tmp_path / 'c', jobs=1)[0]
    case_file = tmp_path / 'c' / 'cases' / items[0].case_id / 'case.json'
    assert main(['simulate', '--case', str(case_file), '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out['S_t'], out['S_f']) == (row['S_t'], row['S_f'])
    assert main(['simulate', '--case', str(case_file), '--amplitude', '0.8']) == 2
    assert 'the case file sets the case; drop --amplitude' in capsys.readouterr().err
    assert main(['simulate', '--case', str(case_file), '--mode', 'nde']) == 2
    assert 'drop --mode' in capsys.readouterr().err
    bad = tmp_path / 'bad.json'
    bad.write_text(json.dumps({'format': 'shake-table-case/1', 'case': {'amplitude': 'loud'}}))
    assert main(['simulate', '--case', str(bad)]) == 2
    assert "case.amplitude: expected a number, got 'loud'" in capsys.readouterr().err


@pytest.mark.graph
def test_a_study_rerun_with_another_seed_into_its_directory_runs_the_changed_cases(tmp_path, kobe_ns, capsys):
    """The same case ids, other draws: a kept case must be the same case (its content), never the old seed's."""
    spec = tmp_path / 'robust.yaml'
    spec.write_text(f'study: robustness\nrecord: {kobe_ns}\nsamples: 2\nwindow: [0, 2]\ncontrollers: [ibc]\n')
    out = tmp_path / 'r'
    assert main(['campaign', '--matrix', str(spec), '--seed', '1', '--jobs', '1', '--out', str(out)]) == 0
    capsys.readouterr()
    assert main(['campaign', '--matrix', str(spec), '--seed', '7', '--jobs', '1', '--out', str(out)]) == 0
    printed = capsys.readouterr()
    assert '2 case(s) in' in printed.out and 'run again' in printed.out
    assert 'kept from an earlier run' not in printed.err
    study = read_study(spec)
    table = (out / 'table.csv').read_text().splitlines()
    head = table[0].split(',')
    k0 = [float(line.split(',')[head.index('k0')]) for line in table[1:]]
    seven = [draw_sample(replace(study, seed=7), Case(), i)['k0'] for i in range(2)]
    np.testing.assert_allclose(k0, seven, rtol=1e-12)
    assert json.loads((out / 'summary.json').read_text())['settings']['seed'] == 7
    # the same study again: every case is kept
    assert main(['campaign', '--matrix', str(spec), '--seed', '7', '--jobs', '1', '--out', str(out)]) == 0
    assert '2 kept from an earlier run' in capsys.readouterr().err


@pytest.mark.parametrize('how', ['option', 'study-file'])
@pytest.mark.graph
def test_a_records_study_runs_its_window(tmp_path, capsys, how):
    records = tmp_path / 'records'
    records.mkdir()
    t = np.arange(0, 6.0, 0.01)
    np.savetxt(records / 'sine.txt', np.column_stack([t, 2.0 * np.sin(2 * np.pi * 1.5 * t)]))
    if how == 'option':
        args = ['--matrix', 'records', str(records), '--window', '1', '2.5']
    else:
        spec = tmp_path / 'records.yaml'
        spec.write_text(f'study: records\nrecords: {records}\nwindow: [1, 2.5]\n')
        args = ['--matrix', str(spec)]
    assert main(['campaign', *args, '--amplitudes', '0.5', '--jobs', '1', '--out', str(tmp_path / 'c')]) == 0
    result = json.loads((tmp_path / 'c' / 'cases' / 'sine-50pct-nsbc' / 'result.json').read_text())
    assert result['steps'] == 1500, 'the window of 1.5 s, not the whole 6 s record'
    assert read_case(tmp_path / 'c' / 'cases' / 'sine-50pct-nsbc' / 'case.json').window == (1.0, 2.5)
    assert json.loads((tmp_path / 'c' / 'summary.json').read_text())['settings']['window'] == [1.0, 2.5]


@pytest.mark.unit
def test_a_records_study_without_a_window_runs_each_whole_record():
    assert Study(kind='records', records='x').window is None
    assert Study(kind='robustness').window == (0.0, 40.0)


@pytest.mark.unit
def test_window_is_refused_for_a_paper_matrix(tmp_path, capsys):
    assert main(['campaign', '--matrix', 'table1', '--window', '0', '10', '--out', str(tmp_path / 'a')]) == 2
    assert "--window: the paper matrix table1 runs the paper's 0-40 s" in capsys.readouterr().err
    assert not (tmp_path / 'a').exists()


@pytest.mark.unit
def test_a_case_file_says_each_fact_once(tmp_path):
    """``controller`` and ``settings.kind``, ``structure`` and ``structure_params.nonlinear`` never disagree."""
    from shake_table_experiment.case import case_to_json
    case = Case(controller='ibc', structure='linear')
    doc = case_to_json(case)['case']
    assert doc['settings']['kind'] == 'ibc' and doc['structure_params']['nonlinear'] is False
    path = tmp_path / 'case.json'
    path.write_text(json.dumps(case_to_json(case)))
    assert read_case(path) == case
    doc['settings']['kind'] = 'nsbc'
    path.write_text(json.dumps({'format': 'shake-table-case/2', 'case': doc}))
    with pytest.raises(CaseError, match=r"case.json: case.settings.kind 'nsbc' contradicts case.controller 'ibc'"):
        read_case(path)
    # a file of the earlier format (its nested values the defaults) is read by its top-level values
    path.write_text(json.dumps({'format': 'shake-table-case/1', 'case': doc}))
    assert read_case(path).controller_settings.kind == 'ibc' and read_case(path) == case


@pytest.mark.graph
def test_workers_started_without_the_projects_environment_are_named_once(tmp_path, capsys):
    """A worker started without scripts/env.sh cannot import the project: the campaign says so once, before any
    case, and how to start it (each case failed with ModuleNotFoundError before)."""
    import os
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    cluster = DaskCluster(tmp_path, workers=1, worker_env=env)
    try:
        spec = tmp_path / 'm.yaml'
        spec.write_text('window: [0, 2]\ncases:\n  - {amplitude: 0.5, controller: ibc}\n')
        assert main(['campaign', '--matrix', str(spec), '--scheduler', cluster.address,
                     '--out', str(tmp_path / 'c')]) == 2
    finally:
        cluster.stop()
    err = capsys.readouterr().err
    assert '1 of 1 Dask worker(s) cannot import the project' in err and 'ModuleNotFoundError' in err, err
    assert 'source scripts/env.sh && dask worker ADDRESS' in err
    assert not (tmp_path / 'c' / 'cases').exists()
