"""shake-table tune (shake_table_studies.tuning): the space's forms, the objective, infeasible trials, a study
resumed and refused, the outputs and the validation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shake_table_experiment.errors import CaseError
from shake_table_studies.tuning import (Dimension, TuneSettings, best_trial, counted, objective_value, parse_space,
                                        tune)

ROOT = Path(__file__).resolve().parents[1]
TVC = str(ROOT / 'examples' / 'controllers' / 'tvc.py')


@pytest.mark.unit
@pytest.mark.parametrize('text,dimension', [
    ('kp=0.5:8', Dimension('kp', 'float', 0.5, 8.0)),
    ('kp=0.1:10:log', Dimension('kp', 'float', 0.1, 10.0, log=True)),
    ('n=1:8:int', Dimension('n', 'int', 1, 8)),
    ('n=1:64:int:log', Dimension('n', 'int', 1, 64, log=True)),
    ('mode=fast|slow|1.5|true', Dimension('mode', 'categorical', choices=('fast', 'slow', 1.5, True))),
], ids=['float', 'log', 'int', 'int-log', 'categorical'])
def test_the_space_forms(text: str, dimension: Dimension) -> None:
    (got,) = parse_space([text])
    assert got == dimension
    assert parse_space([got.text()]) == [got]            # its canonical text reads back (the study's identity)


@pytest.mark.unit
@pytest.mark.parametrize('texts,match', [
    ([], 'at least one --space'),
    (['kp'], 'expected NAME=LOW:HIGH'),
    (['kp=1'], 'expected NAME=LOW:HIGH'),
    (['kp=2:1'], 'finite LOW < HIGH'),
    (['kp=0:1:log'], 'LOW > 0'),
    (['n=0.5:3:int'], 'whole LOW and HIGH'),
    (['kp=a:b'], 'must be numbers'),
    (['kp=1:2:cubic'], 'expected NAME=LOW:HIGH'),
    (['kp=1:2', 'kp=2:3'], 'given twice'),
    (['m=a|a'], 'distinct'),
], ids=['none', 'no-range', 'one-bound', 'reversed', 'log-from-zero', 'int-not-whole', 'not-numbers', 'unknown-tag',
        'twice', 'repeated-choice'])
def test_a_bad_space_is_refused_naming_the_forms(texts: list[str], match: str) -> None:
    with pytest.raises(CaseError, match=match):
        parse_space(texts)


@pytest.mark.unit
def test_the_objective_is_the_worst_or_the_mean_and_a_case_not_finished_makes_the_trial_infeasible() -> None:
    rows = [{'id': 'a', 'status': 'finished', 'S_t': 99.0}, {'id': 'b', 'status': 'finished', 'S_t': 97.0}]
    assert objective_value(rows, 'worst') == (97.0, None)
    assert objective_value(rows, 'mean') == (98.0, None)
    tripped = rows + [{'id': 'c', 'status': 'aborted', 'S_t': 99.9, 'reason': 'command limit: 0.3 m > 0.28 m'}]
    assert objective_value(tripped, 'worst') == (None, 'c: aborted: command limit: 0.3 m > 0.28 m')


@pytest.mark.unit
def test_an_infeasible_trial_is_never_the_best_nor_an_interrupted_one_counted() -> None:
    import optuna
    from optuna.trial import TrialState
    study = optuna.create_study(direction='maximize')
    for value, attrs, state in ((95.0, {}, TrialState.COMPLETE), (None, {'infeasible': 'c: aborted'}, TrialState.FAIL),
                                (None, {'interrupted': True}, TrialState.FAIL), (96.0, {}, TrialState.COMPLETE)):
        trial = study.ask({'kp': optuna.distributions.FloatDistribution(0.0, 1.0)})
        for k, v in attrs.items():
            trial.set_user_attr(k, v)
        study.tell(trial, value, state=state) if value is not None else study.tell(trial, state=state)
    assert best_trial(study).number == 3
    assert [counted(t) for t in study.trials] == [True, True, False, True]


@pytest.mark.unit
@pytest.mark.parametrize('kw,match', [
    ({'controller': 'nsbc'}, 'has none'),
    ({'controller': 'external'}, 'has none'),
    ({'trials': 0}, '--trials must be'),
    ({'objective': 'median'}, '--objective must be'),
    ({'fixed': {'kp': 1.0}}, 'kp is also searched'),
], ids=['built-in', 'external', 'no-trials', 'objective', 'fixed-and-searched'])
def test_tune_refuses_what_it_cannot_search(tmp_path: Path, kw: dict, match: str) -> None:
    settings = TuneSettings(**{'controller': TVC, 'space': parse_space(['kp=0.5:8']), 'trials': 2,
                               'out': tmp_path / 't', **kw})
    with pytest.raises(CaseError, match=match):
        settings.validate()


def _trials(out: Path) -> list[dict]:
    return json.loads((out / 'tuning.json').read_text())['trials']


@pytest.mark.graph
def test_a_study_runs_resumes_adds_trials_and_refuses_another_space(tmp_path: Path, kobe_ns) -> None:
    """Issue 40: --trials is the study's total; the same command runs nothing, a larger N adds the missing trials,
    another space is refused with the reason; the outputs and the validation are written."""
    out = tmp_path / 'tune'
    lines: list[str] = []

    def settings(trials: int, space: str = 'kp=0.5:8:log') -> TuneSettings:
        return TuneSettings(controller=TVC, space=parse_space([space, 'ka=0:0.3']), trials=trials, out=out,
                            groups=('table2',), samples=2, record=str(kobe_ns), jobs=2)

    first = tune(settings(2), lines.append)
    assert [t['state'] for t in first['trials']] == ['complete', 'complete']
    assert sum(line.startswith('trial ') for line in lines) == 2
    lines.clear()
    again = tune(settings(2), lines.append)
    assert not any(line.startswith('trial ') for line in lines) and '0 to run' in lines[0]
    assert again['trials'] == first['trials']
    more = tune(settings(3), lines.append)
    assert len(more['trials']) == 3 and more['trials'][:2] == first['trials']
    best = more['best']
    assert best['value'] == max(t['value'] for t in more['trials'])
    import yaml
    assert yaml.safe_load((out / 'best.yaml').read_text()) == best['params']
    for name in ('tuning.md', 'history.png', 'params.png', 'study.db'):
        assert (out / name).is_file(), name
    validation = more['validation']
    assert validation['seed'] == 2
    for which in ('default', 'tuned'):
        assert set(validation[which]) >= {'S_t_min', 'S_t_mean'} and validation[which]['finished'] == 2
    assert '## Validation' in (out / 'tuning.md').read_text()
    with pytest.raises(CaseError, match='made with the --space'):
        tune(settings(4, 'kp=0.5:4:log'), lines.append)
    assert len(_trials(out)) == 3


@pytest.mark.graph
def test_an_infeasible_trial_is_recorded_with_its_reason_and_never_the_best(tmp_path: Path, kobe_ns) -> None:
    """A controller whose better-looking choice fails during the run: its trials are infeasible, with the reason,
    and the best is a feasible one."""
    ctl = tmp_path / 'cheat.py'
    ctl.write_text('''
class Cheat:
    def __init__(self, context):
        self.mode = context.params['mode']
        q0, q1, q2 = context.model.inverse_series(3)
        d, v, a = context.reference_displacement, context.reference_velocity, context.reference_acceleration
        self.ff = (q0 * d + q1 * v + q2 * a).tolist()

    def update(self, step, state):
        if self.mode == 'cheat' and step == 3000:
            raise RuntimeError('the cheat is found out')
        return self.ff[min(step + 5, len(self.ff) - 1)] * (1.0 if self.mode == 'cheat' else 0.9)


def make_controller(context):
    return Cheat(context)
''')
    out = tmp_path / 'tune'
    report = tune(TuneSettings(controller=str(ctl), space=parse_space(['mode=cheat|plain']), trials=6, out=out,
                               groups=('table2',), samples=2, record=str(kobe_ns), jobs=2), lambda line: None)
    states = [t['state'] for t in report['trials']]
    assert 'infeasible' in states and 'complete' in states, states
    for t in report['trials']:
        if t['state'] == 'infeasible':
            assert t['params'] == {'mode': 'cheat'} and 'failed at step 3000' in t['reason'], t
    assert report['best']['params'] == {'mode': 'plain'}


@pytest.mark.graph
def test_the_tune_command_writes_best_yaml_that_simulate_takes(tmp_path: Path, kobe_ns, capsys) -> None:
    """The README's command, through the parser: best.yaml is a --controller-params file; a changed space is
    refused with exit 2 and the reason; a built-in is refused before anything is written."""
    from shake_table_bringup.cli import main
    out = tmp_path / 'tune'
    common = ['tune', '--controller', TVC, '--groups', 'table2', '--record', str(kobe_ns), '--jobs', '2',
              '--out', str(out)]
    assert main(common + ['--space', 'kp=1:6', '--trials', '2', '--controller-param', 'kv_scale=1.0']) == 0
    printed = capsys.readouterr().out
    assert 'trial 2/2' in printed and 'best      trial' in printed and 'validation on robustness draws' in printed
    assert main(['simulate', '--mode', 'nde', '--controller', TVC, '--controller-params', str(out / 'best.yaml'),
                 '--record', str(kobe_ns), '--amplitude', '0.5', '--window', '0', '4', '--json']) == 0
    capsys.readouterr()
    assert main(common + ['--space', 'kp=1:7', '--trials', '3', '--controller-param', 'kv_scale=1.0']) == 2
    assert 'its study was made with the --space' in capsys.readouterr().err
    other = tmp_path / 'builtin'
    assert main(['tune', '--controller', 'nsbc', '--space', 'kp=1:2', '--trials', '1', '--out', str(other)]) == 2
    assert 'has none' in capsys.readouterr().err and not other.exists()


@pytest.mark.graph
def test_ctrl_c_keeps_the_finished_trials_and_the_same_command_resumes(tmp_path: Path, kobe_ns) -> None:
    """SIGINT during a trial: exit 6, the finished trials kept and the outputs written for them, the trial cut
    short not counted; the same command runs the missing ones."""
    import signal
    import subprocess
    import threading
    import time
    out = tmp_path / 'tune'
    cmd = [str(ROOT / 'scripts' / 'shake-table'), 'tune', '--controller', TVC, '--space', 'kp=1:6',
           '--groups', 'table2', '--record', str(kobe_ns), '--jobs', '2', '--trials', '50', '--out', str(out)]
    # started with SIGINT ignored, as a script's background job is: the command takes it back
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, '')), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while sum(line.startswith('trial ') for line in lines) < 2 and time.monotonic() < deadline \
            and proc.poll() is None:
        time.sleep(0.05)
    assert sum(line.startswith('trial ') for line in lines) >= 2, (lines, proc.poll())
    # the lines come as the trials end (flushed: a CI run once read them only at the end, after all 50)
    assert proc.poll() is None, 'the study ended before the signal: its progress lines were not flushed'
    proc.send_signal(signal.SIGINT)
    try:
        err = proc.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    reader.join(5)
    assert proc.returncode == 6, err
    assert 'the finished trials are kept' in err, err
    trials = _trials(out)
    finished = [t for t in trials if t['state'] == 'complete']
    assert len(finished) >= 2 and {t['state'] for t in trials} <= {'complete', 'interrupted'}
    assert (out / 'best.yaml').is_file()
    # the same command with --trials one more than kept: one trial runs
    settings = TuneSettings(controller=TVC, space=parse_space(['kp=1:6']), trials=len(finished) + 1, out=out,
                            groups=('table2',), record=str(kobe_ns), jobs=2)
    said: list[str] = []
    report = tune(settings, said.append)
    assert sum(line.startswith('trial ') for line in said) == 1, said
    assert sum(t['state'] == 'complete' for t in report['trials']) == len(finished) + 1



@pytest.mark.unit
def test_a_signal_is_held_outside_the_waits_and_raised_at_the_next_safe_point() -> None:
    """Optuna's SQLite is never interrupted: a signal outside a wait on the cluster is held (a KeyboardInterrupt
    inside a statement left the database locked for the next), raised at the next check or wait."""
    import os
    import signal
    from shake_table_studies.tuning import StudySignals
    with StudySignals() as signals:
        os.kill(os.getpid(), signal.SIGINT)            # outside a wait: held
        assert signals.pending == 'SIGINT'
        with pytest.raises(KeyboardInterrupt, match='SIGINT'):
            signals.check()
        assert signals.pending is None
        with pytest.raises(KeyboardInterrupt, match='SIGTERM'):
            with signals.interruptible():              # inside a wait: at once
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):                  # the handler runs between bytecodes
                    pass
    assert signal.getsignal(signal.SIGINT) is not signals._handle     # restored
