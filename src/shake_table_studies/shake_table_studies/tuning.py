"""Tuning a controller of the contract: ``shake-table tune``, an Optuna search over the benchmark's cases.

A trial is one set of the controller's parameters (its ``context.params``): the searched ones drawn by the sampler
(Optuna's TPE by default) inside their ``--space``, the others fixed (``--controller-param``). It runs every case
of the benchmark's ``--groups`` (``shake_table_studies.benchmark``: by default the Table 2 grid and ``--samples``
robustness draws) on the campaign engine (Dask: a local cluster or a running scheduler), and its value is S_t over
them, the worst case (``--objective worst``, the default) or the mean. A trial in which a case does not finish (an
interlock trips, the controller fails) is *infeasible*: recorded with its reason as a failed trial, never the
best, and counted in the study's trials.

The study lives in ``DIR/study.db`` (Optuna's RDB storage, SQLite), so it is resumable: ``--trials N`` is the
study's total, the same command with a larger N adds the missing trials and with the same N runs none. The space,
the objective, the controller, the fixed parameters and the cases are the study's identity (kept in the study's
user attributes): a command that changes one is refused with the difference. Ctrl-C keeps every finished trial.

Outputs: ``best.yaml`` (a ``--controller-params`` file of the best parameters), ``tuning.md`` and ``tuning.json``
(the best, the objective, the default parameters' objective, the validation, every trial with its state),
``history.png`` (the objective per trial and the best so far) and ``params.png`` (the objective against each
searched parameter). The validation runs the default and the best parameters on robustness draws of another seed
(``--seed`` + 1), which the search never saw: overfitting to the searched draws shows there.

Space forms (``--space``)::

    NAME=LOW:HIGH            a float, uniform in [LOW, HIGH]
    NAME=LOW:HIGH:log        a float, log-uniform (LOW > 0)
    NAME=LOW:HIGH:int        an integer in [LOW, HIGH]
    NAME=LOW:HIGH:int:log    an integer, log-uniform (LOW >= 1)
    NAME=A|B|C               one of the values (each read as a YAML scalar: 1.5, true, abc)
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from metrics import strict_json
from shake_table_experiment.errors import CaseError

OBJECTIVES = ('worst', 'mean')
DEFAULT_GROUPS = ('table2', 'robustness')
STUDY_NAME = 'tune'
#: the study's identity: what a resumed command must repeat
IDENTITY = ('controller', 'space', 'objective', 'fixed', 'cases')


@dataclass(frozen=True)
class Dimension:
    """One searched parameter (``--space``)."""

    name: str
    kind: str                        # float | int | categorical
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    choices: tuple = ()

    def text(self) -> str:
        """The ``--space`` form of this dimension (canonical: the study's identity)."""
        if self.kind == 'categorical':
            return f'{self.name}=' + '|'.join(map(str, self.choices))
        tags = (':int' if self.kind == 'int' else '') + (':log' if self.log else '')
        return f'{self.name}={self.low:g}:{self.high:g}{tags}'

    def distribution(self):
        """Its Optuna distribution."""
        from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
        if self.kind == 'categorical':
            return CategoricalDistribution(list(self.choices))
        if self.kind == 'int':
            return IntDistribution(int(self.low), int(self.high), log=self.log)
        return FloatDistribution(float(self.low), float(self.high), log=self.log)


def parse_space(texts: list[str]) -> list[Dimension]:
    """The ``--space`` options as dimensions (module docstring); CaseError naming the option and the forms."""
    import yaml
    forms = 'NAME=LOW:HIGH[:int][:log] or NAME=A|B|C'
    if not texts:
        raise CaseError(f'tune needs at least one --space {forms}')
    out: list[Dimension] = []
    for text in texts:
        name, sep, spec = text.partition('=')
        name = name.strip()
        if not sep or not name.isidentifier() or not spec.strip():
            raise CaseError(f'--space {text!r}: expected {forms}, NAME a parameter name')
        if any(d.name == name for d in out):
            raise CaseError(f'--space {name} is given twice')
        if '|' in spec:
            try:
                choices = tuple(yaml.safe_load(v) if v.strip() else '' for v in spec.split('|'))
            except yaml.YAMLError as err:
                raise CaseError(f'--space {text!r}: a choice is not a YAML scalar: {err}') from err
            if len(set(map(repr, choices))) != len(choices) or any(isinstance(c, (dict, list)) for c in choices):
                raise CaseError(f'--space {text!r}: the choices must be distinct scalars')
            out.append(Dimension(name, 'categorical', choices=choices))
            continue
        parts = spec.split(':')
        tags = parts[2:]
        if len(parts) < 2 or any(t not in ('int', 'log') for t in tags) or len(set(tags)) != len(tags):
            raise CaseError(f'--space {text!r}: expected {forms}')
        try:
            low, high = float(parts[0]), float(parts[1])
        except ValueError:
            raise CaseError(f'--space {text!r}: LOW and HIGH must be numbers') from None
        kind = 'int' if 'int' in tags else 'float'
        log = 'log' in tags
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise CaseError(f'--space {text!r}: needs finite LOW < HIGH, got {low:g} and {high:g}')
        if kind == 'int' and (low != int(low) or high != int(high)):
            raise CaseError(f'--space {text!r}: an integer space needs whole LOW and HIGH')
        if log and low <= 0.0:
            raise CaseError(f'--space {text!r}: a log space needs LOW > 0, got {low:g}')
        out.append(Dimension(name, kind, int(low) if kind == 'int' else low, int(high) if kind == 'int' else high,
                             log))
    return out


def objective_value(rows: list[dict], objective: str) -> tuple[float | None, str | None]:
    """The trial's value over its cases' results (S_t, the worst or the mean), or (None, the reason it is
    infeasible: the first case that did not finish)."""
    for r in rows:
        if r.get('status') != 'finished' or r.get('S_t') is None or not math.isfinite(r['S_t']):
            why = r.get('error') or r.get('reason') or r.get('status')
            return None, f"{r.get('id', '?')}: {r.get('status')}: {why}"
    values = [float(r['S_t']) for r in rows]
    return (min(values) if objective == 'worst' else sum(values) / len(values)), None


@dataclass
class TuneSettings:
    """What one ``tune`` command asks (the CLI's options)."""

    controller: str
    space: list[Dimension]
    trials: int
    out: Path
    objective: str = 'worst'
    groups: tuple[str, ...] = DEFAULT_GROUPS
    samples: int = 10
    seed: int = 1
    fixed: dict | None = None
    #: a physical table for every case (table_plant.physical.TableModel, read by the command), or None
    table_model: object | None = None
    record: str | None = None
    jobs: int | None = None
    scheduler: str | None = None

    def validate(self) -> None:
        """CaseError naming the option."""
        from nsbc_controller.registry import check, is_builtin, is_external
        if self.objective not in OBJECTIVES:
            raise CaseError(f'--objective must be one of {", ".join(OBJECTIVES)}, got {self.objective!r}')
        if self.trials < 1:
            raise CaseError(f'--trials must be a whole number >= 1 (the study\'s total), got {self.trials}')
        if self.samples < 1:
            raise CaseError(f'--samples must be a whole number >= 1, got {self.samples}')
        try:
            check(self.controller)
        except Exception as err:
            raise CaseError(f'--controller {self.controller}: {err}') from err
        if is_builtin(self.controller) or is_external(self.controller):
            raise CaseError(f'tune searches the parameters of a controller of the contract (--controller FILE.py '
                            f'or an installed name); {self.controller} has none (the built-ins\' settings are '
                            'simulate\'s --feedback-gain and --model; an external node runs in the graph only)')
        clash = sorted({d.name for d in self.space} & set(self.fixed or {}))
        if clash:
            raise CaseError(f'--controller-param {", ".join(clash)} is also searched (--space): give it one of them')


def cases(settings: TuneSettings, seed: int, groups: tuple[str, ...]) -> list:
    """The benchmark's cases of ``groups`` for the tuned controller, with its fixed parameters (a trial adds the
    searched ones) and on the table model, if any."""
    from shake_table_studies.benchmark import benchmark_matrix
    items = benchmark_matrix([settings.controller], settings.samples, seed, settings.record, groups)
    if settings.table_model is not None:
        items = [replace(i, case=replace(i.case, table_model=settings.table_model, noise=None)) for i in items]
    return with_params(items, settings.fixed or {})


def case_set_digest(items: list) -> str:
    """The identity of a set of cases (their campaign keys, which hold every setting and the files' contents)."""
    from shake_table_studies.campaign import case_key
    return hashlib.sha256('\n'.join(sorted(case_key(i) for i in items)).encode()).hexdigest()[:16]


def with_params(items: list, params: dict) -> list:
    """``items`` with the controller's parameters ``params``."""
    return [replace(item, case=replace(item.case, controller_params=dict(params))) for item in items]


def _identity(settings: TuneSettings, items: list) -> dict:
    from nsbc_controller.registry import label
    return {'controller': label(settings.controller), 'space': [d.text() for d in settings.space],
            'objective': settings.objective, 'fixed': json.loads(json.dumps(settings.fixed or {}, sort_keys=True,
                                                                             default=str)),
            'cases': {'groups': list(settings.groups), 'samples': settings.samples, 'seed': settings.seed,
                      'digest': case_set_digest(items)}}


def _refuse_changed(kept: dict, now: dict, out: Path) -> None:
    """CaseError naming what differs between the study in ``out`` and this command."""
    words = {'controller': 'the controller', 'space': 'the --space', 'objective': 'the --objective',
             'fixed': 'the fixed --controller-param', 'cases': 'the cases (--groups, --samples, --seed, the record, '
             'the table model, the controller file)'}
    diff = [k for k in IDENTITY if kept.get(k) != now.get(k)]
    if diff:
        k = diff[0]
        raise CaseError(f'--out {out}: its study was made with {words[k]} {json.dumps(kept.get(k))}, this command '
                        f'gives {json.dumps(now.get(k))}: a study searches one space over one case set; give '
                        'another --out for another study')


def counted(trial) -> bool:
    """Whether a trial counts towards ``--trials``: finished, or infeasible (not one cut short by Ctrl-C: failed
    without an ``infeasible`` reason)."""
    from optuna.trial import TrialState
    return trial.state == TrialState.COMPLETE or (trial.state == TrialState.FAIL
                                                   and 'infeasible' in trial.user_attrs)


def best_trial(study):
    """The best finished trial (an infeasible one never is), or None."""
    from optuna.trial import TrialState
    done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    return max(done, key=lambda t: (t.value, -t.number)) if done else None


class StudySignals:
    """SIGINT and SIGTERM during a study: a KeyboardInterrupt at once where the command waits on its cluster
    (:meth:`interruptible`), held elsewhere until the next safe point (:meth:`check`). A KeyboardInterrupt inside
    one of Optuna's SQLite statements leaves the database locked for the next one ("database is locked" on the
    tell that marks the cut trial: seen once in twelve SIGINTs before this), so the storage is never interrupted.
    Installed in the main thread only (elsewhere signals are not this thread's)."""

    def __init__(self) -> None:
        self.pending: str | None = None
        self._open = False
        self._previous: dict = {}

    def __enter__(self) -> StudySignals:
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, _frame) -> None:
        import signal
        name = signal.Signals(signum).name
        if self._open:
            raise KeyboardInterrupt(name)
        self.pending = name

    def check(self) -> None:
        """A safe point: the signal held since, if any, as a KeyboardInterrupt."""
        if self.pending is not None:
            name, self.pending = self.pending, None
            raise KeyboardInterrupt(name)

    def interruptible(self):
        """A region in which a signal interrupts at once (the waits on the cluster)."""
        from contextlib import contextmanager

        @contextmanager
        def region():
            self.check()
            self._open = True
            try:
                yield
            finally:
                self._open = False
        return region()


