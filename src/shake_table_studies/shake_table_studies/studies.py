"""Studies: campaign matrices that ask a statistical question, with their table, summary and figures.

``robustness``
    Perturbed plants: normal draws of the table's ``k0``, ``c0`` and delay and of the structure's ``k1``, ``c1`` and
    yield displacement (Eq. 11's ``delta11``, ``delta12`` scaled together) around the nominal case, each run by IBC
    and NSBC on the *same* draws against the controller's *nominal* model (Eq. 13 of the nominal parameters and the
    nominal model delay). The draws of sample ``i`` come from ``numpy.random.default_rng([seed, i])``: the same seed
    gives the same draws on any cluster and in any order, and the first 50 samples of a 500-sample study are the
    50-sample study.
``delay-mismatch``
    The controller's model delay ``tau_bar`` swept against the table's delay ``tau`` (both whole milliseconds).
``records``
    Every record in a directory (PEER ``.AT2``, two-column ``.txt``/``.csv``/``.dat``) at the given amplitudes.

A study is ``--matrix robustness`` / ``delay-mismatch`` / ``records DIR`` with the defaults below, or a YAML file
(``--matrix study.yaml``) whose ``study:`` names the kind::

    study: robustness
    samples: 500
    seed: 1
    amplitude: 0.8              # of the record (default: JMA Kobe NS, 0-40 s)
    structure: nonlinear        # the paper's SDOF (linear | nonlinear)
    mode: mounted               # mounted | nde
    runner: simulate            # simulate | lockstep | wall
    controllers: [ibc, nsbc]
    sigma:                      # k0, c0, k1, c1, yield_displacement: relative (0.05 = 5 %); delay: seconds
      k0: 0.05
      delay: 0.001

Draws of a non-positive stiffness, damping or yield displacement are drawn again (from the same sample's
generator, so still reproducible); a delay is rounded to whole steps and kept >= 0.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from metrics import strict_json
from nsbc_controller.errors import ControllerLoadError
from nsbc_controller.registry import check, display_name, names
from shake_table_studies.campaign import (RUNNERS, CampaignCase, ControllerVariant, controller_key, expand_controller,
                                         kobe_record, score_text)
from shake_table_experiment.case import Case
from shake_table_experiment.choices import DT, MODES, STRUCTURES
from shake_table_experiment.errors import CaseError

STUDIES = ('robustness', 'delay-mismatch', 'records')
#: The part of JMA Kobe NS the paper runs [s], the robustness and delay-mismatch studies' default window.
KOBE_WINDOW = (0.0, 40.0)
#: The default standard deviations of the robustness study: relative for k0, c0, k1, c1 and the yield
#: displacement, seconds for the delay. k0 5 % is the order of the RTHS benchmark's draw of its actuator
#: stiffness (sigma 50e3 on 1190e3 N/m, 4.2 %; Silva et al. 2020).
DEFAULT_SIGMA = {'k0': 0.05, 'c0': 0.10, 'delay': 0.001, 'k1': 0.05, 'c1': 0.20, 'yield_displacement': 0.10}
RECORD_SUFFIXES = ('.at2', '.txt', '.csv', '.dat')
STUDY_KEYS = {'study', 'samples', 'seed', 'record', 'records', 'amplitude', 'amplitudes', 'window', 'structure',
              'mode', 'runner', 'controllers', 'sigma', 'model_delays_ms', 'table_delays_ms', 'noise'}


@dataclass(frozen=True)
class Study:
    """A study's settings (see the module docstring for the meaning of each)."""

    kind: str
    samples: int = 100
    seed: int = 1
    record: str | None = None                 # default JMA Kobe NS (robustness, delay-mismatch)
    records: str | None = None                # the directory of the records study
    amplitude: float = 0.8
    amplitudes: tuple[float, ...] = (0.5, 0.8)
    #: the part of each record that runs [s]; None = the whole record; by default 0-40 s of Kobe (robustness,
    #: delay-mismatch) and the whole of each record (records)
    window: tuple[float, float] | None | str = 'default'
    structure: str = 'nonlinear'
    mode: str = 'mounted'
    runner: str = 'simulate'
    #: names, files, or the combinations of a controller's parameter grid (``campaign.expand_controller``)
    controllers: tuple[str | ControllerVariant, ...] = ('ibc', 'nsbc')
    sigma: dict = field(default_factory=lambda: dict(DEFAULT_SIGMA))
    model_delays_ms: tuple[int, ...] = tuple(range(0, 11))
    table_delays_ms: tuple[int, ...] = (4,)
    noise: bool = True

    def __post_init__(self) -> None:
        if self.window == 'default':
            object.__setattr__(self, 'window', None if self.kind == 'records' else KOBE_WINDOW)

    def validate(self, where: str = 'study') -> None:
        """Raise CaseError naming the field and its allowed values."""
        w = self.window
        checks = [
            (w is None or (isinstance(w, tuple) and len(w) == 2
                           and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in w)
                           and 0.0 <= w[0] < w[1]),
             f'window must be [T0, T1] in seconds with 0 <= T0 < T1 (or null: the whole record), got {w!r}'),
            (self.kind in STUDIES, f'study must be one of {STUDIES}, got {self.kind!r}'),
            (isinstance(self.samples, int) and 1 <= self.samples <= 1_000_000,
             f'samples must be a whole number in [1, 1000000], got {self.samples!r}'),
            (isinstance(self.seed, int) and self.seed >= 0, f'seed must be a whole number >= 0, got {self.seed!r}'),
            (self.structure in STRUCTURES, f'structure must be one of {STRUCTURES}, got {self.structure!r}'),
            (self.mode in MODES, f'mode must be one of {MODES}, got {self.mode!r}'),
            (self.runner in RUNNERS, f'runner must be one of {RUNNERS}, got {self.runner!r}'),
            (bool(self.controllers) and all(_known_controller(v.spec) for v in self.variants()),
             f'controllers must be a non-empty list of {", ".join(names())} or .py files defining '
             f'make_controller (that exist), got {list(self.controllers)}'),
            (set(self.sigma) <= set(DEFAULT_SIGMA),
             f'sigma: unknown parameter(s) {sorted(set(self.sigma) - set(DEFAULT_SIGMA))}; allowed: '
             f'{sorted(DEFAULT_SIGMA)}'),
            (all(isinstance(v, (int, float)) and 0.0 <= v <= (0.1 if k == 'delay' else 1.0)
                 for k, v in self.sigma.items()),
             'sigma: every value must be a number, in [0, 1] (relative) for k0, c0, k1, c1, yield_displacement '
             f'and in [0, 0.1] s for delay, got {self.sigma}'),
            (all(0.0 < a <= 10.0 for a in self.amplitudes) and 0.0 < self.amplitude <= 10.0,
             f'amplitudes must be in (0, 10], got {self.amplitude} / {list(self.amplitudes)}'),
            (all(isinstance(d, int) and 0 <= d <= 1000 for d in self.model_delays_ms + self.table_delays_ms),
             'model_delays_ms and table_delays_ms must be whole milliseconds in [0, 1000]'),
            (self.kind != 'records' or bool(self.records), 'the records study needs a directory (records: DIR)'),
        ]
        for ok, message in checks:
            if not ok:
                raise CaseError(f'{where}: {message}')

    def variants(self) -> list[ControllerVariant]:
        """The study's controllers, each a :class:`~shake_table_studies.campaign.ControllerVariant`."""
        return [c if isinstance(c, ControllerVariant) else ControllerVariant(c) for c in self.controllers]


