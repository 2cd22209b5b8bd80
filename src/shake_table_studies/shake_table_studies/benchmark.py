"""The standard examination of table controllers: ``shake-table benchmark``.

Every controller named (the built-ins IBC and NSBC always beside them) runs the same cases on the campaign engine
(``campaign.run_campaign``: Dask, resumable), offline:

- ``table2``: the paper's Table 2 grid in NDE form - JMA Kobe NS 0-40 s at 50, 80 and 100 %, the linear and the
  Eq. 11 structure, no sensor noise (the paper's NDE ran without the simulations' noise set);
- ``robustness``: the robustness study's seeded draws (``--samples``, ``--seed``: the table, the structure, the
  delay and the noise drawn per sample, the same draws for every controller; Kobe 80 %, NDE);
- ``delay``: the model delay tau_bar swept 0-8 ms against the table's 4 ms (Kobe 80 %, NDE);
- ``shear3``: the yielding 3-storey building of ``examples/structures/shear3.yaml`` (Kobe 80 %, NDE; the
  controller's model is its first mode on the table).

Per controller and group the scorecard gives S_t and S_f (Eq. 12), the RTHS benchmark's tracking criteria on the
table acceleration (J1 delay, J2 RMS error, J3 peak error: ``metrics.tracking``), the peak command and command
rate, the interlock trips and the failed cases: ``scorecard.md``, ``scorecard.json`` and ``scorecard.png`` (the
controllers side by side per case of ``table2``, the robustness distributions), beside each case's result in
``cases/``.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from metrics import strict_json
from nsbc_controller.registry import answering_name, check, label
from shake_table_experiment.case import Case, with_structure_model
from shake_table_experiment.errors import CaseError
from shake_table_studies.campaign import RUNNERS, CampaignCase, controller_key, controller_text, kobe_record
from shake_table_studies.studies import Study, study_matrix

GROUPS = ('table2', 'robustness', 'delay', 'shear3')
#: The controllers every benchmark runs beside the ones named.
BASELINES = ('ibc', 'nsbc')
#: The Table 2 grid: (amplitude, structure).
TABLE2_GRID = tuple((a, s) for a in (0.5, 0.8, 1.0) for s in ('linear', 'nonlinear'))
#: The model delays of the delay group [ms] (the table's is 4).
DELAYS_MS = (0, 2, 4, 6, 8)
#: What the scorecard summarises per controller and group, with how.
COLUMNS = (('S_t', 'mean'), ('S_t', 'min'), ('S_f', 'mean'), ('J1_delay_ms', 'mean'), ('J2_rms_error_pct', 'mean'),
           ('J3_peak_error_pct', 'max'), ('peak_command_mm', 'max'), ('peak_command_rate_m_s', 'max'))


def controllers_of(named: list[str]) -> list[str]:
    """The built-ins, then the named ones (each once, in order); CaseError for an unknown one."""
    out: list[str] = []
    for spec in list(BASELINES) + list(named):
        try:
            check(spec)
        except Exception as err:
            raise CaseError(f'--controller {spec}: {err}') from err
        if spec == 'external':
            raise CaseError('--controller external runs in the graph only; a benchmark runs offline: give the '
                            'controller as a .py file or an installed name')
        if spec not in out:
            out.append(spec)
    labels = [label(c) for c in out]
    if len(set(labels)) != len(labels):
        raise CaseError(f'two controllers have the same name {labels}: rename one of the files')
    return out


def benchmark_matrix(controllers: list[str], samples: int = 50, seed: int = 1, record: str | None = None,
                     groups: tuple[str, ...] = GROUPS, runner: str = 'simulate') -> list[CampaignCase]:
    """The benchmark's cases for ``controllers`` (:func:`controllers_of`), group by group, each run by
    ``runner`` (``simulate`` offline; ``lockstep`` or ``wall``: in the 1 kHz graph, one run per case)."""
    if runner not in RUNNERS:
        raise CaseError(f'runner must be one of {", ".join(RUNNERS)}, got {runner!r}')
    rec = kobe_record(record)
    unknown = set(groups) - set(GROUPS)
    if unknown:
        raise CaseError(f'unknown group(s) {sorted(unknown)}: the groups are {", ".join(GROUPS)}')
    items: list[CampaignCase] = []
    if 'table2' in groups:
        for c in controllers:
            for a, s in TABLE2_GRID:
                items.append(CampaignCase(Case(record=rec, amplitude=a, structure=s, controller=c, mode='nde',
                                               noise=None, window=(0.0, 40.0)), 'simulate', s,
                                          name=f'table2-{int(round(100 * a))}pct-{s}-{label(c)}'))
    if 'robustness' in groups:
        items += study_matrix(Study(kind='robustness', samples=samples, seed=seed, record=rec, mode='nde',
                                    controllers=tuple(controllers)))
    if 'delay' in groups:
        items += study_matrix(Study(kind='delay-mismatch', record=rec, mode='nde', controllers=tuple(controllers),
                                    model_delays_ms=DELAYS_MS))
    if 'shear3' in groups:
        root = Path(os.environ.get('SHAKE_TABLE_ROOT') or Path(__file__).resolve().parents[3])
        shear3 = root / 'examples' / 'structures' / 'shear3.yaml'
        for c in controllers:
            case = with_structure_model(Case(record=rec, amplitude=0.8, controller=c, mode='nde',
                                             window=(0.0, 40.0)), shear3)
            items.append(CampaignCase(case, 'simulate', 'shear3', name=f'shear3-80pct-{label(c)}'))
    return [replace(item, runner=runner) for item in items] if runner != 'simulate' else items


def group_of(case_id: str) -> str:
    """The group of a benchmark case, by its id."""
    return case_id.split('-', 1)[0]


def _summary(values: list[float], how: str) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return None
    return float(np.mean(finite) if how == 'mean' else np.min(finite) if how == 'min' else np.max(finite))


def scorecard(rows: list[dict]) -> dict:
    """Per controller and group: the cases, how many finished, tripped an interlock or failed, and the
    :data:`COLUMNS` over the finished ones."""
    card: dict = {}
    for r in rows:
        g = card.setdefault(controller_key(r), {}).setdefault(group_of(r['id']), {'rows': []})
        g['rows'].append(r)
    for groups in card.values():
        for g in groups.values():
            rows_g = g.pop('rows')
            done = [r for r in rows_g if r['status'] == 'finished']
            g['cases'] = len(rows_g)
            g['finished'] = len(done)
            # a controller that raised or answered what is not a number failed; an interlock's trip is not its failure
            failed = [r for r in rows_g if r['status'] == 'failed' or _controller_failed(r)]
            g['tripped'] = sum(1 for r in rows_g if r['status'] == 'aborted' and not _controller_failed(r))
            g['failed'] = len(failed)
            for key, how in COLUMNS:
                g[f'{key} {how}'] = _summary([r.get(key) for r in done], how)
    return card


def _controller_failed(row: dict) -> bool:
    """Whether an aborted case ended on its controller's failure (``controller x.py failed at step N: ...``,
    table_plant's and the offline loop's reason), not on an interlock."""
    return row['status'] == 'aborted' and str(row.get('reason', '')).startswith(
        f'{answering_name(row["controller"])} failed at step ')


def _cell(value: float | None, fmt: str = '.2f') -> str:
    return '-' if value is None else format(value, fmt)


def scorecard_markdown(card: dict) -> str:
    """The scorecard as Markdown tables, one per group."""
    lines = []
    heads = ('controller', 'cases', 'finished', 'tripped', 'failed', 'S_t mean', 'S_t min', 'S_f mean',
             'J1 delay [ms]', 'J2 RMS error [%]', 'J3 peak error [%]', 'peak command [mm]', 'peak rate [m/s]')
    for group in GROUPS:
        present = [c for c in card if group in card[c]]
        if not present:
            continue
        lines += [f'### {group}', '', '| ' + ' | '.join(heads) + ' |', '|' + '---|' * len(heads)]
        for c in present:
            g = card[c][group]
            cells = [controller_text(c), str(g['cases']), str(g['finished']), str(g['tripped']), str(g['failed'])]
            cells += [_cell(g[f'{k} {h}']) for k, h in COLUMNS]
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
    return '\n'.join(lines)


def write_scorecard(rows: list[dict], out_dir: Path) -> None:
    """``scorecard.md``, ``scorecard.json`` and ``scorecard.png`` of a benchmark's results (``run_campaign``'s
    ``writer``)."""
    card = scorecard(rows)
    (out_dir / 'scorecard.json').write_text(strict_json.dumps({'scorecard': card, 'cases': rows}, indent=2))
    (out_dir / 'scorecard.md').write_text('# Benchmark scorecard\n\n' + scorecard_markdown(card))
    _figure(rows, out_dir / 'scorecard.png')


def _figure(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    controllers = list(dict.fromkeys(controller_key(r) for r in rows))
    table2 = [r for r in rows if group_of(r['id']) == 'table2']
    cases = list(dict.fromkeys(r['id'].rsplit('-', 1)[0] for r in table2))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.5))
    width = 0.8 / max(1, len(controllers))
    for i, c in enumerate(controllers):
        by_case = {r['id'].rsplit('-', 1)[0]: r for r in table2 if controller_key(r) == c}
        values = [by_case[k]['S_t'] if k in by_case and by_case[k]['S_t'] is not None else np.nan for k in cases]
        ax1.bar(np.arange(len(cases)) + i * width, values, width, label=controller_text(c))
    ax1.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, [k.removeprefix('table2-') for k in cases],
                   rotation=30, ha='right', fontsize=8)
    finite = [r['S_t'] for r in table2 if r['S_t'] is not None and math.isfinite(r['S_t'])]
    if finite:
        ax1.set_ylim(max(0.0, min(finite) - 5.0), 100.5)
    ax1.set_ylabel('S_t [%]')
    ax1.set_title('Table 2 grid, NDE (JMA Kobe NS)')
    ax1.legend(fontsize=8, loc='lower left')
    robust = [[r['S_t'] for r in rows if group_of(r['id']) == 'robustness' and controller_key(r) == c
               and r['S_t'] is not None and r['status'] == 'finished'] for c in controllers]
    if any(robust):
        ax2.boxplot([v if v else [np.nan] for v in robust], tick_labels=[controller_text(c) for c in controllers])
    ax2.set_ylabel('S_t [%]')
    ax2.set_title('robustness draws (finished cases)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