def run_trial_cases(client, items: list, out: Path, signals: StudySignals | None = None) -> list[dict]:
    """Every case of ``items`` on the engine's cluster; their rows (``campaign.describe_result``), in order; a
    signal interrupts the wait (``signals``)."""
    from contextlib import nullcontext

    from shake_table_studies.campaign import describe_result, run_one
    from shake_table_studies.engine import run_cases
    got: dict[str, dict] = {}
    with signals.interruptible() if signals is not None else nullcontext():
        run_cases(client, items, out,
                  lambda item, result: got.__setitem__(item.case_id, describe_result(item, result)), run=run_one)
    return [got[i.case_id] for i in items]


def _params_text(params: dict) -> str:
    return ', '.join(f'{k}={v:.4g}' if isinstance(v, float) else f'{k}={v}' for k, v in params.items())


def _cached(path: Path, key: str, compute: Callable[[], dict]) -> dict:
    """``compute()``, kept in ``path`` under ``key`` (a resumed study that adds no trial runs nothing again)."""
    try:
        kept = json.loads(path.read_text())
    except (OSError, ValueError):
        kept = {}
    if kept.get('key') == key:
        return kept['value']
    value = compute()
    tmp = path.with_suffix('.tmp')
    tmp.write_text(strict_json.dumps({'key': key, 'value': value}, indent=1))
    tmp.replace(path)
    return value