def _known_controller(spec: object) -> bool:
    try:
        check(spec)
    except ControllerLoadError:
        return False
    return True


def read_study(path: Path) -> Study:
    """The study of a YAML file (its ``study:`` names the kind); CaseError names the file and the field."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise CaseError(f'{path}: cannot read the study file: {err}') from err
    if not isinstance(doc, dict) or 'study' not in doc:
        raise CaseError(f'{path}: a study file needs "study: {" | ".join(STUDIES)}"')
    unknown = set(doc) - STUDY_KEYS
    if unknown:
        raise CaseError(f'{path}: unknown field(s) {sorted(unknown)}; allowed: {sorted(STUDY_KEYS)}')
    spec = dict(doc)
    kind = spec.pop('study')
    for key in ('amplitudes', 'controllers', 'model_delays_ms', 'table_delays_ms', 'window'):
        if key == 'window' and key in spec and spec[key] is None:
            continue                       # null: the whole record
        if key in spec:
            if not isinstance(spec[key], list):
                raise CaseError(f'{path}: {key} must be a list, got {spec[key]!r}')
            spec[key] = tuple(spec[key])
    if 'sigma' in spec:
        if not isinstance(spec['sigma'], dict):
            raise CaseError(f'{path}: sigma must be a mapping of parameter: standard deviation')
        spec['sigma'] = {**DEFAULT_SIGMA, **spec['sigma']}
    for key in ('record', 'records'):      # relative to the study file
        if spec.get(key) and not Path(spec[key]).is_absolute():
            spec[key] = str(path.parent / spec[key])
    if 'controllers' in spec:              # a controller file relative to the study file; a grid expanded
        spec['controllers'] = tuple(v if v.text or v.params else v.spec for c in spec['controllers']
                                    for v in expand_controller(c, f'{path}: controllers', path.parent))
    try:
        study = Study(kind=kind, **spec)
    except TypeError as err:
        raise CaseError(f'{path}: {err}') from err
    study.validate(str(path))
    return study


def study_matrix(study: Study) -> list[CampaignCase]:
    """The cases of ``study``, in a fixed order (samples, then controllers)."""
    study.validate()
    if study.kind == 'records':
        return _records(study)
    base = Case(record=kobe_record(study.record), amplitude=study.amplitude, window=study.window,
                structure=study.structure, mode=study.mode)
    if not study.noise:
        base = replace(base, noise=None)
    base.validate()
    if study.kind == 'robustness':
        return _robustness(study, base)
    return _delay_mismatch(study, base)


def draw_sample(study: Study, nominal: Case, index: int) -> dict[str, float]:
    """The perturbed parameters of sample ``index``: k0, c0, delay [s], k1, c1, delta11, delta12 (SI)."""
    rng = np.random.default_rng([study.seed, index])
    sigma = study.sigma
    t, s = nominal.table, nominal.structure_params

    def positive(nominal_value: float, relative_sigma: float) -> float:
        while True:
            value = nominal_value * (1.0 + relative_sigma * rng.standard_normal())
            if value > 0.0:
                return float(value)
    k0 = positive(t.k0, sigma['k0'])
    c0 = positive(t.c0, sigma['c0'])
    delay = max(0.0, round((t.delay + sigma['delay'] * rng.standard_normal()) / DT) * DT)
    k1 = positive(s.k1, sigma['k1'])
    c1 = positive(s.c1, sigma['c1'])
    scale = positive(1.0, sigma['yield_displacement'])
    return {'k0': k0, 'c0': c0, 'delay': round(delay, 6), 'k1': k1, 'c1': c1,
            'delta11': s.trilinear.delta11 * scale, 'delta12': s.trilinear.delta12 * scale}


def _robustness(study: Study, nominal: Case) -> list[CampaignCase]:
    model = nominal.controller_model           # the nominal Eq. 13 model and model delay, whatever the plant is
    out = []
    for i in range(study.samples):
        p = draw_sample(study, nominal, i)
        s = nominal.structure_params
        case = replace(nominal, model=model,
                       table=replace(nominal.table, k0=p['k0'], c0=p['c0'], delay=p['delay']),
                       structure_params=replace(s, k1=p['k1'], c1=p['c1'],
                                                trilinear=replace(s.trilinear, delta11=p['delta11'],
                                                                  delta12=p['delta12'])))
        for v in study.variants():
            out.append(CampaignCase(_with_variant(case, v), study.runner, f'sample {i}',
                                    name=f'robustness-s{i:05d}-{v.slug}', params=(('sample', i), *p.items()),
                                    variant=v.text))
    return out


def _delay_mismatch(study: Study, nominal: Case) -> list[CampaignCase]:
    out = []
    for tau_ms in study.table_delays_ms:
        for bar_ms in study.model_delays_ms:
            case = replace(nominal, table=replace(nominal.table, delay=tau_ms * 1e-3),
                           settings=replace(nominal.settings, model_delay=bar_ms * 1e-3))
            for v in study.variants():
                out.append(CampaignCase(_with_variant(case, v), study.runner,
                                        f'tau {tau_ms} ms, tau_bar {bar_ms} ms',
                                        name=f'delay-tau{tau_ms:03d}ms-bar{bar_ms:03d}ms-{v.slug}',
                                        params=(('table_delay_ms', tau_ms), ('model_delay_ms', bar_ms),
                                                ('mismatch_ms', bar_ms - tau_ms)), variant=v.text))
    return out


def record_files(directory: str | Path) -> list[Path]:
    """The records of a directory (by suffix, sorted by name); CaseError when there are none."""
    d = Path(directory)
    if not d.is_dir():
        raise CaseError(f'records study: {d} is not a directory')
    files = sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in RECORD_SUFFIXES)
    if not files:
        raise CaseError(f'records study: no record in {d} (looked for {", ".join(RECORD_SUFFIXES)})')
    return files


def _records(study: Study) -> list[CampaignCase]:
    out = []
    for path in record_files(study.records):
        for amplitude in study.amplitudes:
            case = Case(record=str(path), amplitude=amplitude, window=study.window, structure=study.structure,
                        mode=study.mode)
            if not study.noise:
                case = replace(case, noise=None)
            for v in study.variants():
                out.append(CampaignCase(_with_variant(case, v), study.runner, path.stem,
                                        name=f'{_slug(path.stem)}-{int(round(amplitude * 100))}pct-{v.slug}',
                                        params=(('record', path.name),), variant=v.text))
    return out


def _with_variant(case: Case, variant: ControllerVariant) -> Case:
    """``case`` run by ``variant``: its controller and its parameters."""
    return replace(case, controller=variant.spec, controller_params=dict(variant.params))


def _slug(text: str) -> str:
    return ''.join(c if c.isalnum() or c in '-_' else '_' for c in text)


# --- results -----------------------------------------------------------------------------------------------------

def statistics(values: list[float | None]) -> dict:
    """Mean, standard deviation (ddof 1), 5th percentile (linear) and worst case of the finite ``values``."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not v.size:
        return {'n': 0, 'mean': None, 'std': None, 'p5': None, 'worst': None}
    return {'n': int(v.size), 'mean': float(v.mean()), 'std': float(v.std(ddof=1)) if v.size > 1 else 0.0,
            'p5': float(np.percentile(v, 5)), 'worst': float(v.min())}