def _validation_entry(rows: list[dict]) -> dict:
    finite = [r['S_t'] for r in rows if r.get('status') == 'finished' and r.get('S_t') is not None]
    return {'S_t_min': min(finite) if finite else None,
            'S_t_mean': sum(finite) / len(finite) if finite else None,
            'cases': len(rows), 'finished': len(finite)}


def tune(settings: TuneSettings, say: Callable[[str], None] = print) -> dict:
    """Run (or resume) the study of ``settings`` (module docstring) and write its outputs; the report.

    Raises
    ------
    CaseError
        A bad option, or a study in ``settings.out`` made with another identity.
    KeyboardInterrupt
        After the finished trials are kept and the outputs written for them.
    """
    import logging

    import optuna

    from shake_table_experiment.outputs import OutputLock, mark_directory, refuse_other_kind
    from shake_table_studies.engine import open_client
    settings.validate()
    out = settings.out
    refuse_other_kind(out, 'tune')
    items = cases(settings, settings.seed, settings.groups)
    identity = _identity(settings, items)
    optuna.logging.set_verbosity(logging.WARNING)
    with OutputLock(out, 'tune', STUDY_NAME), StudySignals() as signals:
        out.mkdir(parents=True, exist_ok=True)
        storage = f'sqlite:///{(out / "study.db").resolve()}'
        sampler = optuna.samplers.TPESampler(seed=settings.seed)
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage, direction='maximize', sampler=sampler,
                                    load_if_exists=True)
        kept = study.user_attrs.get('identity')
        if kept is None:
            study.set_user_attr('identity', identity)
            mark_directory(out, 'tune', STUDY_NAME)
        else:
            _refuse_changed(kept, identity, out)
        distributions = {d.name: d.distribution() for d in settings.space}
        _end_running(study)                 # a trial left running by a process that was killed
        done = sum(1 for t in study.get_trials(deepcopy=False) if counted(t))
        todo = max(0, settings.trials - done)
        where = (f'the cluster of {settings.scheduler}' if settings.scheduler
                 else f'a local cluster of {settings.jobs or _cores()} worker process(es)')
        say(f'tune {identity["controller"]}: {", ".join(identity["space"])}; {settings.objective} S_t over '
            f'{len(items)} cases ({", ".join(settings.groups)}); {done} trial(s) kept in {out}/study.db, '
            f'{todo} to run on {where}')
        key = json.dumps(identity, sort_keys=True)
        interrupted: str | None = None
        default: dict = {'value': None, 'infeasible': None}           # not run: interrupted before it ended
        validation = None
        with open_client(settings.jobs or _cores(), settings.scheduler) as client:
            try:
                default = _cached(out / 'default.json', key,
                                  lambda: _objective_of(client, items, out, settings, signals))
                say(f'default parameters: {_value_text(default, settings.objective)}')
                for n in range(done + 1, settings.trials + 1):
                    t0 = time.monotonic()
                    trial = study.ask(distributions)
                    params = dict(trial.params)
                    rows = run_trial_cases(client, with_params(items, {**(settings.fixed or {}), **params}), out,
                                           signals)
                    value, reason = objective_value(rows, settings.objective)
                    if value is None:
                        trial.set_user_attr('infeasible', reason)
                        study.tell(trial, state=optuna.trial.TrialState.FAIL)
                        what = f'infeasible ({reason})'
                    else:
                        study.tell(trial, value)
                        what = f'{settings.objective} S_t {value:.3f} %'
                    best = best_trial(study)
                    best_text = f'best {best.value:.3f} % (trial {best.number})' if best else 'no feasible trial yet'
                    say(f'trial {n}/{settings.trials} (#{trial.number}): {what}  [{_params_text(params)}]  '
                        f'{best_text}  ({time.monotonic() - t0:.1f} s)')
                    signals.check()
                best = best_trial(study)
                if best is not None:
                    validation = _cached(out / 'validation.json', f'{key}|{best.number}',
                                         lambda: _validate(client, settings, best, out, signals))
            except KeyboardInterrupt as err:
                interrupted = err.args[0] if err.args else 'SIGINT'
                _end_running(study)         # the trial under way: not counted
        report = write_outputs(study, settings, identity, default, validation, out)
        interrupted = interrupted or signals.pending
        if interrupted:
            raise KeyboardInterrupt(interrupted)
        return report