def group_of(row: dict, by_amplitude: bool = False) -> str:
    """The group a study's row is summarised in: its controller, and its amplitude where the study has several
    (records: a 50 % and a 100 % record are not one population)."""
    key = controller_key(row)
    return f"{key} {100 * row['amplitude']:g} %" if by_amplitude else key


def summarize(rows: list[dict], by_amplitude: bool = False) -> dict:
    """Per group (:func:`group_of`): cases, finished, failed and the statistics of S_t and S_f over the finished
    cases."""
    out = {}
    for group in dict.fromkeys(group_of(r, by_amplitude) for r in rows):
        mine = [r for r in rows if group_of(r, by_amplitude) == group]
        finished = [r for r in mine if r['status'] == 'finished']
        out[group] = {'cases': len(mine), 'finished': len(finished),
                      'failed': sum(r['status'] == 'failed' for r in mine),
                      'S_t': statistics([r['S_t'] for r in finished]),
                      'S_f': statistics([r['S_f'] for r in finished])}
    return out


def study_writer(study: Study):
    """``writer(rows, out_dir)`` for :func:`~shake_table_studies.campaign.run_campaign`: ``table.csv``,
    ``summary.json``, ``summary.md`` and the study's figures."""
    def write(rows: list[dict], out_dir: Path) -> None:
        write_study(study, rows, out_dir)
    return write