def _end_running(study) -> None:
    """Every trial still running ends as interrupted (FAIL without an ``infeasible`` reason: not counted). They
    are this process's, or those of one that was killed: the study's directory is held by one command at a time
    (``OutputLock``)."""
    from optuna.trial import TrialState
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)


def _cores() -> int:
    import os
    return os.cpu_count() or 1


def _objective_of(client, items: list, out: Path, settings: TuneSettings, signals: StudySignals) -> dict:
    value, reason = objective_value(run_trial_cases(client, items, out, signals), settings.objective)
    return {'value': value, 'infeasible': reason}


def _value_text(entry: dict, objective: str) -> str:
    if entry.get('value') is not None:
        return f'{objective} S_t {entry["value"]:.3f} %'
    return f'infeasible ({entry["infeasible"]})' if entry.get('infeasible') else 'not run (interrupted)'


def _validate(client, settings: TuneSettings, best, out: Path, signals: StudySignals) -> dict:
    """The default and the best parameters on robustness draws of another seed (``--seed`` + 1)."""
    seed = settings.seed + 1
    items = cases(settings, seed, ('robustness',))
    tuned = {**(settings.fixed or {}), **best.params}
    return {'seed': seed, 'samples': settings.samples,
            'default': _validation_entry(run_trial_cases(client, items, out, signals)),
            'tuned': _validation_entry(run_trial_cases(client, with_params(items, tuned), out, signals))}