def write_study(study: Study, rows: list[dict], out_dir: Path) -> None:
    """Write a study's ``table.csv`` (every case with its parameters), ``summary.json``/``.md`` and figures."""
    param_names = list(dict.fromkeys(k for r in rows for k in r.get('params', {})))
    head = ['id', 'controller', 'mode', 'runner', 'amplitude', *param_names, 'S_t', 'S_f', 'status', 'error']
    with open(out_dir / 'table.csv', 'w', newline='') as f:
        w = csv.writer(f, lineterminator='\n')
        w.writerow(head)
        for r in rows:
            p = r.get('params', {})
            w.writerow([r['id'], controller_key(r), r['mode'], r['runner'], r['amplitude'],
                        *[p.get(k, '') for k in param_names], score_text(r['S_t'], '.6f'), score_text(r['S_f'], '.6f'),
                        r['status'], r.get('error') or (r.get('reason') if r['status'] != 'finished' else '') or ''])
    summary = {'study': study.kind, 'settings': asdict(study),
               'controllers': summarize(rows, by_amplitude=study.kind == 'records')}
    (out_dir / 'summary.json').write_text(strict_json.dumps(summary, indent=2, default=list))
    (out_dir / 'summary.md').write_text(summary_markdown(summary))
    figures = {'robustness': _robustness_figure, 'delay-mismatch': _delay_figure, 'records': _records_figure}
    figures[study.kind](rows, out_dir)