def write_outputs(study, settings: TuneSettings, identity: dict, default: dict, validation: dict | None,
                  out: Path) -> dict:
    """``best.yaml``, ``tuning.json``, ``tuning.md``, ``history.png`` and ``params.png``; the report
    (``tuning.json``'s content)."""
    import yaml
    from optuna.trial import TrialState
    trials = []
    for t in study.get_trials(deepcopy=False):
        state = ('infeasible' if 'infeasible' in t.user_attrs
                 else 'interrupted' if t.state == TrialState.FAIL else t.state.name.lower())
        trials.append({'number': t.number, 'state': state, 'value': t.value, 'params': dict(t.params),
                       'reason': t.user_attrs.get('infeasible')})
    best = best_trial(study)
    best_params = {**(settings.fixed or {}), **best.params} if best is not None else None
    report = {'controller': identity['controller'], 'space': identity['space'], 'objective': settings.objective,
              'groups': list(settings.groups), 'samples': settings.samples, 'seed': settings.seed,
              'fixed': settings.fixed or {}, 'default': default,
              'best': None if best is None else {'trial': best.number, 'value': best.value, 'params': best_params},
              'validation': validation, 'trials': trials}
    if best_params is not None:
        tmp = out / 'best.yaml.tmp'
        tmp.write_text(f'# shake-table tune: the best of {sum(1 for t in trials if t["state"] == "complete")} '
                       f'feasible trial(s), {settings.objective} S_t {best.value:.3f} % (trial {best.number}); '
                       f'usable as --controller-params {out / "best.yaml"}\n'
                       + yaml.safe_dump(best_params, sort_keys=True))
        tmp.replace(out / 'best.yaml')
    (out / 'tuning.json').write_text(strict_json.dumps(report, indent=2))
    (out / 'tuning.md').write_text(tuning_markdown(report))
    _figures(report, settings, out)
    return report