def summary_markdown(summary: dict) -> str:
    """The per-controller statistics as a markdown table."""
    lines = [f"# {summary['study']} study", '',
             '| controller | cases | finished | failed | S_t mean | S_t std | S_t p5 | S_t worst | S_f mean | '
             'S_f std | S_f p5 | S_f worst |', '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for controller, s in summary['controllers'].items():
        stats = [score_text(s[key][q], '.3f') for key in ('S_t', 'S_f') for q in ('mean', 'std', 'p5', 'worst')]
        lines.append(f"| {display_name(controller)} | {s['cases']} | {s['finished']} | {s['failed']} | "
                     + ' | '.join(stats) + ' |')
    return '\n'.join(lines) + '\n'


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, path: Path, title: str | None = None) -> None:
    """Title, lay out, write and close a study figure."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _finished(rows: list[dict], controller: str) -> list[dict]:
    return [r for r in rows if controller_key(r) == controller and r['status'] == 'finished'
            and r['S_t'] is not None and math.isfinite(r['S_t'])]


def _robustness_figure(rows: list[dict], out_dir: Path) -> None:
    plt = _pyplot()
    controllers = list(dict.fromkeys(controller_key(r) for r in rows))
    # one panel per score and controller, each on its own range: NSBC's spread is a hundredth of IBC's
    fig, axes = plt.subplots(2, len(controllers), figsize=(5.5 * len(controllers), 7), squeeze=False)
    for row, key in enumerate(('S_t', 'S_f')):
        for col, c in enumerate(controllers):
            ax = axes[row, col]
            values = [r[key] for r in _finished(rows, c)]
            if values:
                ax.hist(values, bins=30, color=f'C{col}', alpha=0.8)
                stats = statistics(values)
                ax.axvline(stats['p5'], color='k', ls='--', lw=1, label=f"5th percentile {stats['p5']:.2f} %")
                ax.axvline(stats['mean'], color='k', lw=1, label=f"mean {stats['mean']:.2f} %")
                ax.legend(loc='upper left', fontsize=8)
            ax.set_title(f'{display_name(c)}: {key} over {len(values)} perturbed plants')
            ax.set_xlabel(f'{key} [%]')
            ax.set_ylabel('cases')
            ax.grid(alpha=0.3)
    _save(plt, fig, out_dir / 'distribution.png',
          'Robustness: S_t and S_f over the perturbed plants, the controller on its nominal model')
    # S_t against each drawn parameter: which perturbation costs the score
    names = ['k0', 'c0', 'delay', 'k1', 'c1', 'delta11']
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharey=True)
    for ax, name in zip(axes.flat, names):
        for c in controllers:
            mine = _finished(rows, c)
            ax.plot([r['params'][name] for r in mine], [r['S_t'] for r in mine], '.', alpha=0.5, label=display_name(c))
        ax.set_xlabel({'delay': 'table delay [s]', 'delta11': 'first yield displacement [m]'}.get(name, name))
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel('S_t [%]')
    axes[0, 0].legend()
    _save(plt, fig, out_dir / 'sensitivity.png', 'Robustness: S_t against each perturbed parameter')


def _delay_figure(rows: list[dict], out_dir: Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharex=True)
    for ax, key in zip(axes, ('S_t', 'S_f')):
        for c in dict.fromkeys(controller_key(r) for r in rows):
            for tau in sorted({r['params']['table_delay_ms'] for r in rows}):
                mine = sorted((r for r in _finished(rows, c) if r['params']['table_delay_ms'] == tau),
                              key=lambda r: r['params']['mismatch_ms'])
                ax.plot([r['params']['mismatch_ms'] for r in mine], [r[key] for r in mine], 'o-',
                        label=f'{display_name(c)}, tau {tau} ms')
        ax.axvline(0.0, color='0.5', lw=0.8)
        ax.set_xlabel('model delay tau_bar - table delay tau [ms]')
        ax.set_ylabel(f'{key} [%]')
        ax.grid(alpha=0.3)
        ax.legend()
    _save(plt, fig, out_dir / 'delay_mismatch.png',
          'Delay mismatch: the scores against the error of the controller\'s model delay')


def _records_figure(rows: list[dict], out_dir: Path) -> None:
    plt = _pyplot()
    records = list(dict.fromkeys(r['params']['record'] for r in rows))
    groups = list(dict.fromkeys((controller_key(r), r['amplitude']) for r in rows))
    fig, ax = plt.subplots(figsize=(max(8, 0.9 * len(records) * max(1, len(groups)) / 2 + 4), 5))
    width = 0.8 / max(1, len(groups))
    x = np.arange(len(records))
    for j, (c, a) in enumerate(groups):
        values = []
        for rec in records:
            r = next((r for r in rows if r['params']['record'] == rec and controller_key(r) == c
                      and r['amplitude'] == a), None)
            values.append(r['S_t'] if r and r['status'] == 'finished' and r['S_t'] is not None else np.nan)
        ax.bar(x + (j - (len(groups) - 1) / 2) * width, values, width, label=f'{display_name(c)} {100 * a:g} %')
    ax.set_xticks(x, records, rotation=30, ha='right')
    ax.set_ylabel('S_t [%]')
    low = min((r['S_t'] for r in rows if r['status'] == 'finished' and r['S_t'] is not None), default=50.0)
    ax.set_ylim(max(0.0, min(50.0, low - 5.0)), 100.5)
    ax.grid(alpha=0.3, axis='y')
    # beside the axes, never over the bars
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)
    ax.set_title('Records: S_t per record (missing bar: the case did not finish; see table.csv)')
    _save(plt, fig, out_dir / 'records.png')