def tuning_markdown(report: dict) -> str:
    """``tuning.md``: the best, the default, the validation and the trials."""
    obj = report['objective']
    lines = [f'# Tuning {report["controller"]}', '',
             f'Objective: the {obj} S_t over the benchmark\'s cases of {", ".join(report["groups"])}'
             + (f' ({report["samples"]} robustness draws, seed {report["seed"]})' if 'robustness' in report['groups']
                else '') + '. Space: '
             + ', '.join(f'`{s}`' for s in report['space'])
             + (f'; fixed: {_params_text(report["fixed"])}' if report['fixed'] else '') + '.', '']
    d = report['default']
    lines.append(f'- default parameters: {_value_text(d, obj)}')
    b = report['best']
    lines.append('- best: no feasible trial' if b is None else
                 f'- best: trial {b["trial"]}, {obj} S_t {b["value"]:.3f} %: {_params_text(b["params"])} '
                 '(`best.yaml`)')
    v = report['validation']
    if v is not None:
        lines += ['', f'## Validation: robustness draws of seed {v["seed"]} (not searched)', '',
                  '| parameters | S_t min | S_t mean | finished |', '|---|---|---|---|']
        for name in ('default', 'tuned'):
            e = v[name]
            cell = (lambda x: '-' if x is None else f'{x:.3f}')
            lines.append(f'| {name} | {cell(e["S_t_min"])} | {cell(e["S_t_mean"])} | {e["finished"]}/{e["cases"]} |')
        gain_search = (b['value'] - d['value']) if b is not None and d.get('value') is not None else None
        key = 'S_t_min' if obj == 'worst' else 'S_t_mean'
        if gain_search is not None and v['tuned'][key] is not None and v['default'][key] is not None:
            gain_val = v['tuned'][key] - v['default'][key]
            lines += ['', f'The search gained {gain_search:+.3f} points of its objective on its own cases; on the '
                      f'draws it never saw the tuned parameters gain {gain_val:+.3f} ({key}). A gain that does not '
                      'carry over is overfitting to the searched draws.']
    lines += ['', '## Trials', '', '| trial | state | value | parameters | reason |', '|---|---|---|---|---|']
    for t in report['trials']:
        value = '-' if t['value'] is None else f'{t["value"]:.3f}'
        lines.append(f'| {t["number"]} | {t["state"]} | {value} | {_params_text(t["params"])} | '
                     f'{t["reason"] or ""} |')
    return '\n'.join(lines) + '\n'


def _figures(report: dict, settings: TuneSettings, out: Path) -> None:
    """``history.png`` (the objective per trial, the best so far) and ``params.png`` (the objective against each
    searched parameter: the slices)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    trials = [t for t in report['trials'] if t['state'] in ('complete', 'infeasible')]
    feasible = [t for t in trials if t['state'] == 'complete']
    fig, ax = plt.subplots(figsize=(8, 4))
    if feasible:
        ax.plot([t['number'] for t in feasible], [t['value'] for t in feasible], 'o', label='trial')
        best, xs, ys = -math.inf, [], []
        for t in sorted(feasible, key=lambda t: t['number']):
            best = max(best, t['value'])
            xs.append(t['number'])
            ys.append(best)
        ax.step(xs, ys, where='post', label='best so far')
    for t in trials:
        if t['state'] == 'infeasible':
            ax.axvline(t['number'], color='tab:red', alpha=0.3, lw=1)
    if report['default'].get('value') is not None:
        ax.axhline(report['default']['value'], color='grey', ls='--', label='default parameters')
    ax.set_xlabel('trial')
    ax.set_ylabel(f'{report["objective"]} S_t [%]')
    ax.set_title(f'tune {report["controller"]} (red: infeasible trials)')
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'history.png', dpi=110)
    plt.close(fig)
    dims = settings.space
    fig, axes = plt.subplots(1, len(dims), figsize=(4 * len(dims), 3.6), squeeze=False)
    for ax, d in zip(axes[0], dims):
        xs = [t['params'].get(d.name) for t in feasible]
        if d.kind == 'categorical':
            labels = [str(c) for c in d.choices]
            ax.plot([labels.index(str(x)) for x in xs], [t['value'] for t in feasible], 'o')
            ax.set_xticks(range(len(labels)), labels)
        else:
            ax.plot(xs, [t['value'] for t in feasible], 'o')
            if d.log:
                ax.set_xscale('log')
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())   # no overlapping 2x10^0 ...
        ax.set_xlabel(d.name)
        ax.set_ylabel(f'{report["objective"]} S_t [%]')
    fig.suptitle('the objective against each searched parameter')
    fig.tight_layout()
    fig.savefig(out / 'params.png', dpi=110)
    plt.close(fig)
